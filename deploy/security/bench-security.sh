#!/usr/bin/env bash
# The latency cost of the secure profile: one DDS hop through the project's
# layer (tests/bench_dds_hop.cpp, ping/pong at 100 Hz, the joint command's
# payload and QoS), on the plain loopback profile and on the secure one
# (identity "bench"; bench/* is protected like the control topics),
# alternating the two, REPS times each, in DDS domain 75. Prints a markdown
# table and the ratios of the medians. docs/SECURITY.md has the figures.
#   deploy/security/bench-security.sh [DURATION_S=20] [REPS=3] [TYPE=command|observation] [KINDS]
# KINDS (optional, e.g. "NONE SIGN ENCRYPT ENCRYPT_WITH_ORIGIN_AUTHENTICATION"):
# also the secure profile with bench/* protected by each of these
# metadata_protection_kind values instead of the governance's own (a copy of
# the governance re-signed with the PKI's permissions CA key, in a temporary
# folder: the cost of each protection level).
# Environment: GAZE_BIN (default build/bin), GAZE_BENCH_PKI (a PKI of
# make-pki.sh; default: one made in a temporary folder).
set -euo pipefail
cd "$(dirname "$0")/../.."
dur=${1:-20} reps=${2:-3} type=${3:-command} kinds=${4:-}
bin=${GAZE_BIN:-build/bin}
[ -x "$bin/bench_dds_hop" ] || { echo "bench-security.sh: $bin/bench_dds_hop not found (GAZE_BIN)" >&2; exit 2; }
tmp=$(mktemp -d)
pids=()
trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$tmp"' EXIT INT TERM
pki=${GAZE_BENCH_PKI:-}
if [ -z "$pki" ]; then
  pki=$tmp/pki
  deploy/security/make-pki.sh "$pki" >/dev/null
fi
export GAZE_DDS_DOMAIN=75 GAZE_IDENTITY=bench
profiles=(plain secure)
for k in $kinds; do
  # the PKI with the bench/* rule's metadata protection set to $k
  v=$tmp/pki-$k
  mkdir -p "$v/bench"
  cp "$pki/identity_ca.pem" "$pki/permissions_ca.pem" "$v/"
  cp "$pki/bench/cert.pem" "$pki/bench/key.pem" "$pki/bench/permissions.p7s" "$v/bench/"
  python3 - "$pki/governance.xml" "$k" > "$v/governance.xml" <<'PY'
import re, sys
s = open(sys.argv[1]).read()
rule = re.search(r"<topic_rule>\s*<topic_expression>bench/\*</topic_expression>.*?</topic_rule>", s, re.S)
assert rule, "no bench/* rule in the governance"
new = re.sub(r"<metadata_protection_kind>\w+</metadata_protection_kind>",
             f"<metadata_protection_kind>{sys.argv[2]}</metadata_protection_kind>", rule.group(0))
sys.stdout.write(s[:rule.start()] + new + s[rule.end():])
PY
  openssl smime -sign -text -in "$v/governance.xml" -out "$v/governance.p7s" -signer "$pki/permissions_ca.pem" \
    -inkey "$pki/private/permissions_ca_key.pem"
  profiles+=("$k")
done

one() {  # one plain|secure|KIND -> "p50 p99 max lost cpu_ticks ticks_per_s" [us]
  local uri="file://$PWD/deploy/cyclonedds-secure-loopback.xml" dir=$pki
  [ "$1" = plain ] && uri="file://$PWD/deploy/cyclonedds-loopback.xml"
  [ "$1" != plain ] && [ "$1" != secure ] && dir=$tmp/pki-$1
  GAZE_SECURITY_DIR=$dir CYCLONEDDS_URI=$uri "$bin/bench_dds_hop" pong --type "$type" --duration $((dur + 8)) >"$tmp/pong.log" 2>&1 &
  local pong=$!; pids+=($pong)
  sleep 0.5
  GAZE_SECURITY_DIR=$dir CYCLONEDDS_URI=$uri "$bin/bench_dds_hop" ping --type "$type" --rate 100 --duration "$dur" 2>"$tmp/ping.err" |
    sed -n 's/.*lost \([0-9]*\) .*p50 \([0-9.]*\) us  p99 \([0-9.]*\) us  max \([0-9.]*\) us.*/\2 \3 \4 \1/p' |
    tr '\n' ' '
  # CPU time of the pong over its life (echoing 100 samples/s): utime + stime, clock ticks.
  local ticks
  ticks=$(awk '{print $14 + $15}' "/proc/$pong/stat" 2>/dev/null || echo 0)
  echo "$ticks $(getconf CLK_TCK)"
  kill "$pong" 2>/dev/null || true
  wait "$pong" 2>/dev/null || true
}

echo "| profile | run | one-way p50 [µs] | p99 [µs] | max [µs] | lost | pong CPU [s] (its whole life) |"
echo "|---|---|---|---|---|---|---|"
declare -A p50 p99 mx
for r in $(seq "$reps"); do
  for prof in "${profiles[@]}"; do
    read -r a b c l t hz <<<"$(one "$prof")"
    echo "| $prof | $r | $a | $b | $c | $l | $(python3 -c "print(f'{$t / $hz:.2f}')") |"
    p50[$prof]+="$a " p99[$prof]+="$b " mx[$prof]+="$c "
  done
done
echo
echo "| profile | p50 [µs] (median of runs) | p99 [µs] (median) | max [µs] (largest) | p50 ratio | p99 ratio |"
echo "|---|---|---|---|---|---|"
for prof in "${profiles[@]}"; do
  python3 - "$prof" "${p50[$prof]}" "${p99[$prof]}" "${mx[$prof]}" "${p50[plain]}" "${p99[plain]}" <<'PY'
import statistics, sys
name = sys.argv[1]
a, b, c, a0, b0 = ([float(x) for x in v.split()] for v in sys.argv[2:])
m50, m99, m50_0, m99_0 = statistics.median(a), statistics.median(b), statistics.median(a0), statistics.median(b0)
print(f"| {name} | {m50:.1f} | {m99:.1f} | {max(c):.1f} | x{m50 / m50_0:.2f} | x{m99 / m99_0:.2f} |")
PY
done
