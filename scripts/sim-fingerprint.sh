#!/usr/bin/env bash
# The in-process fingerprint of the product: gaze_sim's summary JSON and its
# per-cycle CSV for every trajectory class, every variant, both head models,
# base motion, goal scripts and the tuned-filter reference, one file each, so
# that a refactoring can be shown to change no number (same seed, same
# figures, bit for bit):
#
#   scripts/sim-fingerprint.sh BIN_DIR OUT_DIR     # e.g. build/bin /tmp/fp-before
#   diff -r /tmp/fp-before /tmp/fp-after && echo identical
#
# About 1 minute on 2 cores. Nothing here touches the network.
set -euo pipefail
cd "$(dirname "$0")/.."
[[ $# -eq 2 ]] || { echo "usage: $0 BIN_DIR OUT_DIR" >&2; exit 2; }
sim=$1/gaze_sim
out=$2
[[ -x $sim ]] || { echo "sim-fingerprint: $sim: not an executable (build first: scripts/build.sh)" >&2; exit 2; }
mkdir -p "$out"
jobs=()
for traj in paper static step figure8 multisine stopgo steps depth elevation drift walk:3 depth_near; do
  for variant in feedback feedforward adaptive weighted full; do
    jobs+=("${traj//[:\/]/_}_${variant}|--trajectory $traj --variant $variant --seed 2")
  done
  jobs+=("${traj//[:\/]/_}_ideal|--trajectory $traj --sensing ideal --seed 1")
  jobs+=("${traj//[:\/]/_}_7dof|--trajectory $traj --model 7dof --seed 1")
done
jobs+=("paper_arrival|--trajectory paper --fusion arrival --seed 3")
jobs+=("paper_beyond_off|--trajectory paper --beyond-paper off --seed 3")
jobs+=("paper_latency_dropout|--trajectory paper --latency 0.12 --dropout 0.2 --command-delay 0.01 --seed 4")
jobs+=("paper_fixed_sigma|--trajectory multisine --fixed-sigma-q 8 --seed 1")
jobs+=("static_torso_yaw|--trajectory static --base-motion torso-yaw --duration 10 --seed 1")
jobs+=("static_walk_off|--trajectory static --base-motion walk --egomotion-compensation off --duration 10 --seed 1")
jobs+=("paper_walk_noise|--trajectory paper --base-motion walk --imu-gyro-noise 0.01 --imu-delay 0.02 --seed 1")
# Goal scripts (docs/GOALS.md): every mode, saccades on and off, two targets.
cat >"$out/goals_all.yaml" <<'YAML'
targets: ["point:1.2,-0.4,0.3", "figure8"]
goals:
  - {at_s: 2.0, look_at: [1.0, 0.2, 0.1], tolerance_deg: 0.5}
  - {at_s: 4.0, track: 1}
  - {at_s: 6.0, hold: true}
  - {at_s: 7.0, look_at_angles: [10, 5], relative: true, lock: [neck]}
  - {at_s: 9.0, look_at_pixel: [320, 240, 1.0]}
  - {at_s: 11.0, track: 2, saccades: off}
  - {at_s: 14.0, look_at: [1.5, -0.3, 0.4], speed_deg_s: 40}
  - {at_s: 16.0, look_at: [1.0, 0.5, -0.2], time_s: 0.8}
  - {at_s: 18.0, home: true, dwell_s: 0.3}
  - {at_s: 20.0, relax: true}
YAML
for m in 6dof 7dof; do
  jobs+=("goals_all_${m}|--trajectory paper --goals $out/goals_all.yaml --model $m --seed 1")
  jobs+=("goals_step_${m}|--trajectory step --goals $out/goals_all.yaml --model $m --seed 5 --duration 22")
done
run_one() {
  local name=${1%%|*} args=${1#*|}
  # shellcheck disable=SC2086
  "$sim" $args --quiet --summary-json "$out/$name.json" --csv "$out/$name.csv" >"$out/$name.log" 2>&1 ||
    echo "exit $?" >>"$out/$name.log"
}
export -f run_one
export sim out
printf '%s\n' "${jobs[@]}" | xargs -P "$(nproc)" -I{} bash -c 'run_one "$@"' _ {}
echo "sim-fingerprint: ${#jobs[@]} runs in $out"
