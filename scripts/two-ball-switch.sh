#!/usr/bin/env bash
# Two balls in the rendered stereo camera and a switch of the tracked target:
# runs deploy/launch.sh --camera render with one extra (green, id 1) target,
# and while it runs sends `gazectl track 1` (--wait) and later `gazectl track 0`,
# streams the goal events (gazectl events --json) into OUT/events.jsonl, then
# analyses the recording (scripts/two-ball-analysis.py): the pointing error to
# each ball per control cycle from the recorded joint angles (the head model's
# forward kinematics), time to reach and final error after each switch.
#
#   scripts/two-ball-switch.sh [--out DIR] [--robot-id ID] [--trajectory T] [--extra-target SPEC]
#                              [--green X,Y,Z] [--track1-at S] [--track0-at S] [--duration S]
#
#   --out DIR          the run (default out/two-ball)          --robot-id ID  (default meas900)
#   --trajectory T     target 0 (red), as launch.sh (default paper)
#   --extra-target S   target 1 (green) (default point:1.0,0.3,0.2); --green: its point for the analysis
#   --track1-at S, --track0-at S  seconds after the system is TRACKING (default 6, 14)
#   --duration S       the run (default 27.2)
# Loopback only: launch.sh's Cyclone configuration, gazectl with the same
# CYCLONEDDS_URI and robot id; --prometheus 127.0.0.1:0 --web off.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
out="$repo/out/two-ball" rid=meas900 traj=paper extra=point:1.0,0.3,0.2 green=1.0,0.3,0.2 t1=6 t0=14 dur=27.2
while [ $# -gt 0 ]; do
  case $1 in
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    --out) out=$2; shift 2 ;;
    --robot-id) rid=$2; shift 2 ;;
    --trajectory) traj=$2; shift 2 ;;
    --extra-target) extra=$2; shift 2 ;;
    --green) green=$2; shift 2 ;;
    --track1-at) t1=$2; shift 2 ;;
    --track0-at) t0=$2; shift 2 ;;
    --duration) dur=$2; shift 2 ;;
    *) echo "two-ball-switch.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
export CYCLONEDDS_URI="file://$repo/deploy/cyclonedds-loopback.xml" GAZE_ROBOT_ID=$rid
ctl="$repo/build/bin/gazectl"
log="$out.launch.log"
uptime | tee "$out.uptime.txt"
"$repo/deploy/launch.sh" --camera render --trajectory "$traj" --extra-target "$extra" --duration "$dur" \
  --out "$out" --overwrite --robot-id "$rid" --prometheus 127.0.0.1:0 --web off >"$log" 2>&1 &
lpid=$!
# Until the controller tracks (the camera runs): then the clock of the switches starts.
for _ in $(seq 1 300); do grep -q '| TRACKING |' "$log" 2>/dev/null && break; sleep 0.1; done
grep -q '| TRACKING |' "$log" || { echo "two-ball-switch.sh: the system never tracked (see $log)" >&2; wait $lpid || true; exit 1; }
"$ctl" events --json --duration "$dur" >"$out/events.jsonl" 2>"$out/events.err" &
epid=$!
start=$(date +%s.%N)
: >"$out/switches.txt"
switch() {  # switch AT ID
  sleep "$(python3 -c "import sys,time; print(max(0.0, $start + $1 - time.time()))")"
  local ns rc=0
  ns=$(date +%s%N)
  "$ctl" track "$2" --wait --timeout 7 >"$out/track$2.out" 2>&1 || rc=$?
  echo "$ns $2 $rc $(( ($(date +%s%N) - ns) / 1000000 ))" | tee -a "$out/switches.txt"  # sent_ns id exit wall_ms
}
switch "$t1" 1
switch "$t0" 0
wait $lpid || echo "launch.sh exit $?"
kill "$epid" 2>/dev/null || true
wait "$epid" 2>/dev/null || true
tail -n 22 "$log"
python3 "$repo/scripts/two-ball-analysis.py" "$out" --green "$green" | tee "$out/analysis.md"
