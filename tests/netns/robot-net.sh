#!/usr/bin/env bash
# The robot network in network namespaces, for tests (root only).
#
#   robot-net.sh up                 create the network (idempotent)
#   robot-net.sh down               remove everything `up` created (idempotent);
#                                   first kills the processes still running in
#                                   its namespaces (by PID, `ip netns pids`)
#   robot-net.sh exec NODE CMD...   run CMD inside node NODE (vision|control|servo)
#   robot-net.sh loss NODE PCT      drop PCT % of the packets on NODE's interface,
#                                   both ways (nftables numgen; 0 = no loss)
#   robot-net.sh partition NODE     drop every packet on NODE's interface, both ways
#   robot-net.sh heal NODE          remove NODE's loss or partition rules
#   robot-net.sh status             namespaces, addresses, rules
#
# GAZE_NETNS_ID (default: manual) names this network, so that parallel runs
# never collide: namespaces gaze-$ID-vision, gaze-$ID-control, gaze-$ID-servo
# (10.77.0.11, .12, .13 /24 on interface `gaze0`, lo up) and gaze-$ID-bridge
# holding the bridge `br0` that joins their veth peers. Nothing is created in,
# or changed in, the root namespace: the veth pairs are created directly
# between the bridge namespace and each node's namespace.
#
# Cyclone DDS inside a node: CYCLONEDDS_URI=deploy/cyclonedds-robot.xml with
# GAZE_NET_IFACE=gaze0 GAZE_PEER_VISION=10.77.0.11 GAZE_PEER_CONTROL=10.77.0.12
# GAZE_PEER_SERVO=10.77.0.13 (`robot-net.sh env` prints them).
set -euo pipefail

ID=${GAZE_NETNS_ID:-manual}
if ! [[ $ID =~ ^[A-Za-z0-9]{1,20}$ ]]; then
  echo "robot-net: GAZE_NETNS_ID must be 1-20 letters or digits, got '$ID'" >&2
  exit 2
fi
NODES=(vision control servo)
declare -A ADDR=([vision]=10.77.0.11 [control]=10.77.0.12 [servo]=10.77.0.13)
IFACE=gaze0
BR="gaze-$ID-bridge"
ns() { echo "gaze-$ID-$1"; }

need_root() {
  if [ "$(id -u)" -ne 0 ]; then
    echo "robot-net: must run as root" >&2
    exit 2
  fi
}
check_node() {
  [[ -n ${ADDR[$1]+x} ]] || {
    echo "robot-net: unknown node '$1' (vision|control|servo)" >&2
    exit 2
  }
}
has_ns() { ip netns list 2>/dev/null | awk '{print $1}' | grep -qx "$1"; }

up() {
  has_ns "$BR" || ip netns add "$BR"
  ip -n "$BR" link set lo up
  ip -n "$BR" link show br0 >/dev/null 2>&1 || ip -n "$BR" link add br0 type bridge
  ip -n "$BR" link set br0 up
  for n in "${NODES[@]}"; do
    local N
    N=$(ns "$n")
    has_ns "$N" || ip netns add "$N"
    ip -n "$N" link set lo up
    if ! ip -n "$N" link show "$IFACE" >/dev/null 2>&1; then
      # A stale bridge-side end (a node namespace removed by hand) goes first.
      ip -n "$BR" link del "$n" >/dev/null 2>&1 || true
      ip -n "$BR" link add "$n" type veth peer name "$IFACE" netns "$N"
    fi
    ip -n "$BR" link set "$n" master br0
    ip -n "$BR" link set "$n" up
    ip -n "$N" addr replace "${ADDR[$n]}/24" dev "$IFACE"
    ip -n "$N" link set "$IFACE" up
  done
  # Wait for the links to be up: each node's interface (veth carrier) and
  # each bridge port forwarding (no STP on br0: at once).
  for _ in $(seq 1 50); do
    local ok=1
    for n in "${NODES[@]}"; do
      [ "$(ip netns exec "$(ns "$n")" cat /sys/class/net/$IFACE/operstate 2>/dev/null)" = up ] || ok=0
      bridge -n "$BR" link show dev "$n" 2>/dev/null | grep -q "state forwarding" || ok=0
    done
    [ $ok -eq 1 ] && return 0
    sleep 0.1
  done
  echo "robot-net: network $ID: the links did not come up" >&2
  return 1
}

kill_in() {
  local N=$1 pids
  has_ns "$N" || return 0
  pids=$(ip netns pids "$N" 2>/dev/null || true)
  [ -n "$pids" ] || return 0
  # shellcheck disable=SC2086
  kill -TERM $pids 2>/dev/null || true
  for _ in $(seq 1 30); do
    pids=$(ip netns pids "$N" 2>/dev/null || true)
    [ -n "$pids" ] || return 0
    sleep 0.1
  done
  # shellcheck disable=SC2086
  kill -KILL $pids 2>/dev/null || true
}

down() {
  for n in "${NODES[@]}"; do kill_in "$(ns "$n")"; done
  for n in "${NODES[@]}"; do
    local N
    N=$(ns "$n")
    has_ns "$N" && ip netns del "$N"
  done
  # Deleting a node namespace deletes its veth end and so the peer in the bridge.
  if has_ns "$BR"; then
    kill_in "$BR"
    ip netns del "$BR"
  fi
  return 0
}

rules() {  # NODE VERDICT-EXPRESSION
  local N
  N=$(ns "$1")
  has_ns "$N" || {
    echo "robot-net: network $ID is not up" >&2
    exit 1
  }
  ip netns exec "$N" nft delete table inet gaze_fault >/dev/null 2>&1 || true
  [ -n "$2" ] || return 0
  ip netns exec "$N" nft -f - <<EOF
table inet gaze_fault {
  chain in {
    type filter hook input priority 0; policy accept;
    iifname "$IFACE" $2
  }
  chain out {
    type filter hook output priority 0; policy accept;
    oifname "$IFACE" $2
  }
}
EOF
}

cmd=${1:-}
shift || true
case "$cmd" in
  up) need_root; up ;;
  down) need_root; down ;;
  exec)
    need_root
    [ $# -ge 2 ] || { echo "usage: robot-net.sh exec NODE CMD..." >&2; exit 2; }
    check_node "$1"
    N=$(ns "$1")
    shift
    exec ip netns exec "$N" "$@"
    ;;
  loss)
    need_root
    [ $# -eq 2 ] && [[ $2 =~ ^[0-9]+$ ]] && [ "$2" -le 100 ] || { echo "usage: robot-net.sh loss NODE PCT(0-100)" >&2; exit 2; }
    check_node "$1"
    if [ "$2" -eq 0 ]; then rules "$1" ""; else rules "$1" "numgen random mod 100 < $2 drop"; fi
    ;;
  partition) need_root; [ $# -eq 1 ] || exit 2; check_node "$1"; rules "$1" "drop" ;;
  heal) need_root; [ $# -eq 1 ] || exit 2; check_node "$1"; rules "$1" "" ;;
  env)
    echo "GAZE_NET_IFACE=$IFACE GAZE_PEER_VISION=${ADDR[vision]} GAZE_PEER_CONTROL=${ADDR[control]} GAZE_PEER_SERVO=${ADDR[servo]}"
    ;;
  status)
    for n in "${NODES[@]}"; do
      N=$(ns "$n")
      if has_ns "$N"; then
        echo "$N: $(ip -n "$N" -br addr show dev "$IFACE" 2>/dev/null)"
        ip netns exec "$N" nft list table inet gaze_fault 2>/dev/null | sed 's/^/    /' || true
      else
        echo "$N: absent"
      fi
    done
    has_ns "$BR" && echo "$BR: $(ip -n "$BR" -br link show master br0 | awk '{print $1}' | tr '\n' ' ')" || echo "$BR: absent"
    ;;
  *)
    echo "usage: robot-net.sh up|down|exec NODE CMD...|loss NODE PCT|partition NODE|heal NODE|env|status" >&2
    exit 2
    ;;
esac
