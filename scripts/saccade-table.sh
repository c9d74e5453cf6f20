#!/usr/bin/env bash
# The saccade figures of docs/GOALS.md: a look-at-angles goal jumping by 10,
# 20 and 30 deg in pan from straight ahead, saccades on against off (today's
# smooth controller), in the in-process simulator (gaze_sim --goals).
# Usage: scripts/saccade-table.sh [CONFIG]
set -euo pipefail
cd "$(dirname "$0")/.."
config=${1:-config/gaze.yaml}
[ -x build/bin/gaze_sim ] || ./scripts/build.sh >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| jump | saccades | within 1 deg after [s] | MOTION_DONE after [s] | overshoot [deg] | peak joint speed [rad/s] | peak joint accel [rad/s^2] | limit violations |"
echo "|---|---|---|---|---|---|---|---|"
for jump in 10 20 30; do
  for sacc in on off; do
    cat >"$tmp/goals.yaml" <<YAML
goals:
  - {at_s: 0.5, look_at_angles: [0, 0], saccades: off}
  - {at_s: 2.0, look_at_angles: [$jump, 0], saccades: $sacc}
YAML
    build/bin/gaze_sim --config "$config" --trajectory static --duration 4 --goals "$tmp/goals.yaml" \
      --summary-json "$tmp/s.json" --quiet
    python3 - "$tmp/s.json" "$jump" "$sacc" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); g = s["goals"][1]
print(f"| {sys.argv[2]} deg | {sys.argv[3]} | {g['time_within_1deg_s']:.2f} | {g['time_to_reach_s']:.2f} | "
      f"{g['overshoot_deg']:.2f} | {g['peak_joint_speed_radps']:.2f} | {g['peak_joint_accel_radps2']:.1f} | "
      f"{s['joint_limit_violations'] + s['velocity_limit_violations']} |")
PY
  done
done
