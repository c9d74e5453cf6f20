#!/usr/bin/env bash
# The chaos run (issue 22; docs/FAULTS.md "Chaos"): the whole system on the
# namespaced robot network (tests/netns/robot-net.sh: computers vision,
# control and servo), every service supervised as the systemd units do it
# (restarted 1 s after it exits, whatever the reason), and every GAP seconds
# (uniform in MIN..MAX) from the start of the previous one, and at least 5 s
# after it ended, one random fault, drawn
# from a shuffled deck of every kind and target (each card once before any
# repeats: 18 cards, so a few minutes already try every one):
#   kill9 SERVICE          kill -9 of vision_gateway, gaze_controller, servo_gateway or gaze_monitor
#   stop SERVICE S         SIGSTOP for S s (0.2-2), then SIGCONT
#   loss NODE PCT S        PCT % (5-30) packet loss on a computer for S s (5-10)
#   delay NODE MS S        MS ms (20-100) more delay each way on a computer for S s (5-10)
#   clock NODE STEP_S      the realtime clock of the servo or control computer stepped by
#                          STEP_S (+-0.5..5 s; tests/support/clock_shift.c under the services)
#   hog S                  two CPU hogs (as many as CPUs) for S s (5-10)
#   disk S                 the recording's file system (a tmpfs of 64 MB + 0.25 MB per second
#                          of the run: the recordings take about 0.13 MB/s) filled to its
#                          last byte for S s (5-10)
# Observed independently of the services: tests/netns/stall_watch (the
# machine's own stalls: a fault judged on a timing bound during a stall is
# widened once by it, up to 100 ms, or INCONCLUSIVE); tests/netns/js_watch on the servo
# computer writes every joint state (stamp, largest |velocity|, servo mode);
# the monitors (one folder per start, on the tmpfs, copied to OUT/recordings
# at the end) record everything else; every 10 s the
# resident memory and open descriptors of each service. At the end
# scripts/chaos_report.py judges each fault (detected, by what and how fast;
# head at rest within 150 ms when commands stop; stale commands applied;
# back to TRACKING after the service returns; recording gaps outside the
# fault windows) and the resources (flat or growing), prints the table and
# writes OUT/chaos.json.
#
#   sudo scripts/chaos.sh [--duration S] [--gap MIN:MAX] [--seed N] [--out DIR] [--bin DIR] [--kinds LIST] [--secure]
#
#   --duration S   run time [s] (default 300; the issue's goal: 3600 with >= 150 faults)
#   --gap MIN:MAX  seconds from the start of one fault to the start of the next (default 10:30),
#                  and at least 5 s from the end of one to the start of the next
#   --seed N       the fault sequence (default: the time)
#   --out DIR      a new folder (default out/chaos-<UTC time>)
#   --bin DIR      the executables (default build/bin)
#   --kinds LIST   comma-separated subset of kill9,stop,loss,delay,clock,hog,disk (default all)
#   --secure       the robot's default profile, DDS Security (deploy/cyclonedds-robot.xml):
#                  a PKI made for the run (deploy/security/make-pki.sh OUT/pki), each service
#                  with its identity, the observer with the monitor's (default: the plain
#                  robot profile, GAZE_ALLOW_PLAIN_NETWORK=1)
# Root only (namespaces, nftables, a tmpfs mount). Nothing leaves the
# namespaces; everything started is stopped by PID, and the namespaces and
# the tmpfs are removed at the end, on Ctrl-C and on errors.
# Exit status: chaos_report.py's (0 every goal met, 1 not, 3 inconclusive: a
# timing goal missed during a machine stall above the cap), 2 bad arguments or set-up.
set -uo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
duration=300 gap=10:30 seed=$(date +%s) out="" bin="$repo/build/bin" kinds=kill9,stop,loss,delay,clock,hog,disk secure=0
usage() { sed -n '2,/^set -uo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration=$2; shift 2 ;;
    --gap) gap=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --kinds) kinds=$2; shift 2 ;;
    --secure) secure=1; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "chaos.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ $duration =~ ^[0-9]+$ ]] || { echo "chaos.sh: --duration: whole seconds, got '$duration'" >&2; exit 2; }
[[ $gap =~ ^([0-9]+):([0-9]+)$ ]] && [ "${BASH_REMATCH[1]}" -le "${BASH_REMATCH[2]}" ] ||
  { echo "chaos.sh: --gap: MIN:MAX seconds, MIN <= MAX, got '$gap'" >&2; exit 2; }
gap_min=${BASH_REMATCH[1]} gap_max=${BASH_REMATCH[2]}
[ "$(id -u)" -eq 0 ] || { echo "chaos.sh: must run as root (network namespaces, nftables, tmpfs)" >&2; exit 2; }
for exe in vision_gateway gaze_controller servo_gateway gaze_monitor js_watch stall_watch tap_delay; do
  [ -x "$bin/$exe" ] || { echo "chaos.sh: $bin/$exe not found: build first (scripts/build.sh)" >&2; exit 2; }
done
shift_lib=$(ls "$bin/../tests/libgaze_clock_shift.so" 2>/dev/null || true)
[ -n "$shift_lib" ] || { echo "chaos.sh: libgaze_clock_shift.so not found next to $bin (build the tests)" >&2; exit 2; }
[ -n "$out" ] || out="$repo/out/chaos-$(date -u +%Y%m%dT%H%M%SZ)"
[ -e "$out" ] && { echo "chaos.sh: $out exists: choose a new --out" >&2; exit 2; }
mkdir -p "$out/logs" "$out/rec" "$out/run"
out=$(cd "$out" && pwd)
RANDOM=$seed

# The delay forwarder of --bin (robot-net.sh looks next to itself otherwise:
# from another checkout it found none, and every delay card did nothing).
export GAZE_NETNS_ID=chaos$$ GAZE_NETNS_RUNDIR="$out/netns" GAZE_TAP_DELAY="$bin/tap_delay"
net="$repo/tests/netns/robot-net.sh"
domain=121
node_env=(GAZE_NET_IFACE=gaze0 GAZE_PEER_VISION=10.77.0.11 GAZE_PEER_CONTROL=10.77.0.12
          GAZE_PEER_SERVO=10.77.0.13 GAZE_DDS_DOMAIN=$domain GAZE_ROBOT_ID=chaos)
if [ $secure = 1 ]; then
  # The grants are per robot id (its partition): this run's.
  GAZE_ROBOT_ID=chaos "$repo/deploy/security/make-pki.sh" "$out/pki" >"$out/logs/make-pki.log" 2>&1 ||
    { echo "chaos.sh: make-pki.sh failed (see $out/logs/make-pki.log)" >&2; exit 2; }
  node_env+=(CYCLONEDDS_URI="file://$repo/deploy/cyclonedds-robot.xml" GAZE_SECURITY_DIR="$out/pki")
else
  node_env+=(CYCLONEDDS_URI="file://$repo/deploy/cyclonedds-robot-plain.xml" GAZE_ALLOW_PLAIN_NETWORK=1)
fi
identity() { echo "GAZE_IDENTITY=$1"; }  # each process's own (used by the secure profile only)
faults="$out/faults.tsv" events="$out/events.tsv"
now_ns() { date +%s%N; }
event() { echo -e "$(now_ns)\t$*" >> "$events"; }

# The end, for the supervisors and the sampler (background subshells): a file.
running() { [ ! -e "$out/run/stopping" ]; }
stopping=0 sup_pids=() sampler=""
cleanup() {
  [ $stopping = 2 ] && return
  trap - INT TERM
  stopping=1
  touch "$out/run/stopping"
  local f
  for f in "$out"/run/*.pid; do [ -f "$f" ] && kill -CONT "$(cat "$f")" 2>/dev/null; done
  for f in "$out"/run/*.pid; do [ -f "$f" ] && kill -TERM "$(cat "$f")" 2>/dev/null; done
  [ -n "$sampler" ] && kill "$sampler" 2>/dev/null
  for p in "${sup_pids[@]}"; do wait "$p" 2>/dev/null; done
  "$net" down >/dev/null 2>&1
  rm -f "$out/rec/fill" 2>/dev/null
  mkdir -p "$out/recordings" && cp -a "$out"/rec/. "$out/recordings/" 2>/dev/null
  umount "$out/rec" 2>/dev/null && rmdir "$out/rec"
  stopping=2
}
trap 'echo "chaos.sh: interrupted"; cleanup; exit 130' INT TERM
"$net" down >/dev/null 2>&1
"$net" up >"$out/logs/robot-net.log" 2>&1 || { echo "chaos.sh: robot-net.sh up failed (see $out/logs/robot-net.log)" >&2; cleanup; exit 2; }
mount -t tmpfs -o size=$(( 64 + duration / 4 ))m chaos-rec "$out/rec" || { echo "chaos.sh: cannot mount the recording tmpfs" >&2; cleanup; exit 2; }
for n in servo control; do head -c 8 /dev/zero > "$out/run/clock-$n"; done

# supervise NAME NODE CMD...: runs CMD in NODE's namespace, restarted 1 s
# after every exit (systemd's Restart=always, RestartSec=1) until the end;
# the running process's PID in run/NAME.pid, every start and exit in events.tsv.
supervise() {
  local name=$1 node=$2; shift 2
  local n=0
  while running; do
    n=$((n + 1))
    local cmd=("$@")
    [ "$name" = gaze_monitor ] && cmd+=(--out "$out/rec/mon-$n")
    ip netns exec "gaze-$GAZE_NETNS_ID-$node" env "${node_env[@]}" "$(identity "$name")" "${cmd[@]}" >>"$out/logs/$name.log" 2>&1 &
    local pid=$!
    echo "$pid" > "$out/run/$name.pid"
    event "start\t$name\t$pid\t$n"
    wait "$pid"
    local rc=$?
    event "exit\t$name\t$pid\t$rc"
    running && sleep 1
  done
}
shifted=(LD_PRELOAD="$shift_lib")
echo "== chaos: ${duration} s, faults every ${gap_min}-${gap_max} s (seed $seed), kinds $kinds; $([ $secure = 1 ] && echo "DDS Security (robot profile)" || echo "plain robot profile"); out $out"
supervise servo_gateway servo env "${shifted[@]}" GAZE_CLOCK_SHIFT_FILE="$out/run/clock-servo" \
  "$bin/servo_gateway" --config "$repo/config/gaze.yaml" & sup_pids+=($!)
"$bin/stall_watch" "$out/stalls.txt" 10 >"$out/logs/stall_watch.log" 2>&1 &
echo $! > "$out/run/stall_watch.pid"
ip netns exec "gaze-$GAZE_NETNS_ID-servo" env "${node_env[@]}" "$(identity gaze_monitor)" GAZE_JS_WATCH_VELOCITY=1 \
  "$bin/js_watch" "$out/js_watch.txt" "$repo/config/gaze.yaml" >"$out/logs/js_watch.log" 2>&1 &
echo $! > "$out/run/js_watch.pid"
supervise gaze_controller control env "${shifted[@]}" GAZE_CLOCK_SHIFT_FILE="$out/run/clock-control" \
  "$bin/gaze_controller" --config "$repo/config/gaze.yaml" & sup_pids+=($!)
supervise gaze_monitor control "$bin/gaze_monitor" --config "$repo/config/gaze.yaml" --quiet & sup_pids+=($!)
supervise vision_gateway vision "$bin/vision_gateway" --config "$repo/config/gaze.yaml" --source sim \
  --trajectory figure8 --duration $((duration + 60)) & sup_pids+=($!)

# Resources every 10 s: t_ns name pid rss_kb fds.
( while running; do
    for f in "$out"/run/*.pid; do
      p=$(cat "$f" 2>/dev/null) || continue
      rss=$(awk '/^VmRSS/ {print $2}' "/proc/$p/status" 2>/dev/null) || continue
      [ -n "$rss" ] || continue
      fds=$(ls "/proc/$p/fd" 2>/dev/null | wc -l)
      echo -e "$(now_ns)\t$(basename "$f" .pid)\t$p\t$rss\t$fds"
    done >> "$out/resources.tsv"
    sleep 10
  done ) & sampler=$!

uniform() { python3 -c "import random,sys; random.seed($RANDOM); print(f'{random.uniform($1, $2):.2f}')"; }
IFS=, read -r -a kind_list <<< "$kinds"
services=(vision_gateway gaze_controller servo_gateway gaze_monitor)
nodes=(vision control servo)
echo -e "start_ns\tend_ns\tkind\ttarget\tparameter" > "$faults"
# The deck: every kind with every target it has, shuffled (seeded), drawn in
# order, reshuffled when it is empty.
deck=() cards=()
for k in "${kind_list[@]}"; do
  case "$k" in
    kill9|stop) for t in "${services[@]}"; do cards+=("$k:$t"); done ;;
    loss|delay) for t in "${nodes[@]}"; do cards+=("$k:$t"); done ;;
    clock) cards+=("clock:servo" "clock:control") ;;
    hog) cards+=("hog:cpu") ;;
    disk) cards+=("disk:recording") ;;
    *) echo "chaos.sh: --kinds: unknown kind '$k'" >&2; cleanup; exit 2 ;;
  esac
done
draw() {  # the next card into $card
  if [ ${#deck[@]} -eq 0 ]; then
    mapfile -t deck < <(printf '%s\n' "${cards[@]}" | python3 -c "import random,sys; l=sys.stdin.read().split(); random.seed($RANDOM); random.shuffle(l); print('\n'.join(l))")
  fi
  card=${deck[0]}
  deck=("${deck[@]:1}")
}
fault() {  # one fault (KIND TARGET); appends its line to faults.tsv when it is over
  # The parameters are drawn first (python's start-up takes 50-300 ms): t0 is
  # the instant the fault is applied.
  local kind=$1 target=$2 t0 param="" s=""
  case "$kind" in
    stop) param=$(uniform 0.2 2.0) ;;
    loss) param=$((5 + RANDOM % 26)); s=$(uniform 5 10) ;;
    delay) param=$((20 + RANDOM % 81)); s=$(uniform 5 10) ;;
    clock) param=$(python3 -c "import random; random.seed($RANDOM); s=random.uniform(0.5,5); print(f'{s if random.random()<0.5 else -s:.2f}')") ;;
    hog|disk) param=$(uniform 5 10) ;;
  esac
  t0=$(now_ns)
  case "$kind" in
    kill9)
      kill -9 "$(cat "$out/run/$target.pid")" 2>/dev/null ;;
    stop)
      local p; p=$(cat "$out/run/$target.pid")
      kill -STOP "$p" 2>/dev/null; sleep "$param"; kill -CONT "$p" 2>/dev/null ;;
    loss|delay)
      # A fault that could not be applied is recorded as such (chaos_report.py fails the run on it).
      local unit=%; [ "$kind" = delay ] && unit=ms
      if "$net" "$kind" "$target" "$param" >>"$out/logs/robot-net.log" 2>&1; then
        sleep "$s"; "$net" heal "$target" >>"$out/logs/robot-net.log" 2>&1
        param="$param$unit ${s}s"
      else
        param="NOT-APPLIED($param$unit)"
        echo "chaos.sh: $kind $target: robot-net.sh failed (see $out/logs/robot-net.log)" >&2
      fi ;;
    clock)
      # The shift is mmap'ed by the services: it takes effect when written (t0: that instant).
      t0=$(python3 - "$out/run/clock-$target" "$param" <<'PY'
import struct, sys, time
path, step = sys.argv[1], float(sys.argv[2])
with open(path, "r+b") as f:
    old = struct.unpack("<q", f.read(8))[0]
    f.seek(0)
    f.write(struct.pack("<q", old + int(step * 1e9)))
    f.flush()
    print(time.time_ns())
PY
) ;;
    hog)
      target=cpu
      local hp=() i
      for i in $(seq "$(nproc)"); do timeout "$param" sh -c 'while :; do :; done' & hp+=($!); done
      wait "${hp[@]}" 2>/dev/null ;;
    disk)
      target=recording
      dd if=/dev/zero of="$out/rec/fill" bs=1M >/dev/null 2>&1  # until it is full
      sleep "$param"; rm -f "$out/rec/fill" ;;
  esac
  echo -e "$t0\t$(now_ns)\t$kind\t$target\t$param" >> "$faults"
  echo "$(date -u +%H:%M:%S) fault: $kind $target $param"
}
sleep 8  # start-up: discovery, the first target, tracking
# A fault every GAP s (uniform MIN..MAX, whole seconds) from the start of the
# previous one, and at least 5 s after it ended (its recovery).
ms() { echo $(( $(date +%s%N) / 1000000 )); }
t_end=$(( $(ms) + duration * 1000 )) next=$(ms) prev_end=0
while :; do
  g=$(( gap_min + RANDOM % (gap_max - gap_min + 1) ))
  next=$(( next + g * 1000 ))
  [ $next -lt $(( prev_end + 5000 )) ] && next=$(( prev_end + 5000 ))
  [ $next -ge $t_end ] && break
  wait_ms=$(( next - $(ms) ))
  [ $wait_ms -gt 0 ] && sleep "$(printf '%d.%03d' $((wait_ms / 1000)) $((wait_ms % 1000)))"
  next=$(ms)
  draw
  fault "${card%%:*}" "${card#*:}"
  prev_end=$(ms)
done
sleep 5  # the last fault's recovery
echo "== stopping"
kill -TERM "$(cat "$out/run/js_watch.pid")" "$(cat "$out/run/stall_watch.pid")" 2>/dev/null
cleanup
python3 "$repo/scripts/chaos_report.py" "$out"
