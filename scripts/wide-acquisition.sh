#!/usr/bin/env bash
# Acquisition from outside the narrow cameras' field, through the wide-angle
# pair (docs/VISION.md "The wide-angle pair"): for each jump, a red ball held
# on the head's initial line of sight at 1.4 m for 3 s jumps to a point AZ deg
# to the side and EL deg up of it, and stays there 4 s. deploy/launch.sh
# --camera render --wide runs the whole system; the recording is analysed
# against the true ball (the monitor's pointing error from the servo's joint
# state and the truth; the observations' sources):
#   jump     the angle of the jump (the pointing error in the first cycle after it) [deg]
#   wide     first wide-pair observation after the jump (capture stamp) [s]
#   narrow   first narrow-pair observation after it (the handover) [s]
#   <5, <2   first cycle with the pointing error below 5 deg, 2 deg [s]
#   settled  the error stays below 1 deg from then on [s]
#   final    max error 3-4 s after the jump [deg]
# and once with the narrow pair only (--no-wide-reference to skip).
#
#   scripts/wide-acquisition.sh [--out DIR] [--jumps "AZ:EL AZ:EL ..."] [--no-wide-reference] [--launch-arg ARG]...
#
#   --out DIR     the runs (default out/wide-acquisition)
#   --jumps J     default "40:0 50:0 55:0 -50:0 0:35 0:-35 35:-30" (AZ left +, EL up +)
#   --launch-arg  one more argument for deploy/launch.sh (repeatable), e.g. --model 7dof
# Loopback only (launch.sh's Cyclone configuration), DDS domain 74, no
# Prometheus or web server. About 20 s per jump.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
out="$repo/out/wide-acquisition" jumps="40:0 50:0 55:0 -50:0 0:35 0:-35 35:-30" reference=1 extra=()
while [ $# -gt 0 ]; do
  case $1 in
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    --out) out=$2; shift 2 ;;
    --jumps) jumps=$2; shift 2 ;;
    --no-wide-reference) reference=0; shift ;;
    --launch-arg) extra+=("$2"); shift 2 ;;
    *) echo "wide-acquisition.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
uptime | tee "$out/uptime.txt"
# The head's initial line of sight (model.q_initial_rad: the range centres,
# eye tilt 0.131 rad down): the camera at (0.1198, 0, 0.1719) m in B.
point() {  # point AZ EL -> "x,y,z" 1.4 m from the camera, AZ left / EL up of the initial gaze
  python3 - "$1" "$2" <<'EOF'
import math, sys
az, el = (math.radians(float(a)) for a in sys.argv[1:3])
t = 0.1309  # initial eye tilt (down)
c = (0.1198, 0.0, 0.1719)
# direction in the gaze frame (x along the gaze, y left, z up), then tilted down by t about y
d = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
x = d[0] * math.cos(t) + d[2] * math.sin(t)
z = -d[0] * math.sin(t) + d[2] * math.cos(t)
print(",".join(f"{v:.4f}" for v in (c[0] + 1.4 * x, c[1] + 1.4 * d[1], c[2] + 1.4 * z)))
EOF
}
run() {  # run NAME AZ EL [--wide]
  local name=$1 az=$2 el=$3; shift 3
  local front side
  front=$(point 0 0) side=$(point "$az" "$el")
  printf 't,x,y,z\n0,%s\n3.0,%s\n3.001,%s\n7.0,%s\n' "$front" "$front" "$side" "$side" >"$out/$name.csv"
  "$repo/deploy/launch.sh" --camera render "$@" --trajectory "$out/$name.csv" --duration 9.5 --out "$out/$name" \
    --overwrite --domain 74 --no-realtime --prometheus off --web off "${extra[@]}" >"$out/$name.log" 2>&1 ||
    { echo "wide-acquisition.sh: $name: launch.sh failed (see $out/$name.log)" >&2; return 1; }
  python3 - "$out/$name/recording.sqlite" "$name" "$side" <<'EOF'
import math, sqlite3, sys
db = sqlite3.connect(sys.argv[1])
name, side = sys.argv[2], [float(v) for v in sys.argv[3].split(",")]
near = lambda x, y, z: math.dist((x, y, z), side) < 0.05
jump = min((s for s, x, y, z in db.execute("SELECT stamp_ns, x_m, y_m, z_m FROM truth") if near(x, y, z)), default=None)
if jump is None:
    print(f"{name}: no jump in the truth"); sys.exit(1)
def first(source):
    r = db.execute("SELECT MIN(capture_time_ns) FROM observations WHERE source = ? AND capture_time_ns >= ?",
                   (source, jump)).fetchone()[0]
    return "-" if r is None else f"{(r - jump) * 1e-9:.3f}"
cyc = [((t - jump) * 1e-9, e) for t, e in db.execute(
    "SELECT cycle_time_ns, pointing_error_deg FROM cycles WHERE cycle_time_ns > ? AND pointing_error_deg IS NOT NULL "
    "ORDER BY cycle_time_ns", (jump,))]
if not cyc:
    print(f"{name}: no cycles after the jump"); sys.exit(1)
below = lambda lim: next((f"{t:.3f}" for t, e in cyc if e < lim), "-")
settled = "-"
for i, (t, e) in enumerate(cyc):
    if all(e2 < 1.0 for _, e2 in cyc[i:]):
        settled = f"{t:.3f}"; break
final = max((e for t, e in cyc if 3.0 < t < 4.0), default=float("nan"))
print(f"| {name} | {cyc[0][1]:.1f} | {first(6)} | {first(4)} | {below(5.0)} | {below(2.0)} | {settled} | {final:.2f} |")
EOF
}
echo "| run | jump [deg] | wide [s] | narrow [s] | <5 deg [s] | <2 deg [s] | settled <1 deg [s] | 3-4 s max [deg] |" | tee "$out/table.md"
echo "|---|---|---|---|---|---|---|---|" | tee -a "$out/table.md"
for j in $jumps; do
  az=${j%%:*} el=${j##*:}
  run "wide_${az}_${el}" "$az" "$el" --wide | tee -a "$out/table.md"
done
if [ "$reference" = 1 ]; then
  j=${jumps%% *}
  run "narrow_only_${j%%:*}_${j##*:}" "${j%%:*}" "${j##*:}" | tee -a "$out/table.md"
fi
uptime | tee -a "$out/uptime.txt"
echo "table: $out/table.md"
