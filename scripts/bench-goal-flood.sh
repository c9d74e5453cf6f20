#!/usr/bin/env bash
# Does a flood of goals delay the 30 ms loop? Starts servo_gateway (simulated
# head), gaze_controller and vision_gateway (simulated camera, static target)
# on the loopback configuration in DDS domain 97, then runs
# build/bin/bench_goal_flood: PHASE seconds without goals, PHASE seconds with
# RATE goals per second from a hostile client. Prints the table of
# docs/GOALS.md. Run it alone on the machine (timing).
# Usage: scripts/bench-goal-flood.sh [PHASE_S] [RATE_HZ]
set -euo pipefail
cd "$(dirname "$0")/.."
phase=${1:-10}
rate=${2:-1000}
[ -x build/bin/bench_goal_flood ] || ./scripts/build.sh -DGAZE_BUILD_TESTS=ON >/dev/null
export CYCLONEDDS_URI="file://$PWD/deploy/cyclonedds-loopback.xml" GAZE_DDS_DOMAIN=97
logs=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$logs"; }
trap cleanup EXIT
build/bin/servo_gateway >"$logs/servo.log" 2>&1 & pids+=($!)
build/bin/gaze_controller >"$logs/controller.log" 2>&1 & pids+=($!)
build/bin/vision_gateway --source sim --trajectory static --min-readers 1 >"$logs/vision.log" 2>&1 & pids+=($!)
build/bin/bench_goal_flood --phase "$phase" --rate "$rate"
kill -INT "${pids[1]}"; sleep 0.5
grep -h "period jitter" "$logs/controller.log" || true
