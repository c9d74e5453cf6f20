#!/usr/bin/env bash
# The ROS bridge's latency and cost (docs/BENCHMARKS.md "ROS 2 bridge"):
# servo_gateway (simulated head, joint state every 5 ms) and gaze_ros_bridge
# on DDS domain 98 over loopback, and bench_ros_bridge measuring
# gaze/joint_state -> rt/<ns>/joint_states (tests/bench_ros_bridge.cpp);
# then the bridge's CPU over the run (utime + stime from /proc).
#   scripts/bench-ros-bridge.sh [--duration S]   (default 20)
set -euo pipefail
cd "$(dirname "$0")/.."
dur=20
[ "${1:-}" = --duration ] && dur=$2
export CYCLONEDDS_URI="file://$PWD/deploy/cyclonedds-loopback.xml" GAZE_DDS_DOMAIN=98
build/bin/servo_gateway --duration $((dur + 6)) >/tmp/bench-ros-servo.log 2>&1 &
servo=$!
build/bin/gaze_ros_bridge --no-realtime --duration $((dur + 5)) >/tmp/bench-ros-bridge.log 2>&1 &
bridge=$!
trap 'kill $servo $bridge 2>/dev/null || true' EXIT
sleep 1
ticks0=$(awk '{print $14 + $15}' /proc/$bridge/stat)
build/bin/bench_ros_bridge --duration "$dur"
ticks1=$(awk '{print $14 + $15}' /proc/$bridge/stat)
hz=$(getconf CLK_TCK)
python3 -c "import sys; print(f'gaze_ros_bridge CPU: {($ticks1 - $ticks0) / $hz / $dur * 100:.1f} % of one core over {$dur} s')"
echo "machine: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load $(cut -d' ' -f1-3 /proc/loadavg)"
