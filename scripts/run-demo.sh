#!/usr/bin/env bash
# The main job: the closed-loop simulation of the paper's experiment (simulated
# stereo camera, the adaptive predictive gaze controller, simulated ARMAR-III
# head) on the paper's trajectory. Prints the paper's ladder of five
# controllers, then the full controller's summary; writes per-cycle CSV and
# summary JSON to out/ (or $1).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
out=${1:-out}
mkdir -p "$out"
echo
echo "== The paper's experiment (Sect. IV): five controllers on the paper's trajectory, seed 1 =="
./scripts/paper-table.sh "$out"
echo
echo "== Full controller (adaptive Kalman + adaptive K_p/K_ff + weighted pseudoinverse + self-motion) =="
./build/bin/gaze_sim --trajectory paper --variant full --seed 1 \
  --csv "$out/gaze_sim_full.csv" --summary-json "$out/summary.json"
echo
echo "per-cycle record: $out/gaze_sim_full.csv; summary: $out/summary.json"
