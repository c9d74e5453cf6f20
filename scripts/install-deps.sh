#!/usr/bin/env bash
# Installs every Debian 12 package this project needs, and the npm modules of
# the monitor's web view (services/gaze_monitor/web), of the ROS 2 wire test
# (tests/ros2_wire) and of the MCAP reader test (tests/mcap_reader): npm ci
# from their lock files.
# Idempotent: what is already present is skipped, so a second run does no
# network access. Used by both README commands (scripts/run-demo.sh and
# scripts/run-tests.sh).
set -euo pipefail

PACKAGES=(
  # build
  build-essential cmake pkg-config ninja-build
  # core library
  libeigen3-dev liburdfdom-dev liburdfdom-headers-dev libyaml-cpp-dev libcli11-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev liborocos-kdl-dev
  # the stereo front end (vision side only: HSV segmentation, triangulation, cameras, calibration)
  # and OpenCV's stereo sample pairs and stereo_calib.cpp (tests of gaze_calibrate)
  libopencv-dev opencv-doc
  # distributed system (Cyclone DDS C API and idlc, monitoring)
  cyclonedds-dev cyclonedds-tools libsqlite3-dev sqlite3 prometheus-cpp-dev stress-ng
  # the monitor's MCAP recording: zstd-compressed chunks (services/gaze_monitor/mcap_writer.cpp)
  libzstd-dev
  # systemd Type=notify: sd_notify (READY=1, WATCHDOG=1) in every service
  libsystemd-dev
  # The identity certificate's dates at start-up (common/dds/src/net_security.cpp: libcrypto)
  libssl-dev
  # the units under a real systemd (tests/systemd_units_test.sh: systemd as PID 1 of a
  # container, systemd-analyze; pgrep; unshare and nsenter are util-linux, essential)
  systemd procps
  # the mutation checks: patches applied to a scratch copy of the tree (scripts/mutation-checks.sh,
  # CTest MutationPatches.ApplyToTheTree), the copy made from git's file list
  patch git tar
  # network-namespace tests (tests/netns: iproute2 for ip netns, nftables for loss and partitions)
  iproute2 nftables
  # plots; deploy/launch.sh --goals reads the goal script (YAML)
  python3 python3-matplotlib python3-yaml
  # the Python client (module gaze over libgaze_client: pybind11 and the Python headers)
  python3-dev python3-pybind11
  # fuzzing and sanitizers (scripts/run-fuzz.sh: libFuzzer, ASan, UBSan)
  clang-14 libclang-rt-14-dev
  # the monitor's web view: its HTTP server (civetweb, also under prometheus-cpp's exporter) and
  # the headless browser of its test (tests/web_view_test.cpp, driven by playwright-core from npm)
  libcivetweb-dev chromium
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# node and npm: the web view's charting library (uPlot) and its test driver
# (playwright-core) come from npm (services/gaze_monitor/web/package-lock.json).
# A node that is already there (with its npm) is used as it is; Debian 12's
# nodejs 18 is enough (playwright-core 1.61 is the last that runs on node 18).
if ! command -v npm >/dev/null 2>&1; then
  for p in nodejs npm; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi

web_modules() {
  # npm ci: exactly the locked versions; again only when the lock file changed.
  # The web view's modules, and the independent ROS 2 decoders of the
  # gaze_ros_bridge wire test (tests/ros2_wire: @foxglove/rosmsg2-serialization,
  # @foxglove/rosmsg, @foxglove/rosmsg-msgs-common), and the independent MCAP
  # reader of the monitor's MCAP test (tests/mcap_reader: @mcap/core, fzstd,
  # @foxglove/omgidl-parser, @foxglove/omgidl-serialization and the ROS 2 decoders).
  local root web
  root="$(cd "$(dirname "$0")/.." && pwd)"
  for web in "$root/services/gaze_monitor/web" "$root/tests/ros2_wire" "$root/tests/mcap_reader"; do
    if [ ! -f "$web/node_modules/.package-lock.json" ] || ! cmp -s "$web/package-lock.json" "$web/node_modules/.gaze-lock"; then
      echo "install-deps: npm ci --prefix $web"
      npm ci --prefix "$web" --no-audit --no-fund --loglevel=error
      cp "$web/package-lock.json" "$web/node_modules/.gaze-lock"
    fi
  done
}

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  web_modules
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing packages: ${missing[*]}; run as root (or with sudo)" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
web_modules
