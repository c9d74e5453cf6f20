#!/usr/bin/env bash
# One DDS hop, the project's layer against Cyclone's own ddsperf, in the same
# run on this machine: ping/pong at 100 Hz, best effort (as the control
# topics), payload of the observation (64 B) and of the joint command
# (112 B); one-way latency = round trip / 2 (ddsperf prints it so already:
# its pong handler records (tnow - source_timestamp) / 2; this script once
# halved it a second time). Both tools carry the send instant in the
# sample's source timestamp and stamp replies in the receive thread.
# Alternates the two tools,
# REPS times each, DURATION seconds per run. Prints a markdown table.
#   scripts/bench-dds.sh [DURATION_S=20] [REPS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
dur=${1:-20}
reps=${2:-3}
export CYCLONEDDS_URI="file://$PWD/deploy/cyclonedds-loopback.xml"
tmp=$(mktemp -d)
pids=()
trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$tmp"' EXIT INT TERM

ours() {  # ours TYPE -> "p50 p99 max" [us]
  GAZE_DDS_DOMAIN=91 build/bin/bench_dds_hop pong --type "$1" --duration $((dur + 3)) >/dev/null 2>&1 &
  local pong=$!; pids+=($pong)
  sleep 0.5
  GAZE_DDS_DOMAIN=91 build/bin/bench_dds_hop ping --type "$1" --rate 100 --duration "$dur" 2>/dev/null |
    sed -n 's/.*p50 \([0-9.]*\) us  p99 \([0-9.]*\) us  max \([0-9.]*\) us.*/\1 \2 \3/p'
  wait $pong 2>/dev/null || true
}
ddsperf_run() {  # ddsperf_run SIZE -> "p50 p99 max" [us], one-way (ddsperf's own half round trip)
  ddsperf -i 92 -u -D $((dur + 3)) pong >/dev/null 2>&1 &
  local pong=$!; pids+=($pong)
  sleep 0.5
  ddsperf -i 92 -u -D "$dur" ping 100Hz size "$1" > "$tmp/ping.txt" 2>&1 || true
  wait $pong 2>/dev/null || true
  # Per-second lines: "... size S mean .. min .. 50% Xus 90% .. 99% Yus max Zus cnt N". The
  # run's figures: the median of the per-second medians and p99s, the largest max.
  python3 - "$tmp/ping.txt" <<'PY'
import re, sys, statistics
p50, p99, mx = [], [], []
for line in open(sys.argv[1]):
    m = re.search(r"50% ([0-9.]+)us .*99% ([0-9.]+)us max ([0-9.]+)us", line)
    if m:
        p50.append(float(m.group(1))); p99.append(float(m.group(2))); mx.append(float(m.group(3)))
if p50:
    print("%.1f %.1f %.1f" % (statistics.median(p50), statistics.median(p99), max(mx)))
PY
}

echo "| payload | tool | run | one-way p50 [µs] | p99 [µs] | max [µs] |"
echo "|---|---|---|---|---|---|"
declare -A o50 d50
for type in observation command; do
  size=$([ $type = observation ] && echo 64 || echo 112)
  for r in $(seq "$reps"); do
    read -r a b c <<<"$(ours $type)"
    echo "| $type ($size B) | gaze::dds (bench_dds_hop) | $r | $a | $b | $c |"
    o50[$type]+="$a "
    read -r a b c <<<"$(ddsperf_run $size)"
    echo "| $type ($size B) | ddsperf | $r | $a | $b | $c |"
    d50[$type]+="$a "
  done
done
echo
for type in observation command; do
  python3 -c "
import statistics, sys
o = [float(x) for x in sys.argv[1].split()]; d = [float(x) for x in sys.argv[2].split()]
print('%s: median one-way p50 ours %.1f us, ddsperf %.1f us, ratio %.2f' % (sys.argv[3], statistics.median(o), statistics.median(d), statistics.median(o) / statistics.median(d)))
" "${o50[$type]}" "${d50[$type]}" "$type"
done
