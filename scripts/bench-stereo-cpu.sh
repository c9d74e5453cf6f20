#!/usr/bin/env bash
# The stereo front end's CPU cost at a frame rate (docs/BENCHMARKS.md "Stereo
# front end"): the servo gateway (simulated head, publishing gaze/joint_state),
# the controller (so that the head moves and the rendered wall is redrawn
# every frame, the renderer's worst case) and vision_gateway --source render
# at RATE frames per second for S seconds, on the loopback Cyclone configuration (nothing leaves 127.0.0.1).
# Measured: the vision gateway's CPU time (user + system, /proc/PID/stat)
# between 3 s after its start and the end, as a fraction of one core, and its
# own per-frame "frame -> published" p50 / p99 / max (every pair rendered,
# detected, triangulated, carried into B and written to DDS).
#
#   scripts/bench-stereo-cpu.sh [--rate HZ] [--duration S] [--bin DIR] [--balls N] [--wide]
# (--wide: the wide-angle pair too: four cameras rendered, the wide pair
# searched for what the narrow one misses)
# Exit 0 with the figures; 2 for bad arguments or missing executables.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
rate=60 duration=20 bin="$here/build/bin" balls=1 wide=()
while [ $# -gt 0 ]; do
  case "$1" in
    --rate) rate=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --balls) balls=$2; shift 2 ;;
    --wide) wide=(--wide); shift ;;
    -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench-stereo-cpu: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
for exe in vision_gateway servo_gateway gaze_controller; do
  [ -x "$bin/$exe" ] || { echo "bench-stereo-cpu: $bin/$exe not found: build first" >&2; exit 2; }
done
export CYCLONEDDS_URI="file://$here/deploy/cyclonedds-loopback.xml"
export GAZE_ROBOT_ID="benchcpu$$"
work=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  rm -rf "$work" "$cfg"
}
trap cleanup EXIT
# The shipped configuration with camera.period_s = 1 / RATE (beside it: its relative paths hold).
cfg="$here/config/.bench-stereo-cpu-$$.yaml"
period=$(python3 -c "print(f'{1.0 / float($rate):.6f}')")
awk -v p="$period" '/^camera:/ {c = 1} c && /^  period_s:/ {sub(/period_s: [0-9.]+/, "period_s: " p); c = 0} {print}' \
  "$here/config/gaze.yaml" > "$cfg"
extra=()
[ "$balls" -ge 2 ] && extra=(--extra-target point:1.0,0.3,0.2)
"$bin/servo_gateway" --config "$cfg" --backend sim --no-realtime > "$work/servo.log" 2>&1 &
pids+=($!)
"$bin/gaze_controller" --config "$cfg" --no-realtime > "$work/controller.log" 2>&1 &
pids+=($!)
sleep 1
"$bin/vision_gateway" --config "$cfg" --source render --trajectory paper "${extra[@]}" "${wide[@]}" --min-readers 0 \
  --duration "$duration" > "$work/vision.log" 2>&1 &
vpid=$!
pids+=($vpid)
ticks=$(getconf CLK_TCK)
cpu() { awk '{print $14 + $15}' "/proc/$vpid/stat"; }
sleep 3
c0=$(cpu) t0=$(date +%s.%N)
while kill -0 "$vpid" 2>/dev/null && [ "$(awk '{print $3}' /proc/$vpid/stat)" != Z ]; do
  c1=$(cpu) t1=$(date +%s.%N)
  sleep 0.5
done
wait "$vpid" || true
frac=$(python3 -c "print(f'{($c1 - $c0) / $ticks / ($t1 - $t0):.3f}')")
echo "bench-stereo-cpu: $rate Hz, $balls ball(s), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "  vision_gateway CPU: $frac of one core over $(python3 -c "print(f'{$t1 - $t0:.1f}')") s (render + detect + triangulate + publish)"
grep -o "frame -> published.*" "$work/vision.log" | sed 's/^/  /'
grep -o "stopped after.*" "$work/vision.log" | sed 's/^/  /'
