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
#   robot-net.sh partition NODE [in|out]
#                                   drop every packet on NODE's interface: both ways
#                                   (default), only those NODE receives (in) or only
#                                   those it sends (out)
#   robot-net.sh delay NODE MS [JITTER_MS]
#                                   delay every frame NODE sends and every frame it
#                                   receives by MS ms (each uniform in MS +- JITTER_MS),
#                                   order kept: tap_delay between two TAP devices in
#                                   the bridge namespace (below); MS 0 removes it
#   robot-net.sh heal NODE          remove NODE's loss, partition and delay
#   robot-net.sh status             namespaces, addresses, rules, delays
#
# GAZE_NETNS_ID (default: manual) names this network, so that parallel runs
# never collide: namespaces gaze-$ID-vision, gaze-$ID-control, gaze-$ID-servo
# (10.77.0.11, .12, .13 /24 on interface `gaze0`, lo up) and gaze-$ID-bridge
# holding the bridge `br0` that joins their veth peers. Nothing is created in,
# or changed in, the root namespace: the veth pairs are created directly
# between the bridge namespace and each node's namespace.
#
# Delay (this kernel has no sch_netem): `delay NODE MS` creates, in the bridge
# namespace, a bridge NODE-d and starts tap_delay (tests/netns/tap_delay.cpp)
# there with two TAP devices NODE-tn (enslaved to NODE-d) and NODE-tb
# (enslaved to br0), then moves the node's veth end from br0 to NODE-d:
#   node gaze0 = veth = NODE -- NODE-d -- NODE-tn ~tap_delay~ NODE-tb -- br0
# The node's own interface, address and MAC are untouched (services keep
# running). Removing it moves the veth end back to br0, then ends tap_delay
# by the PID in $GAZE_NETNS_RUNDIR/ID/delay-NODE.pid (default
# /run/gaze-netns/ID; its counters are printed, the TAPs vanish with it) and
# deletes NODE-d. The forwarder runs SCHED_FIFO $GAZE_TAP_DELAY_FIFO (95:
# above the services, it stands in for the wire). Its binary:
# $GAZE_TAP_DELAY, else build/bin/tap_delay or build-*/bin/tap_delay of this
# source tree, else tap_delay on the PATH.
#
# Cyclone DDS inside a node: CYCLONEDDS_URI=deploy/cyclonedds-robot-plain.xml (and GAZE_ALLOW_PLAIN_NETWORK=1) with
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
RUNDIR="${GAZE_NETNS_RUNDIR:-/run/gaze-netns}/$ID"
FIFO=${GAZE_TAP_DELAY_FIFO:-95}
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
# True when every PORT of a bridge in the bridge namespace is forwarding.
forwarding() {
  local p
  for p in "$@"; do
    bridge -n "$BR" link show dev "$p" 2>/dev/null | grep -q "state forwarding" || return 1
  done
}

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
    done
    forwarding "${NODES[@]}" || ok=0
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

tap_delay_bin() {
  if [ -n "${GAZE_TAP_DELAY:-}" ]; then
    echo "$GAZE_TAP_DELAY"
    return 0
  fi
  local root b
  root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
  for b in "$root"/build/bin/tap_delay "$root"/build-*/bin/tap_delay; do
    [ -x "$b" ] && { echo "$b"; return 0; }
  done
  command -v tap_delay && return 0
  echo "robot-net: tap_delay not found (build the tap_delay target, or set GAZE_TAP_DELAY)" >&2
  exit 1
}

# True while PID runs (an exited process waiting to be reaped, state Z, has
# already released its devices: it is gone).
running() {
  local st
  st=$(sed 's/.*) //' /proc/"$1"/stat 2>/dev/null | cut -d' ' -f1)
  [ -n "$st" ] && [ "$st" != Z ]
}

# PID of NODE's forwarder if it is running (and is tap_delay), else nothing.
delay_pid() {
  local f="$RUNDIR/delay-$1.pid" pid
  [ -f "$f" ] || return 0
  pid=$(cat "$f")
  [[ $pid =~ ^[0-9]+$ ]] && running "$pid" && [ "$(cat /proc/"$pid"/comm 2>/dev/null)" = tap_delay ] && echo "$pid"
  return 0
}

undelay() {  # NODE
  local n=$1 pid
  if has_ns "$BR" && ip -n "$BR" link show "$n-d" >/dev/null 2>&1; then
    # The direct path first (traffic resumes at once), then the forwarder goes.
    ip -n "$BR" link show "$n" >/dev/null 2>&1 && ip -n "$BR" link set "$n" master br0
  fi
  pid=$(delay_pid "$n")
  if [ -n "$pid" ]; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 1 300); do
      running "$pid" || break
      sleep 0.01
    done
    running "$pid" && kill -KILL "$pid" 2>/dev/null
    grep -h "^tap_delay: .*->" "$RUNDIR/delay-$n.log" 2>/dev/null | sed "s/^/robot-net: $n: /" || true
  fi
  rm -f "$RUNDIR/delay-$n.pid"
  if has_ns "$BR"; then
    ip -n "$BR" link del "$n-d" >/dev/null 2>&1 || true
  fi
  return 0
}

delay() {  # NODE MS JITTER_MS
  local n=$1 ms=$2 jit=$3 bin pid
  has_ns "$BR" && has_ns "$(ns "$n")" || {
    echo "robot-net: network $ID is not up" >&2
    exit 1
  }
  undelay "$n"
  awk -v m="$ms" 'BEGIN { exit !(m == 0) }' && return 0
  bin=$(tap_delay_bin)
  mkdir -p "$RUNDIR"
  ip -n "$BR" link add "$n-d" type bridge
  ip -n "$BR" link set "$n-d" up
  # `ip netns exec` execs: $! is the forwarder's own PID.
  ip netns exec "$BR" "$bin" --tap-a "$n-tn" --tap-b "$n-tb" --delay-ms "$ms" --jitter-ms "$jit" \
    --sched-fifo "$FIFO" >"$RUNDIR/delay-$n.log" 2>&1 </dev/null &
  pid=$!
  echo "$pid" >"$RUNDIR/delay-$n.pid"
  for _ in $(seq 1 500); do
    ip -n "$BR" link show "$n-tb" >/dev/null 2>&1 && break
    running "$pid" || break
    sleep 0.01
  done
  if ! ip -n "$BR" link show "$n-tb" >/dev/null 2>&1; then
    echo "robot-net: tap_delay for $n did not start:" >&2
    cat "$RUNDIR/delay-$n.log" >&2 || true
    undelay "$n"
    exit 1
  fi
  ip -n "$BR" link set "$n-tn" master "$n-d"
  ip -n "$BR" link set "$n-tn" up
  ip -n "$BR" link set "$n-tb" master br0
  ip -n "$BR" link set "$n-tb" up
  ip -n "$BR" link set "$n" master "$n-d"  # from here on NODE's frames cross the forwarder
  for _ in $(seq 1 50); do
    forwarding "$n" "$n-tn" "$n-tb" && return 0
    sleep 0.1
  done
  echo "robot-net: network $ID: the delay ports of $n did not come up" >&2
  return 1
}

down() {
  for n in "${NODES[@]}"; do undelay "$n"; done
  rm -rf "$RUNDIR"
  rmdir "$(dirname "$RUNDIR")" 2>/dev/null || true  # the parent too, once no other network uses it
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

rules() {  # NODE VERDICT-EXPRESSION [in|out|both]
  local N in_rule="" out_rule=""
  N=$(ns "$1")
  has_ns "$N" || {
    echo "robot-net: network $ID is not up" >&2
    exit 1
  }
  ip netns exec "$N" nft delete table inet gaze_fault >/dev/null 2>&1 || true
  [ -n "$2" ] || return 0
  case "${3:-both}" in
    in) in_rule="iifname \"$IFACE\" $2" ;;
    out) out_rule="oifname \"$IFACE\" $2" ;;
    *) in_rule="iifname \"$IFACE\" $2"; out_rule="oifname \"$IFACE\" $2" ;;
  esac
  ip netns exec "$N" nft -f - <<EOF
table inet gaze_fault {
  chain in {
    type filter hook input priority 0; policy accept;
    $in_rule
  }
  chain out {
    type filter hook output priority 0; policy accept;
    $out_rule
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
  partition)
    need_root
    [ $# -eq 1 ] || { [ $# -eq 2 ] && [[ $2 =~ ^(in|out)$ ]]; } || { echo "usage: robot-net.sh partition NODE [in|out]" >&2; exit 2; }
    check_node "$1"
    rules "$1" "drop" "${2:-both}"
    ;;
  delay)
    need_root
    { [ $# -eq 2 ] || [ $# -eq 3 ]; } && [[ $2 =~ ^[0-9]+(\.[0-9]+)?$ ]] && [[ ${3:-0} =~ ^[0-9]+(\.[0-9]+)?$ ]] &&
      awk -v m="$2" -v j="${3:-0}" 'BEGIN { exit !(m <= 10000 && j <= m) }' ||
      { echo "usage: robot-net.sh delay NODE MS(0-10000) [JITTER_MS(0-MS)]" >&2; exit 2; }
    check_node "$1"
    delay "$1" "$2" "${3:-0}"
    ;;
  heal) need_root; [ $# -eq 1 ] || { echo "usage: robot-net.sh heal NODE" >&2; exit 2; }; check_node "$1"; rules "$1" ""; undelay "$1" ;;
  env)
    echo "GAZE_NET_IFACE=$IFACE GAZE_PEER_VISION=${ADDR[vision]} GAZE_PEER_CONTROL=${ADDR[control]} GAZE_PEER_SERVO=${ADDR[servo]}"
    ;;
  status)
    for n in "${NODES[@]}"; do
      N=$(ns "$n")
      if has_ns "$N"; then
        echo "$N: $(ip -n "$N" -br addr show dev "$IFACE" 2>/dev/null)"
        ip netns exec "$N" nft list table inet gaze_fault 2>/dev/null | sed 's/^/    /' || true
        pid=$(delay_pid "$n")
        [ -z "$pid" ] || echo "    delay: tap_delay PID $pid, $(grep -m1 -o 'delay .*' "$RUNDIR/delay-$n.log" 2>/dev/null)"
      else
        echo "$N: absent"
      fi
    done
    has_ns "$BR" && echo "$BR: $(ip -n "$BR" -br link show master br0 | awk '{print $1}' | tr '\n' ' ')" || echo "$BR: absent"
    ;;
  *)
    echo "usage: robot-net.sh up|down|exec NODE CMD...|loss NODE PCT|partition NODE [in|out]|delay NODE MS [JITTER_MS]|heal NODE|env|status" >&2
    exit 2
    ;;
esac
