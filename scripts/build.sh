#!/usr/bin/env bash
# Configures and builds the project into build/ (executables in build/bin/).
# Extra arguments go to cmake, e.g. scripts/build.sh -DGAZE_WERROR=ON
set -euo pipefail
cd "$(dirname "$0")/.."
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ -f build/CMakeCache.txt ]; then generator=(); fi
cmake -S . -B build "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo "$@" >/dev/null
cmake --build build -j "$(nproc)"
