#!/usr/bin/env bash
# The tests: installs the Debian packages, builds with warnings as errors and
# runs the whole CTest suite.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh -DGAZE_WERROR=ON -DGAZE_BUILD_TESTS=ON
ctest --test-dir build --output-on-failure --timeout 600 -j 2
