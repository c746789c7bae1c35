#!/usr/bin/env bash
# wgsph side by side with PySPH 1.0b2 (Cython, OpenMP on every core) on this
# machine, one run right after the other: the README's dam break (dx = 0.01
# to t = 1.0 s) in both, PySPH's own 2D and 3D dam-break examples, and
# wgsph's whole-step bench at 10^5 particles. Installs PySPH into a venv
# under target/ the first time (about 4 minutes). Prints a markdown table;
# the logs stay in OUT (default target/peers).
#
#   bash benches/peers/run.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/../.."
out=$(mkdir -p "${1:-target/peers}" && cd "${1:-target/peers}" && pwd)
venv=$(pwd)/target/peers-venv
if ! "$venv/bin/python" -c "import pysph" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q -U pip setuptools wheel
  "$venv/bin/pip" install -q numpy cython mako beaker pytools cyarray compyle
  "$venv/bin/pip" install -q --no-build-isolation pysph==1.0b2
  "$venv/bin/pip" install -q "numpy<2.4"
fi
[ -x target/release/wgsph ] || cargo build --release
export HOME=$out/home OMP_NUM_THREADS=$(nproc) XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/wgsph-xdg}
mkdir -p "$HOME" "$XDG_RUNTIME_DIR" && chmod 0700 "$XDG_RUNTIME_DIR"
py() { (cd "$out" && "$venv/bin/python" "$@" --openmp --disable-output); }
here=$(pwd)/benches/peers
field() { grep -o "$2=[^ ]*" "$1" | tail -1 | cut -d= -f2; }

py "$here/lobovsky_pysph.py" --dx 0.01 --tf 1.0 -d "$out/pysph_lobovsky" >"$out/pysph_lobovsky.log" 2>&1
target/release/wgsph run configs/dam_break_lobovsky_2d.toml --out "$out/wgsph_lobovsky" --quiet --overwrite \
  --set time.end=1.0 >"$out/wgsph_lobovsky.log" 2>&1
py "$here/example_pysph.py" pysph.examples.dam_break_2d DamBreak2D --tf 0.2 -d "$out/pysph_2d" \
  >"$out/pysph_2d.log" 2>&1
py "$here/example_pysph.py" pysph.examples.dam_break_3d DamBreak3D --tf 0.05 -d "$out/pysph_3d" \
  >"$out/pysph_3d.log" 2>&1
target/release/wgsph bench --filter "wcsph step" --sizes 100000 --repeats 3 --solver-sizes \
  --solver-sizes-3d >"$out/wgsph_bench.log" 2>&1

summary=$out/wgsph_lobovsky/summary.json
wg_s=$(python3 -c "import json; print(round(json.load(open('$summary'))['wall_time_s'], 1))")
device=$(python3 -c "import json; print(json.load(open('$summary'))['device']['name'])")
wg2=$(grep "wcsph step | 2D" "$out/wgsph_bench.log" | cut -d'|' -f6 | grep -o '^ *[0-9.e+]*' | tr -d ' ')
wg3=$(grep "wcsph step | 3D" "$out/wgsph_bench.log" | cut -d'|' -f6 | grep -o '^ *[0-9.e+]*' | tr -d ' ')
cat <<TABLE
| figure | wgsph ($device) | PySPH 1.0b2 (Cython, OpenMP x$(nproc)) |
|---|---|---|
| Lobovský dx = 0.01 to t = 1.0 s, solve seconds | $wg_s | $(field "$out/pysph_lobovsky.log" solve_s) (+ $(field "$out/pysph_lobovsky.log" setup_s) compile) |
| 2D WCSPH dam break, particle-steps/s | $wg2 (10^5 bench) | $(field "$out/pysph_2d.log" particle_steps_per_s) ($(field "$out/pysph_2d.log" particles) particles) |
| 3D WCSPH dam break, particle-steps/s | $wg3 (10^5 bench) | $(field "$out/pysph_3d.log" particle_steps_per_s) ($(field "$out/pysph_3d.log" particles) particles) |
TABLE
