#!/usr/bin/env bash
# Prints the table of docs/PAPER_RESULTS.md: the five variants of the paper's
# ladder on the paper's trajectory (seed 1), plus capture- vs arrival-time
# fusion at 40 and 80 ms vision latency. Needs a build (scripts/build.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d)}
mkdir -p "$out"
sim=./build/bin/gaze_sim
row() { # label json
  python3 - "$1" "$2" <<'PY'
import json, sys
label, path = sys.argv[1], sys.argv[2]
d = json.load(open(path))
p, t = d["pointing_error_deg"], d["task_error_deg"]
rng = " ".join("%.0f" % (100 * r) for r in d["joint_range_used"])
print("| %-22s | %5.2f | %5.2f | %5.2f | %5.2f | %5.2f / %5.2f | %s | %.4f -> %.4f -> %.4f | %.4f | %3.0f %% | %d / %d | %d |" % (
    label, p["rms"], p["p95"], p["max"], d["reversal_error_deg"], t["pan"]["max"], t["tilt"]["max"], rng,
    d["posture_cost_at_stop"], d["posture_cost_stop_plus_2s"], d["posture_cost_final"],
    d["posture_cost_floor"], 100 * d["self_motion_progress_2s"],
    d["joint_limit_violations"], d["velocity_limit_violations"], d["joint_velocity_chatter"]))
PY
}
echo "| variant                | rms   | p95   | max   | at reversals | task max pan / tilt | joint range used q1..q6 [%] | H0 stop -> +2 s -> end | H0 floor | to floor in 2 s | limit viol. pos / vel | chatter |"
echo "|------------------------|-------|-------|-------|--------------|---------------------|-----------------------------|------------------------|----------|-----------------|-----------------------|---------|"
for v in feedback feedforward adaptive weighted full; do
  "$sim" --variant "$v" --seed 1 --quiet --summary-json "$out/$v.json"
  row "$v" "$out/$v.json"
done
# The full controller as the paper describes it (full_controller.beyond_paper off).
"$sim" --variant full --beyond-paper off --seed 1 --quiet --summary-json "$out/full_paper.json"
row "full, as the paper" "$out/full_paper.json"
for lat in 0.04 0.08; do
  for f in capture arrival; do
    "$sim" --variant full --seed 1 --latency "$lat" --fusion "$f" --quiet --summary-json "$out/full_${f}_${lat}.json"
    row "full, ${lat}s, $f" "$out/full_${f}_${lat}.json"
  done
done
echo "(pointing errors in degrees against the true target; 'at reversals' = mean peak error at the motion direction changes;"
echo " H0 floor = the lowest H0 with the gaze on the resting target; 'to floor in 2 s' = (H0 stop - H0 +2 s) / (H0 stop - floor);"
echo " chatter = (cycle, joint) pairs whose measured velocity changed by > 0.1 rad/s and back in the next cycle)"
