#!/usr/bin/env bash
# Soak benchmark (not in CI; figures in docs/BENCHMARKS.md, "Soak"): runs the
# whole system (deploy/launch.sh, loopback only) for a given duration and,
# every INTERVAL seconds, samples each service's resident memory (VmRSS, and
# its anonymous, file-backed and shared parts) and
# open file descriptors and the recording's disk use into OUT/soak.csv; at the
# end prints per series the first and last values and a verdict:
#   flat      RSS: the median of the last quarter within max(5 %, 2 MB) of the
#             median of the second quarter (the first quarter is warm-up:
#             DDS discovery, SQLite's page cache, allocator arenas);
#             descriptors: the last quarter's maximum not above the second
#             quarter's maximum;
#   bounded   disk: never above the configured limit (recording_max_mb) + 2 %;
#   growing   anything else.
# Only the samples of the run window (t <= duration) count: the monitor's
# report at the end attaches every segment (more descriptors and memory).
# Run it alone: a build or a test suite running meanwhile changes the figures.
#
#   scripts/soak.sh [--duration S] [--out DIR] [--interval S] [--max-mb MB] [--every-n N]
#                   [--trajectory T] [--config FILE] [--bin DIR] [--domain N] [--no-realtime]
#
#   --duration S    run time [s] (default 3600)
#   --out DIR       a new folder: soak.csv, soak.yaml, launch.log, the run in DIR/run (default out/soak)
#   --interval S    sampling period [s] (default 10)
#   --max-mb MB     monitor.recording_max_mb for the run (default 40: reached in ~10 min,
#                   so that a short soak shows the rotation; 0: no limit)
#   --every-n N     monitor.recording_joint_state_every_n (default: the configuration's)
#   --trajectory T  the target's motion (default figure8: 10 min, then at rest)
#   --config FILE   the configuration to start from (default config/gaze.yaml)
#   --bin DIR       the executables (default build/bin)
#   --domain N      DDS domain (default 90; robot id "soak")
#   --no-realtime   passed to the launcher
# Exit status: 0 every series flat or bounded; 1 something grows, or the
# system did not run to the end; 2 bad arguments.
set -uo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
duration=3600 out="$repo/out/soak" interval=10 max_mb=40 every_n="" trajectory=figure8
config="$repo/config/gaze.yaml" bin="$repo/build/bin" domain=90 rt=()
usage() { sed -n '2,/^set -uo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --interval) interval=$2; shift 2 ;;
    --max-mb) max_mb=$2; shift 2 ;;
    --every-n) every_n=$2; shift 2 ;;
    --trajectory) trajectory=$2; shift 2 ;;
    --config) config=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    --no-realtime) rt=(--no-realtime); shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "soak.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for v in duration interval max_mb; do
  [[ ${!v} =~ ^[0-9]+(\.[0-9]+)?$ ]] || { echo "soak.sh: --${v//_/-} must be a number, not '${!v}'" >&2; exit 2; }
done
[ -f "$config" ] || { echo "soak.sh: no configuration $config" >&2; exit 2; }
if [ -e "$out" ] && [ -n "$(ls -A "$out" 2>/dev/null)" ]; then
  echo "soak.sh: $out is not empty: choose another --out" >&2; exit 2
fi
mkdir -p "$out" || { echo "soak.sh: cannot make $out" >&2; exit 2; }
out=$(cd "$out" && pwd)

# The run's configuration: the given one with the retention under test (the
# URDF made absolute, since the copy lives elsewhere).
cfg_dir=$(cd "$(dirname "$config")" && pwd)
python3 - "$config" "$cfg_dir" "$out/soak.yaml" "$max_mb" "$every_n" <<'PY' || { echo "soak.sh: cannot write soak.yaml" >&2; exit 2; }
import os, re, sys
src, base, dst, max_mb, every_n = sys.argv[1:]
text = open(src).read()
def absolute(m):
    p = m.group(2)
    return m.group(1) + (p if os.path.isabs(p) else os.path.join(base, p)) + m.group(3)
text = re.sub(r"^(  urdf: )(\S+)(.*)$", absolute, text, count=1, flags=re.M)
def setkey(text, key, value):
    new, n = re.subn(r"^(  %s: )\S+" % key, r"\g<1>" + value, text, count=1, flags=re.M)
    if n != 1:
        sys.exit("no monitor key " + key)
    return new
text = setkey(text, "recording_max_mb", max_mb)
if every_n:
    text = setkey(text, "recording_joint_state_every_n", every_n)
open(dst, "w").write(text)
PY

csv="$out/soak.csv"
services=(servo_gateway gaze_controller vision_gateway gaze_monitor)
{
  printf 't_s'
  for s in "${services[@]}"; do printf ',%s_pid,%s_rss_kb,%s_fds,%s_anon_kb,%s_file_kb,%s_shmem_kb' "$s" "$s" "$s" "$s" "$s" "$s"; done
  printf ',recording_bytes,recording_files\n'
} >"$csv"

echo "soak: $duration s of the whole system (trajectory $trajectory, retention ${max_mb} MB), sampled every $interval s into $csv"
"$repo/deploy/launch.sh" --duration "$duration" --trajectory "$trajectory" --out "$out/run" --config "$out/soak.yaml" \
  --bin "$bin" --domain "$domain" --robot-id soak --prometheus 127.0.0.1:0 --web 127.0.0.1:0 "${rt[@]}" >"$out/launch.log" 2>&1 &
launcher=$!
trap 'echo "soak.sh: interrupted: stopping the launcher (pid $launcher)"; kill -INT $launcher 2>/dev/null; wait $launcher; exit 130' INT TERM

pid_of() {  # the PID the launcher printed for a service ("started NAME (pid N)")
  sed -n "s/^started $1 (pid \([0-9]*\)).*/\1/p" "$out/launch.log" | tail -1
}
start_s=$(date +%s.%N)
next=0
while kill -0 $launcher 2>/dev/null; do
  now=$(date +%s.%N)
  t=$(awk -v a="$now" -v b="$start_s" 'BEGIN { printf "%.1f", a - b }')
  if awk -v t="$t" -v n="$next" 'BEGIN { exit !(t >= n) }'; then
    line="$t"
    for s in "${services[@]}"; do
      p=$(pid_of "$s")
      if [ -n "$p" ] && [ -r "/proc/$p/status" ]; then
        # VmRSS and its parts: anonymous (heap, stacks), file-backed (code, mapped files), shared memory.
        read -r rss anon file shm < <(awk '/^VmRSS:/ {r=$2} /^RssAnon:/ {a=$2} /^RssFile:/ {f=$2} /^RssShmem:/ {s=$2}
                                         END { print r, a, f, s }' "/proc/$p/status")
        fds=$(ls "/proc/$p/fd" 2>/dev/null | wc -l)
        line+=",$p,${rss:-},$fds,${anon:-},${file:-},${shm:-}"
      else
        line+=",,,,,,"
      fi
    done
    bytes=0 files=0
    if [ -d "$out/run" ]; then
      for f in "$out"/run/recording*.sqlite*; do
        # A segment may be renamed or deleted between the glob and the stat (rotation).
        n=$(stat -c %s "$f" 2>/dev/null) || continue
        bytes=$((bytes + n)); files=$((files + 1))
      done
    fi
    echo "$line,$bytes,$files" >>"$csv"
    next=$(awk -v n="$next" -v i="$interval" 'BEGIN { print n + i }')
  fi
  sleep 1
done
wait $launcher
launch_rc=$?
trap - INT TERM
echo "soak: the launcher exited with status $launch_rc (log: $out/launch.log)"

python3 - "$csv" "$max_mb" "$launch_rc" "$duration" <<'PY'
import csv, statistics, sys
path, max_mb, launch_rc, duration = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
# The run window only: after it the monitor writes its report (it attaches
# every segment and reads the cycles: more memory and descriptors, by design).
rows = [r for r in csv.DictReader(open(path)) if float(r["t_s"]) <= duration]
services = ["servo_gateway", "gaze_controller", "vision_gateway", "gaze_monitor"]
ok = launch_rc == 0
def series(key):
    return [(float(r["t_s"]), float(r[key])) for r in rows if r.get(key)]
def quarters(v):
    n = len(v)
    return v[n // 4: n // 2], v[3 * n // 4:]
def trend_mb_per_h(key):
    # Least-squares slope after the first quarter (warm-up), MB per hour.
    pts = series(key)
    pts = pts[len(pts) // 4:]
    if len(pts) < 3:
        return float("nan")
    mt = statistics.mean(t for t, _ in pts)
    mv = statistics.mean(v for _, v in pts)
    den = sum((t - mt) ** 2 for t, _ in pts)
    return sum((t - mt) * (v - mv) for t, v in pts) / den * 3600 / 1024 if den > 0 else float("nan")
print(f"== Soak verdict ({len(rows)} samples over {float(rows[-1]['t_s']) if rows else 0:.0f} s)")
if len(rows) < 8:
    print("  too few samples for a verdict (at least 8)")
    sys.exit(1)
for s in services:
    pids = {r[s + "_pid"] for r in rows if r[s + "_pid"]}
    rss = [v for _, v in series(s + "_rss_kb")]
    fds = [v for _, v in series(s + "_fds")]
    if not rss:
        print(f"  {s:16s} no samples"); ok = False; continue
    (r2, r4), (f2, f4) = quarters(rss), quarters(fds)
    m2, m4 = statistics.median(r2), statistics.median(r4)
    rss_flat = m4 - m2 <= max(0.05 * m2, 2048)
    fds_flat = max(f4) <= max(f2)
    ok = ok and rss_flat and fds_flat and len(pids) == 1
    print(f"  {s:16s} RSS {rss[0] / 1024:7.1f} -> {rss[-1] / 1024:7.1f} MB (median 2nd quarter {m2 / 1024:.1f}, "
          f"last {m4 / 1024:.1f}, max {max(rss) / 1024:.1f}): {'flat' if rss_flat else 'GROWING'}; "
          f"fds {int(fds[0])} -> {int(fds[-1])} (max {int(max(fds))}): {'flat' if fds_flat else 'GROWING'}"
          + ("" if len(pids) == 1 else f"; {len(pids)} PIDs (restarted)"))
    if series(s + "_anon_kb"):
        parts = ", ".join(f"{k} {series(s + '_' + k + '_kb')[0][1] / 1024:.1f} -> {series(s + '_' + k + '_kb')[-1][1] / 1024:.1f} MB "
                          f"({trend_mb_per_h(s + '_' + k + '_kb'):+.2f} MB/h)" for k in ("anon", "file", "shmem"))
        print(f"  {'':16s} trend after the first quarter: RSS {trend_mb_per_h(s + '_rss_kb'):+.2f} MB/h; {parts}")
disk = [v for _, v in series("recording_bytes")]
files = [v for _, v in series("recording_files")]
limit = max_mb * 1e6
bounded = limit == 0 or max(disk) <= limit * 1.02
ok = ok and bounded
print(f"  {'recording':16s} disk {disk[0] / 1e6:.1f} -> {disk[-1] / 1e6:.1f} MB (max {max(disk) / 1e6:.1f}, limit "
      f"{'none' if limit == 0 else f'{max_mb:g} MB'}), files {int(files[-1])} (max {int(max(files))}): "
      f"{'bounded' if bounded else 'GROWING'}")
if launch_rc != 0:
    print(f"  the launcher exited {launch_rc}: the system did not run to the end")
print("verdict:", "flat" if ok else "growing")
sys.exit(0 if ok else 1)
PY
