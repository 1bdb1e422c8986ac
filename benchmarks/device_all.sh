#!/usr/bin/env bash
# Everything the GPU issues need, in one device call (device time is short and machines come
# rarely): run it right after the wheel is installed (benchmarks/RESULTS.md says how), e.g.
#   bash .devwhl/p2/install.sh && bash benchmarks/device_all.sh
# Each part has its own time limit and writes under $OUT as it goes; all logs go to device.log.
set -u
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
OUT=${OUT:-runs/device}
mkdir -p "$OUT"
LOG="$OUT/device.log"
part() {  # part NAME LIMIT COMMAND...
  local name=$1 limit=$2; shift 2
  echo "=== $name (limit ${limit} s) $(date -u +%T)" >> "$LOG"
  timeout "$limit" "$@" >> "$LOG" 2>&1 || echo "=== $name stopped with status $?" >> "$LOG"
}
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,clocks.max.mem,driver_version --format=csv >> "$LOG" 2>&1
part throughput "${LIMIT_THROUGHPUT:-170}" python3 benchmarks/throughput.py --out "$OUT" \
  --sizes "${SIZES:-1e4,1e5,1e6,4e6,1.6e7,6.4e7}" --float64-max 6.4e7 --adaptive-max 1e6 --baseline-max 4e6 --steps 10
# Cold start (compilation included) is the first throughput row's cold_start_s; the warm start is a
# fresh process on the kernel cache the throughput run filled.
part start_warm 20 python3 benchmarks/start_time.py
part kh_growth "${LIMIT_KH:-100}" python3 validation/gpu_validation.py --part kh_growth --out "$OUT"
part sedov_million "${LIMIT_SEDOV:-50}" python3 validation/gpu_validation.py --part sedov_million --out "$OUT"
part kh_alpha "${LIMIT_KH_ALPHA:-40}" python3 validation/gpu_validation.py --part kh_alpha --out "$OUT"
part evrard_tree "${LIMIT_EVRARD:-40}" python3 validation/gpu_validation.py --part evrard_tree --out "$OUT"
part gravity "${LIMIT_GRAVITY:-30}" python3 benchmarks/gravity_throughput.py --sizes 1e4,1e5,1e6 --direct-max 1e5 \
  --theta 0.5 --out "$OUT/gravity.jsonl"
grep -E '^(===|\||\{"resolution)' "$LOG" | grep -v '^| ---' | tail -n 90
