#!/usr/bin/env bash
# The ROS bridge's latency and cost (docs/BENCHMARKS.md "ROS 2 bridge"):
# servo_gateway (simulated head, joint state every 5 ms) and gaze_ros_bridge
# on DDS domain 98 over loopback;
#  1. bench_ros_bridge measures gaze/joint_state -> rt/<ns>/joint_states
#     (tests/bench_ros_bridge.cpp), and the bridge's CPU over that time;
#  2. then N Foxglove WebSocket clients (tests/ros2_wire/foxglove_client.js,
#     npm's @foxglove/ws-protocol, every channel subscribed and decoded) for
#     the same time, and the bridge's CPU again.
#   scripts/bench-ros-bridge.sh [--duration S] [--clients N]   (default 20 s, 4 clients)
set -euo pipefail
cd "$(dirname "$0")/.."
dur=20 clients=4
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) dur=$2; shift 2 ;;
    --clients) clients=$2; shift 2 ;;
    *) echo "usage: $0 [--duration S] [--clients N]" >&2; exit 2 ;;
  esac
done
export CYCLONEDDS_URI="file://$PWD/deploy/cyclonedds-loopback.xml" GAZE_DDS_DOMAIN=98
total=$((2 * dur + 8))
build/bin/servo_gateway --duration $((total + 1)) >/tmp/bench-ros-servo.log 2>&1 &
servo=$!
build/bin/gaze_ros_bridge --no-realtime --duration "$total" --foxglove 127.0.0.1:0 >/tmp/bench-ros-bridge.log 2>&1 &
bridge=$!
trap 'kill $servo $bridge 2>/dev/null || true' EXIT
sleep 1
hz=$(getconf CLK_TCK)
cpu() { awk '{print $14 + $15}' /proc/$bridge/stat; }
percent() { python3 -c "import sys; print(f'{($2 - $1) / $hz / $dur * 100:.1f}')"; }
t0=$(cpu)
build/bin/bench_ros_bridge --duration "$dur"
t1=$(cpu)
echo "gaze_ros_bridge CPU without Foxglove clients: $(percent "$t0" "$t1") % of one core over $dur s"
url=$(grep -o "ws://[0-9.:]*" /tmp/bench-ros-bridge.log | head -n 1)
pids=()
for i in $(seq "$clients"); do
  node tests/ros2_wire/foxglove_client.js "$url" check "$((dur + 1))" "/tmp/bench-foxglove-$i.json" >/tmp/bench-foxglove-$i.out 2>&1 &
  pids+=($!)
done
sleep 1
t2=$(cpu)
sleep "$dur"
t3=$(cpu)
wait "${pids[@]}" || true
echo "gaze_ros_bridge CPU with $clients Foxglove clients (every channel): $(percent "$t2" "$t3") % of one core over $dur s"
for i in $(seq "$clients"); do grep -o '"/head0/joint_states":[0-9]*' "/tmp/bench-foxglove-$i.json" | sed "s/^/  client $i: /"; done
echo "machine: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load $(cut -d' ' -f1-3 /proc/loadavg)"
