#!/usr/bin/env bash
# Prints the egomotion table of docs/QUALITY.md: pointing error against the
# true target (rms / p95 / max, degrees, from the end of the 1.5 s lead-in)
# at a static target (20 s) and on the paper's trajectory, with the base at
# rest, yawing (torso-yaw) and walking (walk), compensation off and on, the
# simulated IMU ideal (no delay), with 5 ms delay (the shipped sim_imu), and
# with 5 ms delay plus noise. Full variant, seed 1. Needs a build.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d)}
mkdir -p "$out"
sim=./build/bin/gaze_sim
noise="--imu-gyro-noise 0.01 --imu-orientation-noise 0.002"
row() { # label json
  python3 - "$1" "$2" <<'PY'
import json, sys
label, path = sys.argv[1], sys.argv[2]
d = json.load(open(path))
p = d["pointing_error_deg"]
b = d.get("base_motion")
extra = "" if b is None else "%d / %d / %d" % (b["samples"]["accepted"], b["samples"]["rejected"], b["fallbacks"])
print("| %-58s | %5.2f | %5.2f | %5.2f | %d / %d | %s |" % (label, p["rms"], p["p95"], p["max"],
      d["joint_limit_violations"], d["velocity_limit_violations"], extra))
PY
}
echo "| run (gaze_sim --seed 1 ...)                                 | rms   | p95   | max   | limit viol. pos / vel | IMU samples accepted / rejected / fallbacks |"
echo "|------------------------------------------------------------|-------|-------|-------|-----------------------|---------------------------------------------|"
for traj in static paper; do
  dur=""
  [ "$traj" = static ] && dur="--duration 20"
  "$sim" --trajectory $traj $dur --seed 1 --quiet --summary-json "$out/${traj}_rest.json"
  row "--trajectory $traj $dur (base at rest)" "$out/${traj}_rest.json"
  for base in torso-yaw walk; do
    f="$out/${traj}_${base}"
    "$sim" --trajectory $traj $dur --seed 1 --base-motion $base --egomotion-compensation off --quiet --summary-json "${f}_off.json"
    row "$traj $base, compensation off" "${f}_off.json"
    "$sim" --trajectory $traj $dur --seed 1 --base-motion $base --imu-delay 0 --quiet --summary-json "${f}_on0.json"
    row "$traj $base, on, IMU without delay (--imu-delay 0)" "${f}_on0.json"
    "$sim" --trajectory $traj $dur --seed 1 --base-motion $base --quiet --summary-json "${f}_on.json"
    row "$traj $base, on, IMU 5 ms delay (shipped)" "${f}_on.json"
    "$sim" --trajectory $traj $dur --seed 1 --base-motion $base $noise --quiet --summary-json "${f}_onn.json"
    row "$traj $base, on, 5 ms + noise 0.01 rad/s, 0.002 rad" "${f}_onn.json"
  done
done
