#!/usr/bin/env bash
# Configures and builds the project into build/ (executables in build/bin/).
# Extra arguments go to cmake, e.g. scripts/build.sh -DGAZE_WERROR=ON
#
#   scripts/build.sh [CMAKE_ARGS...]
#   scripts/build.sh --help
#
# Options of the project (CMakeLists.txt), given as -DNAME=ON|OFF:
#   GAZE_BUILD_TESTS  the GoogleTest suites and the benchmarks (default ON);
#                     -DGAZE_BUILD_TESTS=OFF skips both: only the executables
#                     and the core libraries are built (much faster)
#   GAZE_WERROR       warnings are errors (default OFF; ON in CI)
#   GAZE_SANITIZE     ASan + UBSan (default OFF; scripts/run-fuzz.sh uses its own tree)
#   GAZE_FUZZ         the libFuzzer harness (clang only; default OFF)
# The values stay in build/CMakeCache.txt: after -DGAZE_BUILD_TESTS=OFF, pass
# -DGAZE_BUILD_TESTS=ON to get the tests back. Builds with -j$(nproc), or
# -j$GAZE_BUILD_JOBS when set (for a machine shared with other builds).
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
  -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
esac
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ -f build/CMakeCache.txt ]; then generator=(); fi
cmake -S . -B build "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo "$@" >/dev/null
cmake --build build -j "${GAZE_BUILD_JOBS:-$(nproc)}"
