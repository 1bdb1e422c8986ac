#!/usr/bin/env bash
# One GPU call after the wheel is installed (../shared/device/README.md), carrying .devwhl/p2, .whl
# and .baseline (the package and benchmarks of an earlier commit, `git archive REV warp_sph benchmarks`):
#   bash .devwhl/p2/install.sh && bash benchmarks/device_profile.sh
# 1. benchmarks/profile_step.py: every kernel of a step, box and shipped scenes at 1e5 and 1e6;
# 2. benchmarks/throughput.py of this tree against .baseline's, same sizes, same process order.
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/device}
mkdir -p "$OUT/profile"
LOG="$OUT/device.log"
SITE=${SITE:-/tmp/site}
bash benchmarks/install_device_wheels.sh "$SITE" "$LOG"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv >> "$LOG" 2>&1
PYTHONPATH=$SITE:$PWD timeout "${LIMIT_PROFILE:-330}" python3 benchmarks/profile_step.py --sizes "${SIZES:-1e5,1e6}" \
  --steps "${STEPS:-32}" --budget-s "${BUDGET:-270}" --out "$OUT/profile" > "$OUT/profile.log" 2>&1 \
  || echo "profile stopped with status $?" >> "$LOG"
for tree in baseline new; do
  if [ "$tree" = baseline ]; then root=$PWD/.baseline; else root=$PWD; fi
  [ -d "$root/warp_sph" ] || continue
  (cd "$root" && PYTHONPATH=$SITE:$root timeout "${LIMIT_THROUGHPUT:-90}" python3 benchmarks/throughput.py \
     --sizes "${T_SIZES:-1e5,1e6}" --float64-max 1e6 --adaptive-max 1e6 --baseline-max 0 --steps 20) \
     > "$OUT/throughput_$tree.log" 2>&1 || echo "throughput $tree stopped with status $?" >> "$LOG"
done
cat "$LOG"
grep -E '^\| (warp_sph|code)' "$OUT"/throughput_*.log
sed -n '/^## step profile/,$p' "$OUT/profile.log" | grep -E '^\||^#' | head -80
