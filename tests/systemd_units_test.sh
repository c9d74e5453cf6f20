#!/usr/bin/env bash
# The shipped systemd units (deploy/systemd) under a real systemd: PID 1 of a
# container this test makes with unshare (its own PID, mount, UTS, IPC and
# network namespaces: only its own loopback, nothing leaves it; /etc, /run
# and /var/lib overlaid, the host untouched). The installed prefix
# (cmake --install) as GAZE_PREFIX, the units as shipped plus two test
# drop-ins (the simulated head and camera instead of the UDP boards and
# image processing). Checks, each against systemd's own view:
#  1. Type=notify: all four units reach active/running (READY=1 sent);
#  2. they run as the dedicated user gaze, with no capability (CapEff 0),
#     NoNewPrivs, and the monitor records into its StateDirectory
#     /var/lib/gaze (the recording's cycles grow);
#  3. WatchdogSec: the servo gateway frozen (SIGSTOP) is killed by systemd
#     for its missing WATCHDOG=1 and restarted (NRestarts, the journal's
#     "Watchdog timeout") within WatchdogSec plus 3 s;
#  4. RestartPreventExitStatus=2: the vision gateway started on a bad
#     configuration exits 2 and stays failed (no restart);
#  5. the units pass `systemd-analyze verify` inside (scripts/check-units.sh
#     does the exposure scores).
# Catches: a unit without WatchdogSec or a service that does not ping
# (check 3), a service that never sends READY=1 (check 1 times out), a unit
# that restarts a bad configuration forever (check 4).
# Needs root and /lib/systemd/systemd: skipped (status 77) otherwise.
# usage: systemd_units_test.sh BUILD_DIR DDS_DOMAIN
set -uo pipefail
build=$(cd "$1" && pwd)
domain=$2
repo=$(cd "$(dirname "$0")/.." && pwd)
skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*" >&2; dump; exit 1; }
[ "$(id -u)" = 0 ] || skip "needs root (a container with its own systemd)"
[ -x /lib/systemd/systemd ] || skip "no /lib/systemd/systemd"
for t in unshare nsenter mount; do command -v $t >/dev/null || skip "no $t"; done
# The units' paths must be visible inside them: not under /tmp, /var/tmp
# (PrivateTmp) nor /home, /root (ProtectHome).
work="$build/test-output/systemd_units"
rm -rf "$work" && mkdir -p "$work" || fail "mkdir $work"
init_pid=""
unshare_pid=""
dump() {
  [ -n "$init_pid" ] || return 0
  echo "---- systemctl status (inside) ----" >&2
  inside systemctl --no-pager status 'gaze-*' 2>&1 | head -60 >&2
  echo "---- journal (inside, last 60 lines) ----" >&2
  inside journalctl --no-pager -n 60 2>&1 >&2
}
cgroups() { find /sys/fs/cgroup -mindepth 1 -maxdepth 6 -type d 2>/dev/null | sort; }
cleanup() {
  if [ -n "$init_pid" ]; then inside systemctl poweroff >/dev/null 2>&1; fi
  if [ -n "$unshare_pid" ]; then
    for _ in $(seq 50); do kill -0 "$unshare_pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$unshare_pid" 2>/dev/null
    [ -n "$init_pid" ] && kill -9 "$init_pid" 2>/dev/null
    sleep 0.2
    # The container's systemd made its cgroups in the host's hierarchies: remove
    # the ones it left (empty ones only: rmdir refuses the others), deepest first.
    [ -f "$work/cgroups.before" ] && cgroups | comm -13 "$work/cgroups.before" - | sort -r | xargs -r rmdir 2>/dev/null
  fi
  return 0
}
trap cleanup EXIT
inside() { nsenter -t "$init_pid" -m -p -n -u -i -- env SYSTEMD_PAGER= "$@"; }

prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" >"$work/install.log" 2>&1 || { cat "$work/install.log"; fail "cmake --install"; }
units="$prefix/share/gaze/deploy/systemd"
[ -f "$units/gaze-servo-gateway.service" ] || fail "no units installed in $units"

# The container's /etc: an overlay whose upper layer gets the user gaze,
# /etc/gaze and only the gaze units (the host's enabled units hidden).
ovl="$work/ovl"  # a tmpfs inside the container: the overlay's upper and work layers
mkdir -p "$ovl" "$work/etc-gaze" "$work/units"
# Inside, the prefix is bind-mounted at /etc/gaze/prefix (in the /etc
# overlay): a build directory under /tmp or /home (a clone there) is hidden
# from the services by the container's own /tmp and by the units'
# PrivateTmp=yes and ProtectHome=yes (exit 127: the binary not found).
inner_prefix=/etc/gaze/prefix
cat >"$work/etc-gaze/gaze.env" <<EOF
GAZE_PREFIX=$inner_prefix
GAZE_CONFIG=$inner_prefix/share/gaze/config/gaze.yaml
GAZE_DDS_DOMAIN=$domain
GAZE_ROBOT_ID=units
CYCLONEDDS_URI=file://$inner_prefix/share/gaze/deploy/cyclonedds-loopback.xml
EOF
cp "$units"/*.service "$work/units/"
mkdir -p "$work/units/gaze-servo-gateway.service.d" "$work/units/gaze-vision-gateway.service.d"
# Test drop-ins: the simulated head and camera (the paper's trajectory, then at rest).
cat >"$work/units/gaze-servo-gateway.service.d/test.conf" <<'EOF'
[Service]
ExecStart=
ExecStart=/bin/sh -c 'exec "$GAZE_PREFIX/bin/servo_gateway" --config "$GAZE_CONFIG" --backend sim'
EOF
cat >"$work/units/gaze-vision-gateway.service.d/test.conf" <<'EOF'
[Service]
ExecStart=
ExecStart=/bin/sh -c 'exec "$GAZE_PREFIX/bin/vision_gateway" --config "$GAZE_CONFIG" --source sim --trajectory paper'
EOF
# Mutation checks (docs/MUTATIONS.md): GAZE_UNITS_MUTATION=no-watchdog or
# restart-exit-2 weakens the shipped units the way a careless edit would;
# check 3 or check 4 must then fail.
case "${GAZE_UNITS_MUTATION:-}" in
  "") ;;
  no-watchdog) printf '[Service]\nWatchdogSec=0\n' >"$work/units/gaze-servo-gateway.service.d/mutation.conf" ;;
  restart-exit-2) printf '[Service]\nRestartPreventExitStatus=\n' >"$work/units/gaze-vision-gateway.service.d/mutation.conf" ;;
  *) echo "unknown GAZE_UNITS_MUTATION '$GAZE_UNITS_MUTATION' (no-watchdog | restart-exit-2)" >&2; exit 2 ;;
esac
cat >"$work/units/gaze-test.target" <<'EOF'
[Unit]
Description=Gaze control, the whole system on one computer (test)
Wants=gaze-servo-gateway.service gaze-controller@1.service gaze-vision-gateway.service gaze-monitor.service
EOF
cat >"$work/boot.sh" <<EOF
#!/bin/sh
# PID 1's parent shell inside the namespaces: the overlays, then systemd.
set -e
mount --make-rprivate /
mount -t tmpfs tmpfs $ovl
mkdir -p $ovl/up $ovl/wk
mount -t overlay overlay -o lowerdir=/etc,upperdir=$ovl/up,workdir=$ovl/wk /etc
rm -rf /etc/systemd/system /etc/gaze
mkdir -p /etc/systemd/system /etc/gaze
cp -r $work/units/. /etc/systemd/system/
cp $work/etc-gaze/gaze.env /etc/gaze/gaze.env
mkdir -p $inner_prefix
mount --bind $prefix $inner_prefix
grep -q '^gaze:' /etc/passwd || echo 'gaze:x:989:989:gaze control:/nonexistent:/usr/sbin/nologin' >>/etc/passwd
grep -q '^gaze:' /etc/group || echo 'gaze:x:989:' >>/etc/group
echo gaze-units-test >/etc/hostname
: >/etc/machine-id
mount -t tmpfs tmpfs /run
mount -t tmpfs tmpfs /var/lib
mount -t tmpfs tmpfs /var/log
mount -t tmpfs tmpfs /tmp
ip link set lo up 2>/dev/null || true  # (systemd also brings up lo)
exec env -i container=gaze-units-test PATH=/usr/sbin:/usr/bin:/sbin:/bin /lib/systemd/systemd --unit=gaze-test.target --log-target=journal
EOF
chmod +x "$work/boot.sh"
cgroups >"$work/cgroups.before"
unshare --pid --fork --mount --uts --ipc --net --mount-proc "$work/boot.sh" >"$work/systemd.console" 2>&1 &
unshare_pid=$!
for _ in $(seq 100); do
  init_pid=$(pgrep -P "$unshare_pid" 2>/dev/null | head -1)
  [ -n "$init_pid" ] && [ "$(cat /proc/"$init_pid"/comm 2>/dev/null)" = systemd ] && break
  init_pid=""
  kill -0 "$unshare_pid" 2>/dev/null || break
  sleep 0.1
done
# Up to here only this machine can fail (no overlayfs, no namespaces, a
# systemd that cannot be PID 1 here): that is a skip, with the reason; from
# the manager's first answer on, every failure is the product's.
[ -n "$init_pid" ] || { tail -20 "$work/systemd.console"; skip "systemd could not start as PID 1 of a container on this machine"; }
manager=""
for _ in $(seq 150); do manager=$(inside systemctl show -p Version --value 2>/dev/null) && [ -n "$manager" ] && break; sleep 0.1; done
[ -n "$manager" ] || { tail -20 "$work/systemd.console"; skip "the container's systemd does not answer (systemctl)"; }
echo "systemd $manager is PID 1 of the container (host pid $init_pid)"

show() { inside systemctl show -p "$2" --value "$1"; }
services=(gaze-servo-gateway gaze-controller@1 gaze-vision-gateway gaze-monitor)
# 1. Type=notify: active/running within 30 s (READY=1 received).
deadline=$((SECONDS + 30))
for u in "${services[@]}"; do
  while [ "$(show "$u.service" SubState)" != running ] || [ "$(show "$u.service" ActiveState)" != active ]; do
    [ $SECONDS -lt $deadline ] || fail "$u: not active/running after 30 s ($(show "$u.service" ActiveState)/$(show "$u.service" SubState))"
    sleep 0.2
  done
  [ "$(show "$u.service" Type)" = notify ] || fail "$u: Type is $(show "$u.service" Type), not notify"
  echo "1. $u: active/running, Type=notify, WatchdogUSec=$(show "$u.service" WatchdogUSec), StatusText='$(show "$u.service" StatusText)'"
done
# 2. The dedicated user, no capability, no new privileges.
for u in "${services[@]}"; do
  pid=$(show "$u.service" MainPID)
  st=$(inside cat /proc/"$pid"/status) || fail "$u: no /proc/$pid/status"
  uid=$(awk '/^Uid:/ { print $2 }' <<<"$st")
  cap=$(awk '/^CapEff:/ { print $2 }' <<<"$st")
  nnp=$(awk '/^NoNewPrivs:/ { print $2 }' <<<"$st")
  name=$(inside getent passwd "$uid" | cut -d: -f1)
  [ "$name" = gaze ] || fail "$u: runs as uid $uid ($name), not gaze"
  [ "$cap" = 0000000000000000 ] || fail "$u: effective capabilities $cap"
  [ "$nnp" = 1 ] || fail "$u: NoNewPrivs $nnp"
  echo "2. $u (pid $pid inside): user gaze, CapEff $cap, NoNewPrivs $nnp"
done
# The monitor's recording in its StateDirectory, growing.
count_cycles() {
  inside python3 - <<'PY'
import glob, sqlite3
n = 0
for f in glob.glob("/var/lib/gaze/*/recording*.sqlite"):
    try:
        n += sqlite3.connect(f"file:{f}?mode=ro", uri=True).execute("SELECT COUNT(*) FROM cycles").fetchone()[0]
    except sqlite3.Error:
        pass
print(n)
PY
}
sleep 4
c1=$(count_cycles)
sleep 3
c2=$(count_cycles)
[ "${c2:-0}" -gt "${c1:-0}" ] || fail "the monitor's recording in /var/lib/gaze does not grow ($c1 -> $c2 cycles)"
echo "2. the monitor records into $(inside sh -c 'ls -d /var/lib/gaze/*' | head -1): $c1 -> $c2 cycles in 3 s"
# 2b. SCHED_FIFO and mlockall without a capability: the units' LimitRTPRIO
# and LimitMEMLOCK, which systemd can only grant where it may raise hard
# limits (CAP_SYS_RESOURCE, or hard limits already that high).
u=gaze-servo-gateway.service
pid=$(show $u MainPID)
rtprio=$(inside awk '/^Max realtime priority/ { print $5 }' /proc/"$pid"/limits)
sched=$(inside journalctl --no-pager -u $u | grep -o "scheduling: [^,]*, [^)]*)\{0,1\}[^[]*" | tail -1)
if [ "$(ulimit -Hr)" = unlimited ] || [ "$(ulimit -Hr)" -ge 99 ] || capsh --has-p=cap_sys_resource 2>/dev/null; then
  [ "$rtprio" = 99 ] || fail "$u: Max realtime priority $rtprio, not the unit's LimitRTPRIO=99"
  grep -q "SCHED_FIFO priority" <<<"$sched" || fail "$u: not SCHED_FIFO under its unit: $sched"
  echo "2b. $u: LimitRTPRIO $rtprio, $sched"
else
  echo "2b. not checked on this machine: its root lacks CAP_SYS_RESOURCE and the hard RLIMIT_RTPRIO is $(ulimit -Hr), so this"
  echo "    container's systemd cannot raise the unit's LimitRTPRIO=99 / LimitMEMLOCK (the service reports: $sched)"
fi
if [ -n "${GAZE_UNITS_TEST_HOLD:-}" ]; then  # debugging: look inside with nsenter -t PID -m -p -n -u -i
  echo "holding for $GAZE_UNITS_TEST_HOLD s: nsenter -t $init_pid -m -p -n -u -i"
  sleep "$GAZE_UNITS_TEST_HOLD"
fi
# 3. The watchdog: the servo gateway frozen.
u=gaze-servo-gateway.service
pid=$(show $u MainPID)
restarts0=$(show $u NRestarts)
inside kill -STOP "$pid" || fail "kill -STOP $pid"
t0=$SECONDS
deadline=$((SECONDS + 2 + 3 + 5))
while :; do
  new=$(show $u MainPID)
  if [ "$(show $u NRestarts)" -gt "$restarts0" ] && [ "$new" != "$pid" ] && [ "$new" != 0 ] && [ "$(show $u SubState)" = running ]; then break; fi
  [ $SECONDS -lt $deadline ] || fail "$u: the frozen servo gateway (pid $pid) was not killed and restarted within 10 s (NRestarts $(show $u NRestarts))"
  sleep 0.1
done
inside journalctl --no-pager | grep -i "$u" | grep -qi "watchdog timeout" || fail "$u: restarted, but the journal says no watchdog timeout"
echo "3. $u frozen (SIGSTOP pid $pid): 'Watchdog timeout', killed and restarted by systemd in about $((SECONDS - t0)) s (new pid $new, NRestarts $(show $u NRestarts))"
# 4. A bad configuration: exit 2, no restart.
u=gaze-vision-gateway.service
inside sh -c "mkdir -p /etc/systemd/system/$u.d && printf '[Service]\nExecStart=\nExecStart=/bin/sh -c '\''exec \"\$GAZE_PREFIX/bin/vision_gateway\" --config /etc/gaze/missing.yaml'\''\n' >/etc/systemd/system/$u.d/zz-bad.conf && systemctl daemon-reload && systemctl restart $u" || true
sleep 3
state=$(show $u ActiveState)
code=$(show $u ExecMainStatus)
restarts=$(show $u NRestarts)
[ "$code" = 2 ] || fail "$u on a missing configuration: exit status $code, not 2"
[ "$state" = failed ] || fail "$u on a missing configuration: $state, not failed"
[ "$restarts" = 0 ] || fail "$u: restarted $restarts times after exit 2 (RestartPreventExitStatus)"
echo "4. $u on a missing configuration: exit status 2, $state, NRestarts $restarts (RestartSec $(show $u RestartUSec))"
# 5. systemd-analyze verify inside, on the shipped units.
v=$(inside sh -c 'cd /etc/systemd/system && systemd-analyze verify gaze-servo-gateway.service gaze-controller@1.service gaze-vision-gateway.service gaze-monitor.service 2>&1')
[ -z "$(grep -v -i 'zz-bad\|test.conf' <<<"$v")" ] || fail "systemd-analyze verify: $v"
echo "5. systemd-analyze verify: clean"
echo "PASS: the shipped units under systemd $manager"
