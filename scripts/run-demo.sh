#!/usr/bin/env bash
# The main job: the whole distributed system on localhost (loopback Cyclone
# configuration) with the simulated stereo camera and the simulated ARMAR-III
# head, on the paper's trajectory: vision_gateway, gaze_controller,
# servo_gateway and gaze_monitor as separate processes (deploy/launch.sh).
# Prints the live status, the summary next to the in-process simulator's,
# and where the recording and plots are; then the paper's five-controller
# table from the in-process simulator. Output in out/ (or $1).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
out=${1:-out}
mkdir -p "$out"
echo
echo "== The distributed system on localhost: the paper's trajectory (Sect. IV), simulated camera and head =="
status=0
./deploy/launch.sh --trajectory paper --out "$out/system" || status=$?
echo
echo "== The paper's ladder of five controllers (in-process simulator, seed 1) =="
./scripts/paper-table.sh "$out/paper-table" | tee "$out/paper-table.md"
exit $status
