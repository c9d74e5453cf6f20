#!/usr/bin/env bash
# Starts the whole distributed gaze controller on this machine, on the
# loopback Cyclone configuration (nothing leaves 127.0.0.1): servo_gateway
# (simulated head), gaze_controller, gaze_monitor and vision_gateway
# (simulated stereo camera on the chosen trajectory), and with --base-motion
# the simulator's moving base gaze_sim_base. Prints the monitor's
# live status, stops everything it started by PID at the end, on Ctrl-C and
# as soon as one service dies, then prints the summary and where the
# recording and the plots are. With --standby, a controller that dies
# while the other one runs does not stop the system: the servo gateway hands
# the head over, and the launcher says so and goes on.
#
#   deploy/launch.sh [--duration S] [--trajectory paper|static|step|figure8|point:X,Y,Z|FILE.csv]
#                    [--extra-target SPEC]... [--goals FILE.yaml] [--out DIR] [--overwrite] [--config FILE] [--seed N]
#                    [--domain N] [--prometheus HOST:PORT|off] [--web HOST:PORT|off] [--bin DIR] [--no-realtime]
#                    [--standby] [--secure] [--robot-id ID] [--model 6dof|7dof]
#                    [--base-motion torso-yaw|walk|FILE.csv] [--egomotion-compensation on|off]
#                    [--base-motion-stop-after S] [--camera sim|render|camera] [--wide] [--camera-stall AFTER:FOR]
#                    [--left SRC --right SRC [--fixed-cameras] [--wide-left SRC --wide-right SRC]] [--ros]
#                    [--foxglove HOST:PORT|off]
#
#   --camera C      the simulated camera: sim (the 3-D noise camera: the true point plus
#                   Gaussian noise, camera.sigma_m) or render (the stereo front end
#                   end to end: coloured balls drawn into both cameras' 640x480 images
#                   from the head's joint state, then HSV segmentation and triangulation,
#                   docs/VISION.md), or camera: the front end on real images, --left and
#                   --right (V4L2 devices, video files or image folders; the configuration's
#                   stereo.calibration), with the simulated head (default: sim)
#   --left SRC, --right SRC  --camera camera: the two cameras (default: stereo.left_source,
#                   right_source of the configuration)
#   --fixed-cameras --camera camera: the cameras do not move with the head (recordings of
#                   a fixed rig): posed at model.q_initial_rad, not from the joint state
#   --wide          --camera render or camera: the wide-angle pair too (ARMAR-III's
#                   peripheral cameras, stereo.wide): a target outside the narrow cameras'
#                   field is acquired in the wide ones, then tracked in the narrow ones
#                   (docs/VISION.md); with --camera camera, --wide-left SRC --wide-right SRC
#                   (default: stereo.wide_left_source, wide_right_source)
#   --camera-stall AFTER:FOR  fault injection, --camera render: the cameras deliver
#                   nothing from AFTER s of the run for FOR s (a stalled camera): the
#                   controller coasts, reports TARGET_LOST, and tracks again when frames return
#   --duration S    run time in seconds (default: the trajectory's own length,
#                   lead-in and rest included, + 0.5 s: 27.2 s for the paper's);
#                   the in-process simulator it is compared with runs as long
#   --trajectory T  the target's motion (default: paper)
#   --extra-target SPEC  one more simulated target (ids 1, 2, ... in order; same specs
#                   as --trajectory), for `gazectl track ID` (docs/GOALS.md); repeatable
#   --goals FILE    a goal script (the YAML of `gaze_sim --goals`, docs/GOALS.md): its
#                   targets: become --extra-target 1, 2, ...; each goal is sent by gazectl
#                   at its at_s on the trajectory's clock (the vision gateway's epoch;
#                   log: OUT/logs/goals.log), the in-process reference runs the same
#                   script, and the summary compares them goal by goal (docs/MONITORING.md)
#   --out DIR       recording.sqlite, summary.json, plots, logs (default: out/system of the
#                   source tree; installed, out/system in the current folder).
#                   A DIR that already holds a recording is kept: the run goes to
#                   the first of DIR.1, DIR.2, ... that does not exist (printed).
#                   A DIR that cannot be made stops the launcher (status 2).
#   --overwrite     replace the recording in DIR instead (the old behaviour)
#   --config FILE   configuration (default: config/gaze.yaml)
#   --seed N        camera noise seed (default: camera.seed of the configuration)
#   --domain N      DDS domain (default: $GAZE_DDS_DOMAIN or dds.domain_id)
#   --prometheus A  the monitor's Prometheus exporter, HOST:PORT (port 0: a free one)
#                   or off (default: monitor.prometheus_address, 127.0.0.1:9464): a
#                   second run on this machine needs another port; the URL is printed
#   --web A         the monitor's live web view, HOST:PORT (port 0: a free one) or off
#                   (default: monitor.web_address, 127.0.0.1:9470); the URL is printed
#                   (docs/RECORDING.md "Live web view"; after the run:
#                   gaze_monitor --view OUT shows the recording)
#   --robot-id ID   this head's identity, the DDS partition of every service (default:
#                   $GAZE_ROBOT_ID or system.robot_id): two runs with different ids never meet
#   --model NAME    head model variant, models.NAME of the configuration (6dof: the
#                   paper's chain to one camera; 7dof: ARMAR-III's both eyes with vergence,
#                   docs/CORE.md "Two eyes"); every service and the in-process
#                   reference run it (default: $GAZE_MODEL, else the configuration's
#                   model section as written)
#   --base-motion M the head base moves (docs/CORE.md "Egomotion compensation", "In the
#                   distributed system"): torso-yaw (yaw +-20 deg at 0.5 Hz), walk (bobbing
#                   and rolling), or FILE.csv (header t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad):
#                   the simulator's gaze_sim_base (started then) publishes it on gaze/base_motion
#                   through a simulated IMU, the simulated camera
#                   sees the (world-fixed) trajectory from the moving base, and the in-process
#                   reference runs the same (default: a still base, no gaze/base_motion)
#   --egomotion-compensation on|off  the controllers (and the reference) use the base's
#                   motion, or ignore it (default: egomotion.compensation of the configuration, on)
#   --base-motion-stop-after S  fault injection: gaze_sim_base stops publishing the
#                   base's motion after S s of the run (the base keeps moving): the
#                   controller falls back to no compensation (docs/FAULTS.md)
#   --bin DIR       the executables (default: build/bin of the source tree; installed
#                   (cmake --install), PREFIX/bin next to this PREFIX/share/gaze/deploy)
#   --no-realtime   run the loops SCHED_OTHER without mlockall
#   --standby       also start a hot-standby controller (id 2, lower ownership strength)
#   --ros           also start gaze_ros_bridge: the head as ROS 2 topics on the same
#                   domain (/<robot id>/joint_states, robot_description, target_point,
#                   fixation_point, look_at; /tf, /tf_static, /diagnostics; docs/ROS2.md);
#                   not with --secure yet
#   --foxglove A    with --ros: the bridge's Foxglove WebSocket server, HOST:PORT (port 0: a
#                   free one) or off (default 127.0.0.1:8765); the URL is printed: open it in
#                   Foxglove or Lichtblick ("Open connection", Foxglove WebSocket)
#   --secure        DDS Security (docs/SECURITY.md): PKI made in OUT/security if absent,
#                   deploy/cyclonedds-secure-loopback.xml, one identity per service
# Exit status: 0 when every service ran to the end; 1 when one died early
# (everything is stopped then); 2 for bad arguments, a missing executable or
# configuration, or an output folder that cannot be made; 3 when a controller
# died but another (--standby) kept the head going to the end (the run went
# on, degraded); 4 when a service found a second servo gateway, controller or
# vision source for the same head (robot id) and stopped the head (INTRUSION;
# everything is stopped); 5 when this head (robot id, domain) is already
# driven by another system: found by the start check (gazectl check-head)
# before anything is started, or by a service's own start check (refused at
# start, nothing written; the others are stopped). The running system is
# not disturbed; start beside it with another --robot-id or --domain.
#
# The end of the run is the vision gateway's end (--duration): 0.25 s later the monitor
# stops recording, before the other services stop, so that their
# shutdown (readers of a stopped writer missing deadlines) is no alarm in the
# summary; then the launcher stops the controllers and the servo gateway.
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/.." && pwd)
duration="" trajectory=paper out="$repo/out/system" config="$repo/config/gaze.yaml" seed="" bin="$repo/build/bin"
model="${GAZE_MODEL:-}"
# Installed (cmake --install): this file is PREFIX/share/gaze/deploy/launch.sh,
# the executables are in PREFIX/bin, and the recordings go to the current folder.
if [ ! -f "$repo/CMakeLists.txt" ] && [ -x "$repo/../../bin/gaze_controller" ]; then
  bin=$(cd "$repo/../../bin" && pwd)
  out="$PWD/out/system"
fi
domain="${GAZE_DDS_DOMAIN:-}" robot_id="${GAZE_ROBOT_ID:-}" rt=() standby=0 secure=0 extra_targets=() overwrite=0 prometheus=() web=()
base_motion="" egomotion="" base_stop_after="" camera=sim camera_stall=() camera_args=() wide=() goals="" ros=0 foxglove=127.0.0.1:8765
usage() { sed -n '2,/^set -uo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration=$2; shift 2 ;;
    --trajectory) trajectory=$2; shift 2 ;;
    --extra-target) extra_targets+=(--extra-target "$2"); shift 2 ;;
    --goals) goals=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --overwrite) overwrite=1; shift ;;
    --prometheus) prometheus=(--prometheus "$2"); shift 2 ;;
    --web) web=(--web "$2"); shift 2 ;;
    --config) config=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    --robot-id) robot_id=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    --base-motion) base_motion=$2; shift 2 ;;
    --camera) camera=$2; shift 2 ;;
    --left|--right|--wide-left|--wide-right) camera_args+=("$1" "$2"); shift 2 ;;
    --fixed-cameras) camera_args+=(--fixed-cameras); shift ;;
    --wide) wide=(--wide); shift ;;
    --camera-stall)
      [[ "$2" =~ ^([0-9]+(\.[0-9]+)?):([0-9]+(\.[0-9]+)?)$ ]] ||
        { echo "launch.sh: --camera-stall '$2': expected AFTER:FOR in seconds, e.g. 8:2" >&2; exit 2; }
      camera_stall=(--camera-stall-after "${BASH_REMATCH[1]}" --camera-stall-for "${BASH_REMATCH[3]}"); shift 2 ;;
    --egomotion-compensation) egomotion=$2; shift 2 ;;
    --base-motion-stop-after) base_stop_after=$2; shift 2 ;;
    --no-realtime) rt=(--no-realtime); shift ;;
    --standby) standby=1; shift ;;
    --secure) secure=1; shift ;;
    --ros) ros=1; shift ;;
    --foxglove) foxglove=$2; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "launch.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
# A goal script: its targets are the extra targets (ids 1, 2, ... as in gaze_sim --goals).
goals_arg=()
if [ -n "$goals" ]; then
  [ -f "$goals" ] || { echo "launch.sh: --goals '$goals': no such file" >&2; exit 2; }
  goals=$(cd "$(dirname "$goals")" && pwd)/$(basename "$goals")
  [ ${#extra_targets[@]} -eq 0 ] ||
    { echo "launch.sh: --goals takes its targets from the script's targets: list; drop --extra-target" >&2; exit 2; }
  [ -x "$bin/gazectl" ] || { echo "launch.sh: $bin/gazectl not found (--goals needs it): build first" >&2; exit 2; }
  python3 -c "import yaml" 2>/dev/null ||
    { echo "launch.sh: --goals needs python3-yaml (Debian: apt install python3-yaml; scripts/install-deps.sh)" >&2; exit 2; }
  # (the script's goals themselves are checked by the in-process reference, gaze_sim --goals, below)
  if ! targets=$(python3 -c '
import sys, yaml
try:
    d = yaml.safe_load(open(sys.argv[1])) or {}
    if not isinstance(d, dict) or not isinstance(d.get("targets") or [], list): raise ValueError("expected a map with goals: and targets: lists")
except Exception as e:
    sys.exit(" ".join(str(e).split()))
for t in d.get("targets") or []: print(t)' "$goals" 2>&1); then
    echo "launch.sh: --goals '$goals': not a goal script: $targets" >&2; exit 2
  fi
  while IFS= read -r t; do [ -n "$t" ] && extra_targets+=(--extra-target "$t"); done <<< "$targets"
  goals_arg=(--goals "$goals")
fi
case "$camera" in sim|render|camera) ;; *) echo "launch.sh: --camera: expected sim, render or camera, got '$camera'" >&2; exit 2 ;; esac
[ ${#camera_args[@]} -gt 0 ] && [ "$camera" != camera ] && { echo "launch.sh: --left/--right/--wide-left/--wide-right/--fixed-cameras need --camera camera" >&2; exit 2; }
[ ${#camera_stall[@]} -gt 0 ] && [ "$camera" != render ] && { echo "launch.sh: --camera-stall needs --camera render" >&2; exit 2; }
[ ${#wide[@]} -gt 0 ] && [ "$camera" = sim ] && { echo "launch.sh: --wide needs --camera render or camera" >&2; exit 2; }
[ $ros = 1 ] && [ $secure = 1 ] && { echo "launch.sh: --ros with --secure: the bridge has no identity in the PKI yet (docs/ROS2.md \"Not supported\")" >&2; exit 2; }
ros_exe=(); [ $ros = 1 ] && ros_exe=(gaze_ros_bridge)
for exe in vision_gateway gaze_controller servo_gateway gaze_monitor gaze_sim gazectl "${ros_exe[@]}"; do
  [ -x "$bin/$exe" ] || { echo "launch.sh: $bin/$exe not found: build first (scripts/build.sh)" >&2; exit 2; }
done
if [ -n "$base_motion" ] && [ ! -x "$bin/gaze_sim_base" ]; then
  echo "launch.sh: $bin/gaze_sim_base not found (--base-motion needs it): build first (scripts/build.sh)" >&2; exit 2
fi
[ -f "$config" ] || { echo "launch.sh: configuration $config not found" >&2; exit 2; }
# The moving base: the same motion to the simulated base (gaze_sim_base), the
# simulated camera (vision_gateway) and the in-process reference; the
# compensation switch to the controllers and the reference.
base_arg=() ego_arg=() base_stop_arg=()
if [ -n "$base_motion" ]; then
  case "$base_motion" in
    torso-yaw|walk) ;;
    *) [ -f "$base_motion" ] || { echo "launch.sh: --base-motion '$base_motion': expected torso-yaw, walk or an existing CSV file" >&2; exit 2; }
       base_motion=$(cd "$(dirname "$base_motion")" && pwd)/$(basename "$base_motion") ;;
  esac
  base_arg=(--base-motion "$base_motion")
fi
if [ -n "$egomotion" ]; then
  case "$egomotion" in on|off) ;; *) echo "launch.sh: --egomotion-compensation '$egomotion': expected on or off" >&2; exit 2 ;; esac
  ego_arg=(--egomotion-compensation "$egomotion")
fi
if [ -n "$base_stop_after" ]; then
  [ -n "$base_motion" ] || { echo "launch.sh: --base-motion-stop-after needs --base-motion" >&2; exit 2; }
  [[ "$base_stop_after" =~ ^[0-9]+(\.[0-9]+)?$ ]] ||
    { echo "launch.sh: --base-motion-stop-after '$base_stop_after': expected seconds (a number >= 0)" >&2; exit 2; }
  base_stop_arg=(--base-motion-stop-after "$base_stop_after")
fi
# Never Cyclone's default (multicast on the main interface): loopback only.
export CYCLONEDDS_URI="file://$here/cyclonedds-loopback.xml"
[ -n "$domain" ] && export GAZE_DDS_DOMAIN="$domain"
# Every service reads GAZE_MODEL (their --model); the in-process reference gets --model.
model_arg=()
if [ -n "$model" ]; then
  [[ "$model" =~ ^[A-Za-z0-9_-]{1,31}$ ]] ||
    { echo "launch.sh: --model '$model': expected a variant name of the configuration's models section (6dof, 7dof)" >&2; exit 2; }
  export GAZE_MODEL="$model"
  model_arg=(--model "$model")
fi
if [ -n "$robot_id" ]; then
  [[ "$robot_id" =~ ^[A-Za-z0-9_-]{1,31}$ ]] ||
    { echo "launch.sh: --robot-id '$robot_id': expected 1 to 31 letters, digits, '_' or '-'" >&2; exit 2; }
  export GAZE_ROBOT_ID="$robot_id"
fi
# A second system for the same head is refused before it starts anything
# (docs/FAULTS.md "A second system for the same head"): gazectl check-head
# looks through DDS discovery for a live servo gateway, controller or vision
# source of this robot id on this domain (dds.start_check_s, 0.3 s; each
# service checks again for itself before it writes). Status 5 if taken.
check_head() {
  echo "launch.sh: checking that no other system drives robot id ${GAZE_ROBOT_ID:-from config} on DDS domain" \
       "${GAZE_DDS_DOMAIN:-from config} (gazectl check-head)"
  local msg rc
  msg=$(GAZE_IDENTITY=gaze_monitor "$bin/gazectl" --config "$config" check-head 2>&1); rc=$?
  [ $rc = 0 ] && return 0
  if [ $rc = 5 ]; then
    echo "launch.sh: REFUSED: this head is already driven; nothing was started:" >&2
  else
    echo "launch.sh: the start check failed (gazectl check-head, status $rc):" >&2
  fi
  printf '%s\n' "$msg" | sed 's/^/    /' >&2
  [ $rc = 5 ] && exit 5
  exit 2
}
[ $secure = 1 ] || check_head
# The output folder: never a previous recording overwritten without --overwrite.
holds_recording() { [ -e "$1/recording.sqlite" ] || [ -e "$1/summary.json" ]; }
if [ $overwrite = 0 ] && holds_recording "$out"; then
  n=1
  while [ -e "$out.$n" ]; do n=$((n + 1)); done
  echo "launch.sh: $out already holds a recording (kept); this run goes to $out.$n (--overwrite replaces it instead)"
  out="$out.$n"
fi
if ! err=$(mkdir -p "$out/logs" 2>&1) || [ ! -w "$out/logs" ]; then
  echo "launch.sh: --out $out: cannot make the output folder (${err:-not writable}); choose another --out" >&2
  exit 2
fi
out=$(cd "$out" && pwd)
monitor_overwrite=()
[ $overwrite = 1 ] && monitor_overwrite=(--overwrite)


# --secure: the same on DDS Security (docs/SECURITY.md). Each service joins
# with its own identity (GAZE_IDENTITY, set by start()): its name, the
# standby controller that of the controller.
# The simulated base (gaze_sim_base) joins as the servo gateway, whose
# permissions (publish gaze/base_motion, read gaze/target_truth) it had when
# it ran inside it.
identity_of() { case "$1" in gaze_sim_base) echo servo_gateway ;; *) echo "${1%_standby}" ;; esac; }
if [ $secure = 1 ]; then
  export GAZE_SECURITY_DIR="$out/security"
  if [ ! -f "$GAZE_SECURITY_DIR/governance.p7s" ]; then
    "$here/security/make-pki.sh" "$GAZE_SECURITY_DIR" --force >"$out/logs/make-pki.log" 2>&1 ||
      { echo "launch.sh: making the PKI failed (see $out/logs/make-pki.log)" >&2; exit 2; }
  fi
  export CYCLONEDDS_URI="file://$here/cyclonedds-secure-loopback.xml"
  echo "DDS Security: $CYCLONEDDS_URI, PKI in $GAZE_SECURITY_DIR" | sed "s#$repo/##g"
  check_head  # (on the secure domain: the PKI first)
fi

# The in-process simulator on the same trajectory and seed, for as long as
# the distributed run (lead-in included, as the camera's): the reference it
# is compared with. Without --duration, a first simulator run gives the
# trajectory's own length (+ 0.5 s: the default duration).
seed_arg=()
[ -n "$seed" ] && seed_arg=(--seed "$seed")
sim() {  # sim [--duration S]: the in-process reference into sim_summary.json
  "$bin/gaze_sim" --config "$config" "${model_arg[@]}" --trajectory "$trajectory" --variant full "${seed_arg[@]}" \
    "${base_arg[@]}" "${ego_arg[@]}" "${goals_arg[@]}" "$@" --quiet \
    --summary-json "$out/sim_summary.json" 2>"$out/logs/gaze_sim.log" ||
    { echo "launch.sh: gaze_sim failed on this trajectory:" >&2; sed 's/^/    /' "$out/logs/gaze_sim.log" >&2; exit 2; }
}
if [ -z "$duration" ]; then
  sim
  duration=$(python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['duration_s'] + 0.5, 1))" "$out/sim_summary.json")
fi
sim --duration "$duration"

pids=() names=()
start() {  # start NAME ARGS...: in the background, log to $out/logs/NAME.log
  local name=$1; shift
  GAZE_IDENTITY=$(identity_of "$name") "$@" >"$out/logs/$name.log" 2>&1 &
  pids+=($!); names+=("$name")
  echo "started $name (pid $!): $*" | sed "s#$repo/##g"
}
stopping=0
stop_all() {
  [ $stopping = 1 ] && return; stopping=1
  # The monitor first (it ends by itself 0.25 s after the end of the run, or on
  # SIGTERM; up to 30 s for the summary and plots), so that the others'
  # shutdown is not recorded as faults; then the rest, last started first.
  # SIGTERM, then SIGKILL after 5 s.
  local i
  for ((i = 0; i < ${#pids[@]}; i++)); do
    [ "${names[$i]}" = gaze_monitor ] || continue
    for _ in $(seq 10); do kill -0 "${pids[$i]}" 2>/dev/null || break; sleep 0.1; done
    kill -TERM "${pids[$i]}" 2>/dev/null
    for _ in $(seq 300); do kill -0 "${pids[$i]}" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "${pids[$i]}" 2>/dev/null
  done
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    [ "${names[$i]}" = gaze_monitor ] && continue
    kill -TERM "${pids[$i]}" 2>/dev/null
  done
  for ((i = 0; i < ${#pids[@]}; i++)); do
    [ "${names[$i]}" = gaze_monitor ] && continue
    for _ in $(seq 50); do kill -0 "${pids[$i]}" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "${pids[$i]}" 2>/dev/null
  done
  [ -n "$player_pid" ] && kill -TERM "$player_pid" 2>/dev/null
  wait 2>/dev/null
}
player_pid=""
trap 'echo; echo "launch.sh: interrupted: stopping the services"; stop_all; exit 130' INT TERM

echo "== gaze control on localhost: domain ${GAZE_DDS_DOMAIN:-from config}, robot id ${GAZE_ROBOT_ID:-from config}," \
     "trajectory $trajectory${base_motion:+, base motion $base_motion (egomotion compensation ${egomotion:-from config})}, ${duration} s, out $out, Prometheus ${prometheus[1]:-from config (monitor.prometheus_address)}," \
     "web view ${web[1]:-from config (monitor.web_address)}"
start servo_gateway "$bin/servo_gateway" --config "$config" "${rt[@]}"
# The simulator's moving base and IMU (gaze/base_motion), its time 0 the vision gateway's epoch.
if [ -n "$base_motion" ]; then
  start gaze_sim_base "$bin/gaze_sim_base" --config "$config" "${base_arg[@]}" "${base_stop_arg[@]}" "${rt[@]}"
fi
start gaze_controller "$bin/gaze_controller" --config "$config" "${ego_arg[@]}" "${rt[@]}"
if [ $standby = 1 ]; then
  start gaze_controller_standby "$bin/gaze_controller" --config "$config" --controller-id 2 --ownership-strength 50 \
    "${ego_arg[@]}" "${rt[@]}"
fi
if [ $ros = 1 ]; then
  start gaze_ros_bridge "$bin/gaze_ros_bridge" --config "$config" --no-realtime --foxglove "$foxglove"
  for _ in $(seq 30); do grep -q "ROS 2 namespace" "$out/logs/gaze_ros_bridge.log" 2>/dev/null && break; sleep 0.1; done
  grep -o "ROS 2 namespace.*" "$out/logs/gaze_ros_bridge.log" 2>/dev/null | head -n 1 | sed 's/^/gaze_ros_bridge: /' ||
    echo "gaze_ros_bridge: not started yet (see $out/logs/gaze_ros_bridge.log)"
  fox_url=$(grep -o "Foxglove WebSocket ws://[^ ]*" "$out/logs/gaze_ros_bridge.log" 2>/dev/null | head -n 1 | cut -d' ' -f3)
  [ -n "$fox_url" ] && echo "Foxglove: $fox_url (Foxglove or Lichtblick: Open connection -> Foxglove WebSocket)"
fi
# The monitor's live status goes to the terminal (and to its log).
# (process substitution, so that $! is the monitor itself, not tee)
GAZE_IDENTITY=gaze_monitor "$bin/gaze_monitor" --config "$config" --out "$out" --trajectory "$trajectory" \
  "${monitor_overwrite[@]}" "${prometheus[@]}" "${web[@]}" --stop-at-run-end \
  2> "$out/logs/gaze_monitor.log" > >(tee "$out/logs/gaze_monitor.status") &
pids+=($!); names+=(gaze_monitor)
monitor_pid=$!
echo "started gaze_monitor (pid $monitor_pid)"
# Its metrics and web view URLs (the ports chosen when 0), once it listens: up to 5 s.
for _ in $(seq 50); do
  grep -q "web view " "$out/logs/gaze_monitor.log" 2>/dev/null && break
  kill -0 "$monitor_pid" 2>/dev/null || break
  sleep 0.1
done
url=$(grep -o "Prometheus [^;]*" "$out/logs/gaze_monitor.log" 2>/dev/null | head -n 1 | cut -d' ' -f2)
[ -n "$url" ] && echo "Prometheus metrics: $url"
web_url=$(grep -o "web view http[^ ]*" "$out/logs/gaze_monitor.log" 2>/dev/null | head -n 1 | cut -d' ' -f3)
[ -n "$web_url" ] && echo "Live web view: $web_url"
min_readers=2
# The simulated targets (sim, render); real images (camera) bring their own.
target_args=(--trajectory "$trajectory" "${extra_targets[@]}" "${seed_arg[@]}" "${base_arg[@]}")
[ "$camera" = camera ] && target_args=()
start vision_gateway "$bin/vision_gateway" --config "$config" --source "$camera" "${camera_stall[@]}" "${camera_args[@]}" "${wide[@]}" \
  "${target_args[@]}" --min-readers $min_readers --duration "$duration" --record "$out/observations.csv"
vision_pid=${pids[-1]}

# The goal script: gazectl sends each goal at its at_s after the vision
# gateway's epoch (the trajectory's time 0, as gaze_sim's at_s).
if [ -n "$goals" ]; then
  # (as the application identity: under --secure only it may publish goals, docs/SECURITY.md)
  GAZE_IDENTITY=application python3 - "$goals" "$out/logs/vision_gateway.log" "$bin/gazectl" "$vision_pid" \
    >"$out/logs/goals.log" 2>&1 <<'PY' &
import os, re, subprocess, sys, time, yaml
script, log, gazectl, vision_pid = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
epoch = None
for _ in range(600):  # up to 60 s for the vision gateway's start (it waits for its readers)
    m = re.search(r"source started \(epoch ([0-9]+) ns\)", open(log).read() if os.path.exists(log) else "")
    if m:
        epoch = int(m.group(1)) * 1e-9
        break
    time.sleep(0.1)
if epoch is None:
    sys.exit("goals: the vision gateway never started (no epoch in its log)")
def args_of(g):
    a = []
    if "track" in g: a = ["track", str(g["track"])]
    elif "look_at" in g: a = ["look-at"] + [str(v) for v in g["look_at"]] + (["--frame", "world"] if g.get("frame") == "world" else [])
    elif "look_at_angles" in g: a = ["look-at-angles"] + [str(v) for v in g["look_at_angles"]] + (["--relative"] if g.get("relative") else [])
    elif "look_at_pixel" in g:
        p = [str(v) for v in g["look_at_pixel"]]
        a = ["look-at-pixel"] + (["--stereo"] if len(p) == 4 else []) + p
    elif g.get("hold"): a = ["hold"]
    elif g.get("home"): a = ["home"]
    elif g.get("relax"): a = ["relax"]
    for key, opt in (("tolerance_deg", "--tolerance"), ("dwell_s", "--dwell"), ("speed_deg_s", "--speed"), ("time_s", "--time")):
        if key in g: a += [opt, str(g[key])]
    if "saccades" in g: a += ["--saccades", "on" if g["saccades"] in (True, "on", "true") else "off"]
    if "lock" in g: a += ["--lock", ",".join(str(j) for j in g["lock"])]
    return a
for g in (yaml.safe_load(open(script)) or {}).get("goals") or []:
    delay = epoch + float(g["at_s"]) - time.time()
    if delay > 0: time.sleep(delay)
    try:
        os.kill(vision_pid, 0)
    except OSError:
        break  # the run is over
    cmd = [gazectl, "--connect-timeout", "2"] + args_of(g)
    r = subprocess.run(cmd, capture_output=True, text=True)
    print(f"at {time.time() - epoch:.3f} s (script {float(g['at_s']):.3f} s): {' '.join(cmd[3:])}: exit {r.returncode}: "
          f"{(r.stdout + r.stderr).strip()}", flush=True)
PY
  player_pid=$!
  echo "started the goal script $goals (pid $player_pid; log $out/logs/goals.log)" | sed "s#$repo/##g"
fi

# Wait for the end of the run (the vision gateway's duration) or for any death.
status=0 degraded=0
declare -a gone=()
controllers_alive_except() {
  local j
  for ((j = 0; j < ${#pids[@]}; j++)); do
    [ "$j" = "$1" ] && continue
    [[ "${names[$j]}" == gaze_controller* ]] && kill -0 "${pids[$j]}" 2>/dev/null && return 0
  done
  return 1
}
while :; do
  sleep 0.2
  if ! kill -0 "$vision_pid" 2>/dev/null; then
    wait "$vision_pid"; rc=$?
    if [ $rc -ne 0 ]; then echo "launch.sh: vision_gateway exited with status $rc (see $out/logs/vision_gateway.log)"; status=1; fi
    break
  fi
  for ((i = 0; i < ${#pids[@]}; i++)); do
    [ -n "${gone[$i]:-}" ] && continue
    if ! kill -0 "${pids[$i]}" 2>/dev/null; then
      # The vision gateway that ended between the check above and this one:
      # the end of the run as above, not a death (a race seen once in CTest).
      if [ "${pids[$i]}" = "$vision_pid" ]; then
        wait "$vision_pid"; rc=$?
        if [ $rc -ne 0 ]; then echo "launch.sh: vision_gateway exited with status $rc (see $out/logs/vision_gateway.log)"; status=1; fi
        break 2
      fi
      # The monitor ends by itself 0.25 s after the vision gateway's source
      # stopped: the end of the run, even if the gateway is still exiting.
      if [ "${names[$i]}" = gaze_monitor ] && grep -q "stopped (run end)" "$out/logs/gaze_monitor.log" 2>/dev/null; then
        break 2
      fi
      wait "${pids[$i]}"; rc=$?
      if [ $rc -eq 5 ]; then  # refused at start: another system took the head since the check (see the exit status above)
        echo "launch.sh: REFUSED: ${names[$i]} found this head already driven at its start (nothing written):" \
             "stopping the others (log: $out/logs/${names[$i]}.log)"
        grep -m 1 "refused at start" "$out/logs/${names[$i]}.log" | sed 's/^/    /'
        status=5
        break 2
      fi
      if [ $rc -eq 4 ]; then  # INTRUSION (see the exit status above)
        echo "launch.sh: INTRUSION: ${names[$i]} found a second source for this head (robot id" \
             "${GAZE_ROBOT_ID:-from config}) and stopped it: stopping the others (log: $out/logs/${names[$i]}.log)"
        grep -m 3 INTRUSION "$out/logs/${names[$i]}.log" | sed 's/^/    /'
        status=4
        break 2
      fi
      # A controller that dies while another one runs: the servo gateway has
      # handed the head to the survivor (docs/FAULTS.md, hot standby); keep
      # everything running and say so. Any other death stops the system.
      if [[ "${names[$i]}" == gaze_controller* ]] && controllers_alive_except "$i"; then
        echo "launch.sh: WARNING: ${names[$i]} (pid ${pids[$i]}) died; the other controller keeps the head going" \
             "(no redundancy left; log: $out/logs/${names[$i]}.log)"
        tail -n 3 "$out/logs/${names[$i]}.log" | sed 's/^/    /'
        gone[$i]=1
        degraded=1
        continue
      fi
      echo "launch.sh: ${names[$i]} (pid ${pids[$i]}) died: stopping the others (log: $out/logs/${names[$i]}.log)"
      tail -n 5 "$out/logs/${names[$i]}.log" | sed 's/^/    /'
      status=1
      break 2
    fi
  done
done
[ $status = 0 ] && [ $degraded = 1 ] && status=3
stop_all

echo
if [ -f "$out/summary.json" ]; then
  python3 - "$out/summary.json" "$out/sim_summary.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1])); s = json.load(open(sys.argv[2]))
def g(x, *k):
    for kk in k:
        x = x.get(kk, {}) if isinstance(x, dict) else {}
    return x if isinstance(x, (int, float)) and not isinstance(x, bool) else None
def f(v, w=""):  # a figure the run does not have (null, NaN) is n/a, never 0
    return format("n/a" if v is None or v != v else format(v, ".4g"), w)
print("== Summary (distributed system vs. the in-process simulator, same trajectory and seed)")
deleted = g(d, "recording_segments_deleted") or 0
if deleted > 0:  # retention (monitor.recording_max_mb / _age_s): the figures cannot cover what was deleted
    print(f"  (retention deleted {deleted:.0f} recording segments: the distributed figures cover the {g(d, 'recording_segments') or 0:.0f} "
          f"kept, the last {f(g(d, 'duration_s'))} s; the in-process ones the whole {f(g(s, 'duration_s'))} s)")
# The pointing error is judged against the goal in force (docs/MONITORING.md): with goals
# (--goals, or gazectl during the run) say so, and give target 0's apart.
goal_run = bool(d.get("goals") or s.get("goals"))
against = " (goal)" if goal_run else ""
rows = [(f"pointing error rms{against} [deg]", ("pointing_error_deg", "rms")),
        (f"pointing error p95{against} [deg]", ("pointing_error_deg", "p95")),
        (f"pointing error max{against} [deg]", ("pointing_error_deg", "max")),
        ("error at reversals [deg]", ("reversal_error_deg",)),
        ("rms at rest after the stop [deg]", ("pointing_error_after_stop_deg", "rms")),
        ("H0 at stop", ("posture_cost_at_stop",)), ("H0 final", ("posture_cost_final",)),
        ("joint limit violations", ("joint_limit_violations",)),
        ("velocity limit violations", ("velocity_limit_violations",)),
        ("duration [s]", ("duration_s",))]
if goal_run:
    rows[3:3] = [("target 0 pointing error rms [deg]", ("target0_pointing_error_deg", "rms"))]
if "left_eye_error_deg" in d:  # a two-eye head (--model 7dof): both eyes and the vergence
    rows[3:3] = [("left eye error rms [deg]", ("left_eye_error_deg", "rms")),
                 ("right eye error rms [deg]", ("right_eye_error_deg", "rms")),
                 ("right eye error max [deg]", ("right_eye_error_deg", "max")),
                 ("vergence error rms [deg]", ("vergence_error_deg", "rms"))]
for name, k in rows:
    print(f"  {name:34s} {f(g(d, *k), '>10')}   (in-process {f(g(s, *k))})")
# The cycles of the run window every figure covers (while the camera ran) against the simulator's.
print(f"  {'cycles':34s} {f(g(d, 'cycles'), '>10')}   (in-process {f(g(s, 'cycles'))})")
if goal_run:
    # Goal by goal, in the order they were accepted or rejected (gazectl's client ids differ from the script's).
    dg, sg = d.get("goals") or [], s.get("goals") or []
    print(f"  goals: {len(dg)} in the run (in-process {len(sg)}, the script's)")
    if dg and not sg:
        print("  (goals were sent during the run, not by --goals: the in-process reference ran without them, so its\n"
              "   figures are those of tracking target 0; play them with --goals FILE to compare)")
    yn = lambda x: "n/a" if x is None else ("yes" if x else "no")
    for k in range(max(len(dg), len(sg))):
        a = dg[k] if k < len(dg) else {}
        b = sg[k] if k < len(sg) else {}
        print(f"  goal {k + 1} {a.get('mode', b.get('mode', '?')):14s} at {f(g(a, 't_sent_s'))} s (in-process {f(g(b, 't_sent_s'))}): "
              f"accepted {yn(a.get('accepted'))} ({yn(b.get('accepted'))}), reached {yn(a.get('reached'))} ({yn(b.get('reached'))}), "
              f"time to reach {f(g(a, 'time_to_reach_s'))} s ({f(g(b, 'time_to_reach_s'))}), "
              f"final error {f(g(a, 'final_error_deg'))} deg ({f(g(b, 'final_error_deg'))})")
lat = d.get("latency_ms", {})
ms = lambda v: "n/a" if v is None else f"{v:.3f} ms"
for k in ("capture_to_command", "command_to_servo"):
    v = lat.get(k, {})
    print(f"  latency {k:26s} p50 {ms(v.get('p50'))}, p99 {ms(v.get('p99'))}, max {ms(v.get('max'))}")
dm = {k: v for k, v in d.get("deadline_misses", {}).items() if v}
print("  deadline misses: " + (", ".join(f"{k} {v}" for k, v in sorted(dm.items())) or "none"))
ll = {k: v for k, v in d.get("liveliness_losses", {}).items() if v}
print("  liveliness losses: " + (", ".join(f"{k} {v}" for k, v in sorted(ll.items())) or "none"))
PY
  echo
  echo "recording: $out/recording.sqlite; summary: $out/summary.json; plots: $(ls "$out"/*.png 2>/dev/null | tr '\n' ' ')"
  echo "logs: $out/logs/"
else
  echo "launch.sh: no summary.json was written (see $out/logs/gaze_monitor.log)"
  [ $status = 0 ] && status=1
fi
exit $status
