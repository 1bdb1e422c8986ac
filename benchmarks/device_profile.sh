#!/usr/bin/env bash
# One GPU call after the wheel is installed (../shared/device/README.md), carrying .devwhl/p2, .whl
# and .baseline (the package and benchmarks of an earlier commit, `git archive REV warp_sph benchmarks`):
#   bash .devwhl/p2/install.sh && bash benchmarks/device_profile.sh
# 1. benchmarks/profile_step.py: every kernel of a step, box and shipped scenes at 1e5 and 1e6;
# 2. benchmarks/throughput.py of this tree against .baseline's, same sizes, same process order.
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/device}
mkdir -p "$OUT/profile" "$OUT/profile_cells2"
LOG="$OUT/device.log"
SITE=${SITE:-/tmp/site}
bash benchmarks/install_device_wheels.sh "$SITE" "$LOG"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv >> "$LOG" 2>&1
PYTHONPATH=$SITE:$PWD timeout "${LIMIT_PROFILE:-330}" python3 benchmarks/profile_step.py --sizes "${SIZES:-1e5,1e6}" --cases "${CASES:-all}" \
  --steps "${STEPS:-32}" --budget-s "${BUDGET:-270}" --out "$OUT/profile" > "$OUT/profile.log" 2>&1 \
  || echo "profile stopped with status $?" >> "$LOG"
# The scenes again with 2 grid cells per interaction radius (run.grid_cells_per_radius), same sizes.
PYTHONPATH=$SITE:$PWD timeout "${LIMIT_CELLS:-150}" python3 benchmarks/profile_step.py --sizes "${CELL_SIZES:-1e6}" \
  --cases "${CELL_CASES:-sedov_3d,kelvin_helmholtz,evrard_tree}" --steps "${STEPS:-32}" --budget-s "${CELL_BUDGET:-110}" \
  --set run.grid_cells_per_radius=2 --out "$OUT/profile_cells2" > "$OUT/profile_cells2.log" 2>&1 \
  || echo "profile (2 cells) stopped with status $?" >> "$LOG"
for tree in baseline new; do
  if [ "$tree" = baseline ]; then root=$PWD/.baseline; else root=$PWD; fi
  [ -d "$root/warp_sph" ] || continue
  (cd "$root" && PYTHONPATH=$SITE:$root timeout "${LIMIT_THROUGHPUT:-90}" python3 benchmarks/throughput.py \
     --sizes "${T_SIZES:-1e5,1e6}" --float64-max 1e6 --adaptive-max 1e6 --baseline-max 0 --steps 20) \
     > "$OUT/throughput_$tree.log" 2>&1 || echo "throughput $tree stopped with status $?" >> "$LOG"
done
cat "$LOG"
grep -E '^\| (warp_sph|code)' "$OUT"/throughput_*.log
for log in profile profile_cells2; do
  echo "== $log"; grep -E '^\| (case|[a-z_0-9]+ \| [0-9]+ \| float)' "$OUT/$log.log" | head -40
done
