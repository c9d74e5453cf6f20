#!/usr/bin/env bash
# The application SDK from an installed prefix (README "Write an application"):
#  1. `cmake --install` into a fresh prefix puts the client's headers,
#     libgaze_client.so, the CMake package gaze_client, gaze_client.pc and the
#     Python module gaze there; the installed headers compile alone (only the
#     prefix and Eigen on the include path);
#  2. the library's link closure is the client's (scripts/check-deps.sh --client-lib);
#  3. examples/ (copied out of the source tree) configures with
#     CMAKE_PREFIX_PATH=PREFIX only and builds; a program built with
#     pkg-config alone builds too;
#  4. against the system started from the installed launch.sh (DDS domain
#     DOMAIN, loopback), from a folder outside the trees and without
#     GAZE_CONFIG (the client finds PREFIX/share/gaze itself): the C++ example
#     reaches both points, prints its events (those the waits saw included) and
#     nothing else (the library logs nothing unless asked); the Python example
#     likewise; tests/python_client_test.py exercises every call of the module.
# Catches: headers or libraries missing from the install, a package that
# points into the build tree, a link closure with the services' libraries,
# waits that swallow events, library log lines in the application's output.
# usage: sdk_install_test.sh BUILD_DIR DDS_DOMAIN [PYTHON]
set -uo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "$1" && pwd)
domain=$2
python=${3:-python3}
tmp=$(mktemp -d /tmp/gaze-sdk.XXXXXX)
launcher=""
cleanup() {
  if [ -n "$launcher" ] && kill -0 "$launcher" 2>/dev/null; then
    kill -TERM "$launcher" 2>/dev/null
    for _ in $(seq 100); do kill -0 "$launcher" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$launcher" 2>/dev/null
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
prefix="$tmp/prefix"

# 1. The installed SDK.
cmake --install "$build" --prefix "$prefix" >"$tmp/install.log" 2>&1 || { cat "$tmp/install.log"; fail "cmake --install"; }
lib=$(find "$prefix" -name 'libgaze_client.so' | head -1)
[ -n "$lib" ] || fail "libgaze_client.so not installed"
libdir=$(dirname "$lib")
for f in include/gaze/client.hpp include/gaze/goal_types.hpp include/gaze/log_sink.hpp; do
  [ -f "$prefix/$f" ] || fail "$prefix/$f not installed"
done
for f in cmake/gaze_client/gaze_clientConfig.cmake cmake/gaze_client/gaze_clientTargets.cmake pkgconfig/gaze_client.pc; do
  [ -f "$libdir/$f" ] || fail "$libdir/$f not installed"
done
pymod=$(find "$prefix" -name 'gaze.cpython-*.so' | head -1)
[ -n "$pymod" ] || fail "the Python module gaze is not installed"
pypath=$(dirname "$pymod")
echo "installed: $lib, $pymod"
if grep -rq "$build" "$libdir/cmake/gaze_client" "$libdir/pkgconfig/gaze_client.pc"; then
  fail "the installed package refers to the build tree $build"
fi
echo '#include <gaze/client.hpp>
int main() { gaze::ClientOptions o; return o.domain_id == -1 ? 0 : 1; }' >"$tmp/alone.cpp"
c++ -std=c++17 -fsyntax-only -I"$prefix/include" -I/usr/include/eigen3 "$tmp/alone.cpp" || fail "the installed headers do not compile alone"
echo "the installed headers compile with only $prefix/include and Eigen"

# 2. The link closure.
"$src/scripts/check-deps.sh" --client-lib "$lib" || fail "the client library's link closure"

# 3. The examples against the prefix only.
cp -r "$src/examples" "$tmp/examples"
cmake -S "$tmp/examples" -B "$tmp/build-examples" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
  >"$tmp/examples-cmake.log" 2>&1 || { cat "$tmp/examples-cmake.log"; fail "examples: configure against $prefix"; }
cmake --build "$tmp/build-examples" >"$tmp/examples-build.log" 2>&1 || { cat "$tmp/examples-build.log"; fail "examples: build"; }
exe="$tmp/build-examples/look_around"
[ -x "$exe" ] || fail "no $exe"
runpath=$(readelf -d "$exe" | grep -E 'RUNPATH|RPATH')
if grep -qF "$build" <<<"$runpath"; then fail "look_around's run path is the build tree: $runpath"; fi
loaded=$(ldd "$exe")  # (not piped into grep -q: with pipefail, ldd's SIGPIPE would fail the check)
grep -q "=> $libdir/libgaze_client.so" <<<"$loaded" || { echo "$loaded"; fail "look_around does not load $libdir/libgaze_client.so"; }
echo "examples/look_around built against $prefix: $(stat -c %s "$exe") bytes"
PKG_CONFIG_PATH="$libdir/pkgconfig" pkg-config --exists gaze_client || fail "pkg-config gaze_client"
# shellcheck disable=SC2046
c++ -std=c++17 "$tmp/examples/look_around.cpp" -o "$tmp/look_around_pc" \
  $(PKG_CONFIG_PATH="$libdir/pkgconfig" pkg-config --cflags --libs gaze_client) -Wl,-rpath,"$libdir" \
  || fail "look_around with pkg-config alone"
echo "built with pkg-config: $(PKG_CONFIG_PATH="$libdir/pkgconfig" pkg-config --libs gaze_client)"

# 4. Against the running system, from elsewhere.
mkdir -p "$tmp/work" && cd "$tmp/work" || fail "cd"
export CYCLONEDDS_URI="file://$src/deploy/cyclonedds-loopback.xml" GAZE_DDS_DOMAIN=$domain
unset GAZE_CONFIG GAZE_MODEL GAZE_ROBOT_ID
"$prefix/share/gaze/deploy/launch.sh" --duration 90 --trajectory static --no-realtime --prometheus off --web off \
  >launch.log 2>&1 &
launcher=$!
up=0
for _ in $(seq 60); do
  if "$prefix/bin/gazectl" --connect-timeout 1 status >/dev/null 2>&1; then up=1; break; fi
  kill -0 "$launcher" 2>/dev/null || break
  sleep 0.5
done
[ $up = 1 ] || { tail -30 launch.log; fail "the installed system did not start on domain $domain"; }
run_example() {  # NAME COMMAND...: exit 0, both points, its events, nothing on stderr
  local name=$1
  shift
  "$@" >"$name.out" 2>"$name.err"
  local rc=$?
  cat "$name.out"
  [ $rc = 0 ] || { cat "$name.err"; tail -20 launch.log; fail "$name: status $rc"; }
  grep -q "2 of 2 points reached" "$name.out" || fail "$name: not both points reached"
  local done_mine
  done_mine=$(grep -c "^event MOTION_DONE .*(mine)" "$name.out")
  [ "$done_mine" = 2 ] || fail "$name: $done_mine MOTION_DONE events of its goals printed after the waits, expected 2"
  grep -q "^event GOAL_ACCEPTED .*(mine)" "$name.out" || fail "$name: no GOAL_ACCEPTED of its goals after the waits"
  [ ! -s "$name.err" ] || { cat "$name.err"; fail "$name: wrote to stderr (the library logs nothing unless asked)"; }
  local foreign
  foreign=$(grep -vE '^(look at|event|[0-9] of 2 points)' "$name.out")
  if [ -n "$foreign" ]; then
    echo "$foreign"
    fail "$name: printed lines of its own making only expected"
  fi
}
run_example look_around "$exe"
echo "the C++ example: both points, 2 MOTION_DONE of its goals after the waits, no log lines"
run_example look_around_py env PYTHONPATH="$pypath" "$python" "$src/examples/look_around.py"
echo "the Python example: likewise"
PYTHONPATH="$pypath" timeout 120 "$python" "$src/tests/python_client_test.py" "$prefix/bin/gazectl" ||
  { tail -20 launch.log; fail "tests/python_client_test.py"; }
echo "PASS"
