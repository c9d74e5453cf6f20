#!/usr/bin/env bash
# The installed layout (docs/DEPLOY.md, "Install"): `cmake --install` into a
# fresh prefix, then, from a folder outside the source and build trees:
#  - every executable's --version, and its default --config is the installed
#    PREFIX/share/gaze/config/gaze.yaml (not the source tree's);
#  - the installed gaze_sim runs on its installed configuration and URDF;
#  - the installed launch.sh finds PREFIX/bin, runs the whole system for a
#    few seconds on loopback and writes its recording into ./out/system;
#  - the web view's page and uPlot are in PREFIX/share/gaze/web, and the
#    installed monitor serves them (its URL printed).
# Catches: executables that default to the build tree's configuration, and a
# launcher that looks for PREFIX/share/gaze/build/bin (issue 13).
# usage: installed_layout_test.sh BUILD_DIR DDS_DOMAIN
set -uo pipefail
build=$(cd "$1" && pwd)
domain=$2
tmp=$(mktemp -d /tmp/gaze-install.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
prefix="$tmp/prefix"
cmake --install "$build" --prefix "$prefix" >"$tmp/install.log" 2>&1 || { cat "$tmp/install.log"; fail "cmake --install"; }
cfg="$prefix/share/gaze/config/gaze.yaml"
[ -f "$cfg" ] || fail "$cfg not installed"
mkdir -p "$tmp/work" && cd "$tmp/work" || fail "cd"
for exe in gaze_sim gaze_sim_base gaze_controller servo_gateway vision_gateway gaze_monitor gazectl gaze_ros_bridge vision_udp_send; do
  [ -x "$prefix/bin/$exe" ] || fail "$prefix/bin/$exe not installed"
  v=$("$prefix/bin/$exe" --version 2>&1) || fail "$exe --version: status $?"
  [[ $v == "$exe (gaze_control) "* ]] || fail "$exe --version printed '$v'"
  echo "$v"
  [ "$exe" = vision_udp_send ] && continue
  help=$("$prefix/bin/$exe" --help 2>&1)
  grep -q -- "$cfg" <<<"$help" || fail "$exe --help: the default configuration is not $cfg:
$(grep -- '--config' <<<"$help")"
done
echo "every executable defaults to $cfg"
# The installed simulator on the installed configuration and URDF, for both models.
for model in 6dof 7dof; do
  "$prefix/bin/gaze_sim" --model "$model" --duration 2 --quiet --summary-json "sim_$model.json" >"sim_$model.log" 2>&1 ||
    { cat "sim_$model.log"; fail "installed gaze_sim --model $model"; }
  python3 - "sim_$model.json" "$prefix" <<'PY' || fail "gaze_sim --model $model summary"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["cycles"] > 50, s["cycles"]
print(f"installed gaze_sim ({sys.argv[1]}): {s['cycles']} cycles, pointing error rms {s['pointing_error_deg']['rms']:.2f} deg")
PY
done
# The installed launcher, from here: PREFIX/bin found, the recording in ./out/system.
export GAZE_DDS_DOMAIN=$domain
for f in index.html app.js uPlot.iife.min.js uPlot.min.css; do
  [ -f "$prefix/share/gaze/web/$f" ] || fail "the web view's $prefix/share/gaze/web/$f not installed"
done
timeout 120 "$prefix/share/gaze/deploy/launch.sh" --duration 4 --no-realtime --prometheus off --web 127.0.0.1:0 >launch.log 2>&1
rc=$?
[ $rc = 0 ] || { tail -30 launch.log; fail "installed launch.sh: status $rc"; }
grep -q "Live web view: http://127.0.0.1:" launch.log || { head -20 launch.log; fail "the installed monitor served no web view"; }
grep -q "$prefix/bin/servo_gateway" launch.log || { head -20 launch.log; fail "launch.sh did not start PREFIX/bin/servo_gateway"; }
[ -f out/system/summary.json ] && [ -f out/system/recording.sqlite ] || { ls -R out; fail "no recording in ./out/system"; }
python3 - out/system/summary.json <<'PY' || fail "the installed run's summary"
import json, sys
s = json.load(open(sys.argv[1]))
c = s.get("cycles") or s.get("controller", {}).get("cycles")
print("installed launch.sh: summary.json written;", "cycles", c)
PY
echo "PASS"
