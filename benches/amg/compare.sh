#!/usr/bin/env bash
# wgsph's pressure solvers beside PyAMG (smoothed aggregation and
# Ruge-Stueben, each as a CG preconditioner) and SciPy's Jacobi-PCG, on the
# very systems the engine solves: the solver bench's dam breaks five steps
# after release, dumped as Matrix Market files. Installs PyAMG into a venv
# under target/ the first time (PyPI wheels, about a minute). Prints a
# markdown table: iterations to a true relative residual of 1e-6 from
# zero (true residual, time per solve incl. PyAMG's setup). Sizes as in
# `wgsph bench`; the defaults are the table in benches/RESULTS.md.
#
#   bash benches/amg/compare.sh [OUT] [2D sizes] [3D sizes]
set -euo pipefail
cd "$(dirname "$0")/../.."
out=$(mkdir -p "${1:-target/amg}" && cd "${1:-target/amg}" && pwd)
sizes=${2:-1000,4000,15000,30000,45000}
sizes_3d=${3:-40000}
venv=$(pwd)/target/amg-venv
if ! "$venv/bin/python" -c "import pyamg" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q pyamg scipy numpy
fi
[ -x target/release/wgsph ] || cargo build --release
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/wgsph-xdg}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 0700 "$XDG_RUNTIME_DIR"
target/release/wgsph bench --filter solver --repeats 1 --solver-sizes "$sizes" --solver-sizes-3d "$sizes_3d" \
  --dump-systems "$out/systems" --json "$out/engine.json" >"$out/engine.log" 2>&1
"$venv/bin/python" benches/amg/pyamg_table.py "$out/systems" "$out/engine.json"
