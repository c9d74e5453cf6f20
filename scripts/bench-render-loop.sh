#!/usr/bin/env bash
# Closed-loop tracking with the rendered stereo camera against the 3-D noise
# camera: for the paper trajectory and each class of the trajectory suite
# (docs/QUALITY.md), runs the whole distributed system (deploy/launch.sh) twice,
# --camera sim and --camera render, and tabulates the pointing error against
# the true target (rms and max [deg], summary.json's pointing_error_deg, from
# the end of the lead-in) into a Markdown table, OUT/table.md.
#
#   scripts/bench-render-loop.sh [--out DIR] [--seeds "1 2"] [--classes "paper multisine ..."]
#                                [--robot-id-base meas] [--first-id N] [--bin DIR] [--config FILE]
#                                [--cameras "sim render"] [--table-only]
#
#   --out DIR         one folder per run (CLASS_sSEED_CAMERA), uptime.txt, table.md
#                     (default: out/bench-render-loop of the source tree)
#   --seeds S         seeds (default: "1"): the suite's CLASS:SEED and the camera's --seed
#                     (the paper trajectory has no seed of its own: only the camera's)
#   --classes C       default: paper multisine stopgo steps depth elevation figure8 drift walk
#   --robot-id-base B every launch gets its own robot id B<N>, N counting from --first-id
#                     (default meas, 100): runs never meet on DDS
#   --bin DIR         the executables (default build/bin)
#   --config FILE     the configuration for every run (default: launch.sh's, config/gaze.yaml)
#   --cameras C       run only these of sim, render (default both; the table pairs what is there)
#   --table-only      do not run; tabulate the runs already in DIR
#
# Every run: --prometheus 127.0.0.1:0 --web off, launch.sh's loopback Cyclone
# configuration (nothing leaves 127.0.0.1). Runs are sequential. The table
# gives each run's DDS deadline misses (summary.json) and, in brackets, those
# while the camera still ran (before the last truth sample): on
# gaze/target_observation (frames without the target: out of view, not
# rendered) and on the other topics plus liveliness losses (a stalled service:
# the machine was loaded, repeat the run). The rest are the shutdown's.
# Needs the build: vision_gateway gaze_controller servo_gateway gaze_monitor gaze_sim.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
out="$repo/out/bench-render-loop" seeds="1" idbase=meas first=100 bin="$repo/build/bin" table_only=0 config_arg=() cameras="sim render"
classes="paper multisine stopgo steps depth elevation figure8 drift walk"
usage() { sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case $1 in
    -h|--help) usage; exit 0 ;;
    --out) out=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --classes) classes=$2; shift 2 ;;
    --robot-id-base) idbase=$2; shift 2 ;;
    --first-id) first=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --config) config_arg=(--config "$2"); shift 2 ;;
    --cameras) cameras=$2; shift 2 ;;
    --table-only) table_only=1; shift ;;
    *) echo "bench-render-loop.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"

spec_of() {  # spec_of CLASS SEED: the --trajectory of the class
  case $1 in
    paper) echo paper ;;
    *) echo "$1:$2" ;;   # figure8:SEED is the suite's class (figure8 alone: the 10-min fault trial)
  esac
}

if [ $table_only = 0 ]; then
  n=$first
  for seed in $seeds; do
    for c in $classes; do
      for cam in $cameras; do
        run="$out/${c}_s${seed}_${cam}"
        echo "== $c seed $seed camera $cam ${config_arg[*]}: $(uptime)" | tee -a "$out/uptime.txt"
        rc=0
        "$repo/deploy/launch.sh" --trajectory "$(spec_of "$c" "$seed")" --seed "$seed" --camera "$cam" \
          --out "$run" --overwrite --robot-id "$idbase$n" --prometheus 127.0.0.1:0 --web off \
          --bin "$bin" "${config_arg[@]}" >"$run.log" 2>&1 || rc=$?
        echo "   exit $rc, $(grep -m1 'pointing error rms' "$run.log" || echo 'no summary')" | tee -a "$out/uptime.txt"
        n=$((n + 1))
      done
    done
  done
fi

python3 - "$out" "$seeds" "$classes" <<'PY' | tee "$out/table.md"
import json, math, os, sqlite3, sys
out, seeds, classes = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()

def run(c, s, cam):
    d = os.path.join(out, f"{c}_s{s}_{cam}")
    try:
        summ = json.load(open(os.path.join(d, "summary.json")))
        sim = json.load(open(os.path.join(d, "sim_summary.json")))
    except (OSError, ValueError):
        return None
    # Deadline misses while the camera ran (before the last true-target sample,
    # published by the vision gateway until its end) against all of them.
    # On gaze/target_observation they are frames without the target (out of the
    # view, not rendered for want of joint state) or a late camera; on the other
    # topics a stalled service: the machine's load.
    mid_obs = mid_other = 0
    try:
        db = sqlite3.connect(f"file:{os.path.join(d, 'recording.sqlite')}?mode=ro", uri=True)
        end_ns = db.execute("select max(stamp_ns) from truth").fetchone()[0] or 0
        for topic, old, new in db.execute("select topic, old_value, new_value from qos_events "
                                          "where counter in ('deadline_missed', 'liveliness_lost') and time_ns <= ?", (end_ns,)):
            if topic == "gaze/target_observation":
                mid_obs += max(0, (new or 0) - (old or 0))
            else:
                mid_other += max(0, (new or 0) - (old or 0))
        obs = db.execute("select count(*) from observations").fetchone()[0]
    except sqlite3.Error:
        obs = None
    p = summ.get("pointing_error_deg", {})
    return dict(rms=p.get("rms"), max=p.get("max"), in_rms=sim["pointing_error_deg"]["rms"],
                misses=sum(summ.get("deadline_misses", {}).values()), mid_obs=mid_obs, mid_other=mid_other, obs=obs,
                dur=summ.get("duration_s"))

def f(v, fmt=".2f"):
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

print("| class | seed | sim rms / max [deg] | render rms / max [deg] | ratio rms (max) render/sim | in-process rms (noise camera) | observations sim / render | deadline misses sim / render (mid-run: observations, other topics + liveliness) |")
print("|---|---|---|---|---|---|---|---|")
ratios = []
for c in classes:
    for s in seeds:
        a, b = run(c, s, "sim"), run(c, s, "render")
        if a is None and b is None:
            continue
        a = a or {}; b = b or {}
        r = None
        if a.get("rms") and b.get("rms") is not None:
            r = b["rms"] / a["rms"]; ratios.append(r)
        rm = b["max"] / a["max"] if a.get("max") and b.get("max") is not None else None
        flag = lambda x: "" if not x else f"{x.get('misses', 0)} ({x.get('mid_obs', 0)}, {x.get('mid_other', 0)})"
        print(f"| {c} | {s} | {f(a.get('rms'))} / {f(a.get('max'))} | {f(b.get('rms'))} / {f(b.get('max'))} | "
              f"{f(r)} ({f(rm)}) | {f(a.get('in_rms'))} | {f(a.get('obs'), 'd')} / {f(b.get('obs'), 'd')} | "
              f"{flag(a)} / {flag(b)} |")
if ratios:
    g = math.exp(sum(math.log(x) for x in ratios) / len(ratios))
    print(f"\nGeometric mean of the rms ratios render/sim over {len(ratios)} pairs: {g:.2f}")
PY
