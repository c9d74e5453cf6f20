#!/usr/bin/env bash
# The dependency rules of the libraries (docs/CORE.md "Libraries"), checked
# on the sources and, given a build tree, on what each executable links:
#   - the product core (common/include, common/src) includes no DDS, spdlog,
#     IDL-generated header, and no header of the simulator (common/sim) or
#     of the run metrics (common/metrics);
#   - the run metrics (common/metrics) include no simulator header and no
#     DDS or spdlog; the simulator (common/sim) no DDS or spdlog;
#   - OpenCV and the vision libraries (gaze_vision, gaze_vision_render) are
#     included and linked by the vision side only (common/vision,
#     vision_gateway, services/vision_tools);
#   - gaze_controller and gazectl do not link gaze_simulator (the product's
#     controller runs no simulated hardware); gaze_core links neither
#     gaze_simulator nor gaze_metrics (BUILD/link-deps.txt, written by cmake:
#     tests/deps_tests.cmake);
#   - no library or service of the control loop (gaze_dds, gaze_client,
#     gaze_controller, servo_gateway, vision_gateway, gaze_monitor) links the
#     ROS 2 types (ros2_msgs) or the bridge (gaze_ros_bridge_lib): the bridge
#     is optional (docs/ROS2.md).
#   scripts/check-deps.sh [BUILD_DIR]
# Exit 0: all rules hold; 1: a rule is broken (each violation printed).
set -uo pipefail
cd "$(dirname "$0")/.."
build=${1:-}
fail=0

# check_client_lib LIB: the application SDK library's link closure.
check_client_lib() {
  local lib=$1 needed bad
  if [ ! -f "$lib" ]; then
    echo "FAIL $lib: missing"
    fail=1
    return
  fi
  needed=$(readelf -d "$lib" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p')
  # libcrypto: the identity certificate's dates (net_security.cpp); Cyclone's libddsc loads it anyway.
  bad=$(echo "$needed" | grep -vE '^lib(ddsc|crypto|urdfdom_model|console_bridge|tinyxml|yaml-cpp|stdc\+\+|m|gcc_s|c|dl|pthread)\.so' | grep .)
  if [ -n "$bad" ]; then
    echo "FAIL $lib needs more than the client needs (Cyclone DDS, yaml-cpp, urdfdom): $(echo $bad)"
    fail=1
  fi
  bad=$(ldd "$lib" | awk '{print $1}' | grep -E 'spdlog|libfmt|sqlite|curl|civetweb|prometheus|systemd|opencv|gaze_' | grep .)
  if [ -n "$bad" ]; then
    echo "FAIL $lib loads a service's library: $(echo $bad)"
    fail=1
  fi
  if [ "$fail" -eq 0 ]; then echo "$lib: needs $(echo $needed)"; fi
}
if [ "$build" = "--client-lib" ]; then
  check_client_lib "${2:?usage: check-deps.sh --client-lib LIB}"
  exit "$fail"
fi

# Header names (gaze/xxx.hpp) of a folder of headers.
headers_of() { (cd "$1" && find . -name '*.hpp' | sed 's|^\./||' | sort); }

# forbid FILES_DIR... -- PATTERN WHY: every #include line matching PATTERN in
# the C++ files below the folders is a violation.
forbid() {
  local pattern=$1 why=$2
  shift 2
  local hits
  hits=$(grep -rnE --include='*.hpp' --include='*.cpp' --include='*.h' "^[[:space:]]*#[[:space:]]*include[[:space:]]*[<\"]($pattern)[>\"]" "$@" 2>/dev/null)
  if [ -n "$hits" ]; then
    echo "FAIL $why:"
    echo "$hits" | sed 's/^/  /'
    fail=1
  fi
}

alt() { paste -sd'|' | sed 's/\./\\./g'; }
sim_headers=$(headers_of common/sim/include | alt)
metrics_headers=$(headers_of common/metrics/include | alt)
middleware='dds/[^">]*|gaze/dds/[^">]*|spdlog/[^">]*|gaze_msgs\.h'

forbid "$middleware" "the core includes middleware (DDS, spdlog, IDL types)" common/include common/src
# OpenCV is the vision side's (common/vision, services/vision_gateway, services/vision_tools) only.
opencv='opencv2/[^">]*|gaze/vision/[^">]*'
forbid "$opencv" "the core includes OpenCV or the vision library" common/include common/src
forbid "$opencv" "the run metrics or the simulator include OpenCV" common/metrics common/sim
forbid "$opencv" "a service outside the vision side includes OpenCV" services/gaze_controller services/servo_gateway \
  services/gaze_monitor services/gazectl services/gaze_sim services/gaze_sim_base services/gaze_ros_bridge
forbid "$sim_headers" "the core includes a simulator header (common/sim)" common/include common/src
forbid "$metrics_headers" "the core includes a run-metrics header (common/metrics)" common/include common/src
forbid "$middleware" "the run metrics include middleware" common/metrics
forbid "$sim_headers" "the run metrics include a simulator header" common/metrics
forbid "$middleware" "the simulator includes middleware" common/sim

if [ -n "$build" ]; then
  deps=$build/link-deps.txt
  if [ ! -f "$deps" ]; then
    echo "FAIL $deps: missing (configure the build with tests on: tests/deps_tests.cmake writes it)"
    fail=1
  else
    # Lines "TARGET: LIB LIB ..." (the transitive link closure).
    check_link() {
      local target=$1 lib=$2 why=$3 line
      line=$(grep -E "^$target:" "$deps")
      if [ -z "$line" ]; then
        echo "FAIL $deps: no line for $target"
        fail=1
      elif echo "$line" | tr ' ' '\n' | grep -qx "$lib"; then
        echo "FAIL $target links $lib: $why"
        fail=1
      fi
    }
    check_link gaze_controller gaze_simulator "the controller runs no simulated hardware"
    check_link gazectl gaze_simulator "the command-line client runs no simulated hardware"
    check_link gaze_core gaze_simulator "the core does not depend on the simulator"
    check_link gaze_core gaze_metrics "the core does not depend on the run metrics"
    check_link gaze_metrics gaze_simulator "the run metrics do not depend on the simulator"
    for t in gaze_core gaze_controller servo_gateway gaze_monitor gazectl gaze_sim; do
      for lib in gaze_vision gaze_vision_render opencv_core; do
        check_link "$t" "$lib" "OpenCV and the vision library are the vision side's only"
      done
    done
    for t in gaze_dds gaze_client gaze_controller servo_gateway vision_gateway gaze_monitor; do
      for lib in ros2_msgs gaze_ros_bridge_lib; do
        check_link "$t" "$lib" "the ROS 2 bridge is optional: nothing of the control loop depends on it"
      done
    done
    for lib in gaze_dds spdlog::spdlog CLI11::CLI11 PkgConfig::LIBSYSTEMD gaze_simulator gaze_metrics; do
      check_link gaze_client "$lib" "the application SDK links only what a client needs"
    done
  fi
  if [ -f "$build/common/dds/libgaze_client.so" ]; then
    check_client_lib "$build/common/dds/libgaze_client.so"
  else
    echo "(no $build/common/dds/libgaze_client.so yet: the SDK library's closure not checked)"
  fi
fi

if [ "$fail" -eq 0 ]; then echo "check-deps.sh: the dependency rules hold"; fi
exit "$fail"
