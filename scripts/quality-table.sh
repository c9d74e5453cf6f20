#!/usr/bin/env bash
# Prints the quality table of docs/QUALITY.md: every motion class of the
# trajectory suite and the paper's trajectory, every variant, the
# ideal-sensing floor and the ratios. Needs a build (scripts/build.sh).
# Options: --seeds N (default 3), --latency S, --dropout P, --config FILE,
# --classes a,b,c, --out DIR (keeps the JSON summaries).
set -euo pipefail
cd "$(dirname "$0")/.."
exec python3 scripts/quality_table.py "$@"
