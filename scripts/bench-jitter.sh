#!/usr/bin/env bash
# The controller's period jitter (wake-up lateness of its 30 ms loop) and the
# deadline misses, with and without SCHED_FIFO, idle and with both cores
# loaded by stress-ng. Each case runs servo_gateway (simulated head),
# gaze_controller and vision_gateway (simulated camera, paper trajectory)
# for DURATION seconds on the loopback configuration; the two scheduling
# cases run side by side (in DDS domains of their own), idle first, then
# loaded. Prints a markdown table for docs/BENCHMARKS.md.
#   scripts/bench-jitter.sh [DURATION_S=600] [OUT=out/bench-jitter]
set -euo pipefail
cd "$(dirname "$0")/.."
dur=${1:-600}
out=${2:-out/bench-jitter}
mkdir -p "$out"
export CYCLONEDDS_URI="file://$PWD/deploy/cyclonedds-loopback.xml"
command -v stress-ng >/dev/null || { echo "bench-jitter: stress-ng missing (scripts/install-deps.sh)"; exit 2; }
pids=()
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT INT TERM

run_case() {  # run_case NAME DOMAIN REALTIME_FLAG...
  local name=$1 domain=$2; shift 2
  GAZE_DDS_DOMAIN=$domain build/bin/servo_gateway "$@" --duration $((dur + 4)) >"$out/$name.servo.log" 2>&1 &
  pids+=($!)
  GAZE_DDS_DOMAIN=$domain build/bin/gaze_controller "$@" --duration $((dur + 2)) >"$out/$name.controller.log" 2>&1 &
  pids+=($!)
  GAZE_DDS_DOMAIN=$domain build/bin/vision_gateway --source sim --trajectory paper --min-readers 1 \
    --duration $((dur + 6)) >"$out/$name.vision.log" 2>&1 &
  pids+=($!)
}

for load in idle loaded; do
  echo "bench-jitter: $load, ${dur} s, SCHED_FIFO and SCHED_OTHER side by side" >&2
  stress=()
  if [ $load = loaded ]; then
    stress-ng --cpu 2 --timeout $((dur + 10))s >"$out/stress.log" 2>&1 &
    stress=($!)
  fi
  run_case "$load-fifo" 81
  run_case "$load-other" 82 --no-realtime
  wait "${pids[@]}" 2>/dev/null || true
  pids=()
  [ ${#stress[@]} -gt 0 ] && { kill "${stress[0]}" 2>/dev/null || true; wait "${stress[0]}" 2>/dev/null || true; }
done

echo
echo "| load | scheduling | cycles | wake-up lateness p50 | p99 | max | later than 15 ms | command deadline misses (offered) | joint-state deadline misses (controller) |"
echo "|---|---|---|---|---|---|---|---|---|"
for load in idle loaded; do
  for sched in fifo other; do
    f="$out/$load-$sched.controller.log"
    line=$(grep "period jitter" "$f" || true)
    cycles=$(sed -n 's/.*over \([0-9]*\) cycles.*/\1/p' <<<"$line")
    p50=$(sed -n 's/.*p50 \([0-9]*\) us.*/\1/p' <<<"$line")
    p99=$(sed -n 's/.*p99 \([0-9]*\) us.*/\1/p' <<<"$line")
    mx=$(sed -n 's/.*max \([0-9]*\) us.*/\1/p' <<<"$line")
    late=$(sed -n 's/.*(15 ms): \([0-9]*\);.*/\1/p' <<<"$line")
    dm=$(sed -n 's/.*on commands: \([0-9]*\).*/\1/p' <<<"$line")
    jsm=$(grep -o "gaze/joint_state: requested deadline missed (total [0-9]*)" "$f" | tail -1 | grep -o "[0-9]*)" | tr -d ')' || true)
    s=$([ $sched = fifo ] && echo "SCHED_FIFO 80 + mlockall" || echo "SCHED_OTHER")
    echo "| $load | $s | $cycles | ${p50} µs | ${p99} µs | ${mx} µs | $late | $dm | ${jsm:-0} |"
  done
done
