#!/usr/bin/env bash
# The fault trials at full count: every fault of tests/fault_test.cpp
# injected TRIALS times (default 20) at moments drawn from a fixed seed
# (GAZE_FAULT_SEED), the controller faults while the head moves fast, then a
# summary (mean, p95, max) of the measured figures per fault from
# build/test-output/faults/*.csv (the figures of docs/FAULTS.md), and how
# many trials were inconclusive (a machine stall above the cap: repeated).
#   scripts/run-fault-trials.sh [TRIALS=20] [GTEST_FILTER]
set -uo pipefail
cd "$(dirname "$0")/.."
trials=${1:-20}
filter=${2:-*}
[ -x build/bin/fault_test ] || { echo "run-fault-trials: build first (scripts/build.sh)"; exit 2; }
mkdir -p build/test-output
before=$(cat build/test-output/inconclusive.txt 2>/dev/null | wc -l)
GAZE_FAULT_TRIALS=$trials build/bin/fault_test --gtest_filter="$filter" 2>&1 | grep -v '^\[20' | grep -E '^\[ |Failure|Expected|Which|trial|INCONCLUSIVE' || true
status=${PIPESTATUS[0]}
echo
python3 - build/test-output/faults <<'PY'
import csv, glob, os, statistics, sys
for path in sorted(glob.glob(os.path.join(sys.argv[1], "*.csv"))):
    rows = list(csv.reader(open(path)))
    if len(rows) < 2 or "," not in ",".join(rows[0]):
        print(f"{os.path.basename(path)}: {' '.join(' '.join(r) for r in rows)}"); continue
    head, data = rows[0], rows[1:]
    print(f"{os.path.basename(path)} ({len(data)} trials)")
    groups = {}
    for r in data:
        key = r[1] if head[1] == "fault" else ""
        groups.setdefault(key, []).append(r)
    for key, rs in groups.items():
        parts = []
        for i, h in enumerate(head):
            if h in ("trial", "fault"): continue
            try:
                v = [float(r[i]) for r in rs]
            except ValueError:
                continue
            v.sort()
            p95 = v[min(len(v) - 1, int(round(0.95 * (len(v) - 1))))]
            parts.append(f"{h} mean {statistics.mean(v):.1f} p95 {p95:.1f} max {max(v):.1f}")
        print(f"  {key or 'all'}: " + "; ".join(parts))
PY
after=$(cat build/test-output/inconclusive.txt 2>/dev/null | wc -l)
echo "inconclusive trials (a machine stall above the cap, repeated): $((after - before))"
exit $status
