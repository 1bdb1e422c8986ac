#!/usr/bin/env bash
# A short GPU call for a nearly spent device budget: Kelvin-Helmholtz at 256^2 (the shipped scheme
# and its alternatives, validation/kh_variants.py), then throughput at two sizes. Run right after
# the wheel is installed (../shared/device/README.md), carrying .devwhl/p2 and .whl (benchmarks/stage_device_wheels.sh):
#   bash .devwhl/p2/install.sh && bash benchmarks/device_short.sh
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/device}
mkdir -p "$OUT"
LOG="$OUT/device.log"
SITE=${SITE:-/tmp/site}
# The device image has no pydantic or tomli-w: benchmarks/stage_device_wheels.sh puts them in .whl/.
bash benchmarks/install_device_wheels.sh "$SITE" "$LOG"
export PYTHONPATH=$SITE:$PWD
python3 -c "import pydantic, warp, warp_sph.validation.problems" >> "$LOG" 2>&1 || echo "imports failed (see above)" >> "$LOG"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv >> "$LOG" 2>&1
timeout "${LIMIT_KH:-150}" python3 validation/kh_variants.py --resolution "${KH_RES:-256}" --t-end 1.5 \
  --variants "${KH_VARIANTS:-shipped,reconstruction,no_reconstruction}" --out "$OUT" >> "$LOG" 2>&1 \
  || echo "kh stopped with status $?" >> "$LOG"
# More resolutions, "RES:variant,variant RES:variant ..." (seconds each on a GPU): where M(t) converges.
for entry in ${KH_EXTRA:-}; do
  timeout "${LIMIT_KH_EXTRA:-150}" python3 validation/kh_variants.py --resolution "${entry%%:*}" --t-end 1.5 \
    --variants "${entry#*:}" --out "$OUT" >> "$LOG" 2>&1 || echo "kh ${entry%%:*} stopped with status $?" >> "$LOG"
done
timeout "${LIMIT_THROUGHPUT:-60}" python3 benchmarks/throughput.py --out "$OUT" --sizes "${SIZES:-1e5,1e6}" \
  --float64-max 1e6 --adaptive-max 1e6 --baseline-max 1e6 --steps 10 >> "$LOG" 2>&1 \
  || echo "throughput stopped with status $?" >> "$LOG"
grep -E '^(\||warp |name|kh |throughput )' "$LOG" | grep -v '^| ---' | tail -n 60
