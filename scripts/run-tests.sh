#!/usr/bin/env bash
# The tests: installs the Debian packages, builds with warnings as errors and
# runs the whole CTest suite. Then says how many results were inconclusive
# (a timing try with a stall above its cap: tests/support/stall_budget.hpp;
# one line each in build/test-output/inconclusive.txt). The exit status is
# ctest's.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh -DGAZE_WERROR=ON -DGAZE_BUILD_TESTS=ON
inconclusive=build/test-output/inconclusive.txt
rm -f "$inconclusive"
rc=0
ctest --test-dir build --output-on-failure --timeout 600 -j 2 || rc=$?
n=0
[[ -f $inconclusive ]] && n=$(wc -l < "$inconclusive")
echo "inconclusive results: $n (retried; a test whose every try was inconclusive failed)"
if [[ $n -gt 0 ]]; then sed 's/^/  /' "$inconclusive"; fi
exit "$rc"
