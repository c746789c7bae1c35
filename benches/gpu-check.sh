#!/usr/bin/env bash
# The GPU check: everything a GPU loan should measure, in one go of at most
# about 8 minutes on a machine with one NVIDIA GPU, 16 cores and no Rust
# toolchain. It runs the release binary built elsewhere and writes, under
# OUT: report.md (what ran, exit status, seconds), bench.json (the kernel,
# whole-step, solver and VMS tables) and results.tar.gz (every log, and each
# run's summary.json, validation.json, probes.csv and PNGs).
#
#   benches/gpu-check.sh [--small] OUT
#
# --small: the same steps at sizes lavapipe finishes in a few minutes (the
# rehearsal on a machine without a GPU).
#
# On a device machine: build here with `cargo build --release`, fetch the
# Vulkan loader once with `bash benches/gpu-kit.sh` (into .gl/, ignored), then
# carry `target/release/wgsph` and `.gl` and run
# `bash benches/gpu-check.sh "$OUT"`.
set -uo pipefail
small=0
if [ "${1:-}" = --small ]; then
  small=1
  shift
fi
out=${1:?usage: benches/gpu-check.sh [--small] OUT}
cd "$(dirname "$0")/.."
mkdir -p "$out/logs" "$out/runs"
out=$(cd "$out" && pwd)
bin=$(pwd)/${WGSPH_BIN:-target/release/wgsph}
[ -x "$bin" ] || { echo "no wgsph binary at $bin: build it with cargo build --release" >&2; exit 2; }

# The Vulkan loader: the carried packages when the machine has none.
if ! ldconfig -p | grep -q 'libvulkan.so.1 '; then
  for f in .gl/*.deb; do [ -f "$f" ] && dpkg -x "$f" /; done
  ldconfig
fi
# The NVIDIA driver's ICD where it is mounted but not registered.
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ] &&
  ! ls /usr/share/vulkan/icd.d/nvidia* /etc/vulkan/icd.d/nvidia* >/dev/null 2>&1; then
  export VK_DRIVER_FILES=$icd
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/wgsph-xdg}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 0700 "$XDG_RUNTIME_DIR"

deadline=$((SECONDS + 470))
report=$out/report.md
{
  echo "# wgsph GPU check ($(date -u +%FT%TZ), $([ $small = 1 ] && echo small || echo full))"
  echo
  echo "| step | exit | seconds |"
  echo "|---|---|---|"
} >"$report"

# step NAME SECONDS COMMAND...: runs COMMAND with at most SECONDS (and what
# is left of the whole check), its output in logs/NAME.log.
step() {
  local name=$1 limit=$2 left=$((deadline - SECONDS))
  shift 2
  if ((left < 15)); then
    echo "| $name | skipped: out of time | 0 |" >>"$report"
    return
  fi
  ((limit > left)) && limit=$left
  local t0=$SECONDS
  timeout "$limit" "$@" >"$out/logs/$name.log" 2>&1
  local rc=$?
  [ $rc = 124 ] && rc="124 (timed out)"
  echo "| $name | $rc | $((SECONDS - t0)) |" >>"$report"
  echo "$name: exit $rc in $((SECONDS - t0)) s"
}

if [ $small = 1 ]; then
  bench=(--sizes 20000 --repeats 1 --solver-sizes 1000 --solver-sizes-3d --vms-dx 0.02 --vms-steps 2)
  main=(--set time.end=0.05)
  vms=(--set dx=0.02 --set time.dt_max=1e-3 --set time.end=0.02)
  bp4=(--set dx=0.04 --set time.end=0.1)
  bp7=(--set dx=0.06 --steps 4)
else
  # The solver rows calibrate docs/solver-scaling.md (apply and M^-1 ms).
  bench=(--sizes 1000000 10000000 --repeats 5 --solver-sizes 4000,24000,100000 --solver-sizes-3d 40000,300000)
  main=()
  vms=(--set time.end=1.0)
  bp4=(--set dx=0.005 --set fluid.0.solitary.height=0.00555 --set time.end=8.0)
  # BP7 at twice the spacing that puts 3 particles in ch5's 11.6 mm
  # (about 3 million particles): the time a step, for docs/tsunami.md's
  # estimate at dx = 3.9 mm.
  bp7=(--set dx=0.0078 --steps 20)
fi

step info 30 "$bin" info
step lobovsky 90 "$bin" run configs/dam_break_lobovsky_2d.toml --out "$out/runs/lobovsky" --quiet --overwrite "${main[@]}"
step bp7_check 90 "$bin" check configs/nthmp_bp7_monai_3d.toml --json "$out/runs/bp7_check.json" "${bp7[@]}"
step bench 200 "$bin" bench --json "$out/bench.json" "${bench[@]}"
step vms_dam_break 150 "$bin" run configs/dam_break_lobovsky_vms_2d.toml --out "$out/runs/vms" --quiet --overwrite "${vms[@]}"
step bp4_non_breaking 120 "$bin" run configs/nthmp_bp4_runup_2d.toml --out "$out/runs/bp4" --quiet --overwrite "${bp4[@]}"

# Everything but the snapshots in one archive (the loan returns few files).
tar -C "$out" --exclude='*.vtu' --exclude='*.pvtu' --exclude='*.pvd' -czf "$out/results.tar.gz" logs runs
rm -rf "$out/logs" "$out/runs"
cat "$report"
