#!/usr/bin/env bash
# The cost of the secure profile in the whole system: the four services
# (simulated camera and head, paper trajectory) run once per profile, one
# after the other, on this machine (loopback):
#   plain    deploy/cyclonedds-loopback.xml
#   signed   the secure profile with every topic SIGNed (the governance's
#            control-topic rules ENCRYPT_WITH_ORIGIN_AUTHENTICATION -> SIGN,
#            re-signed in a temporary copy of the PKI)
#   secure   the secure profile as deployed (control topics encrypted with
#            origin authentication, the others signed: docs/SECURITY.md)
# For each: the controller's cycle compute time and command -> servo apply
# latency (the monitor's summary.json, p50/p99), the pointing error (rms),
# and the CPU of each service: its CPU time (utime + stime from
# /proc/PID/stat) over its life (start-up, DDS Security handshake and
# shutdown included), sampled every 0.2 s until it exits. Prints one markdown
# table. docs/SECURITY.md and docs/BENCHMARKS.md have the figures.
#   deploy/security/bench-security-system.sh [DURATION_S=20] [PROFILES="plain signed secure"]
# Environment: GAZE_BIN (default build/bin), GAZE_BENCH_PKI (a PKI of
# make-pki.sh; default: one made in a temporary folder), GAZE_BENCH_DOMAIN
# (default 116), GAZE_BENCH_OUT (keep the runs' folders there; default: temporary).
set -euo pipefail
cd "$(dirname "$0")/../.."
dur=${1:-20} profiles=${2:-plain signed secure}
bin=${GAZE_BIN:-build/bin}
domain=${GAZE_BENCH_DOMAIN:-116}
for e in servo_gateway gaze_controller gaze_monitor vision_gateway; do
  [ -x "$bin/$e" ] || { echo "bench-security-system.sh: $bin/$e not found (GAZE_BIN)" >&2; exit 2; }
done
tmp=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT INT TERM
outroot=${GAZE_BENCH_OUT:-$tmp/out}
mkdir -p "$outroot"
pki=${GAZE_BENCH_PKI:-}
if [ -z "$pki" ]; then
  pki=$tmp/pki
  deploy/security/make-pki.sh "$pki" >/dev/null
fi
# The signed variant: a copy of the PKI whose governance SIGNs every topic.
cp -a "$pki" "$tmp/pki-signed"
python3 - "$pki/governance.xml" > "$tmp/pki-signed/governance.xml" <<'PY'
import re, sys
s = open(sys.argv[1]).read()
head, sep, rules = s.partition("<topic_access_rules>")
assert sep, "no topic_access_rules in the governance"
rules = re.sub(r"<metadata_protection_kind>\w+</metadata_protection_kind>",
               "<metadata_protection_kind>SIGN</metadata_protection_kind>", rules)
sys.stdout.write(head + sep + rules)
PY
openssl smime -sign -text -in "$tmp/pki-signed/governance.xml" -out "$tmp/pki-signed/governance.p7s" \
  -signer "$pki/permissions_ca.pem" -inkey "$pki/private/permissions_ca_key.pem"

hz=$(getconf CLK_TCK)
# "CPU_TICKS LIFE_S" of a live process: utime + stime, and the time since it started (/proc/uptime - starttime).
cpu_of() {
  local st up
  st=$(cat "/proc/$1/stat" 2>/dev/null) || return 0
  up=$(cut -d' ' -f1 /proc/uptime)
  awk -v up="$up" -v hz="$hz" '{sub(/^.*\) /, ""); print $12 + $13, up - $20 / hz}' <<<"$st"
}

one() {  # one PROFILE -> a table row
  local prof=$1 uri="file://$PWD/deploy/cyclonedds-secure-loopback.xml" dir=$pki out=$outroot/$1
  [ "$prof" = plain ] && uri="file://$PWD/deploy/cyclonedds-loopback.xml"
  [ "$prof" = signed ] && dir=$tmp/pki-signed
  rm -rf "$out"; mkdir -p "$out/logs"
  export CYCLONEDDS_URI=$uri GAZE_SECURITY_DIR=$dir GAZE_DDS_DOMAIN=$domain
  local names=(servo_gateway gaze_controller gaze_monitor vision_gateway) p=() i
  GAZE_IDENTITY=servo_gateway "$bin/servo_gateway" --no-realtime >"$out/logs/servo_gateway.log" 2>&1 & p+=($!)
  GAZE_IDENTITY=gaze_controller "$bin/gaze_controller" --no-realtime >"$out/logs/gaze_controller.log" 2>&1 & p+=($!)
  GAZE_IDENTITY=gaze_monitor "$bin/gaze_monitor" --out "$out" --trajectory paper --stop-at-run-end \
    --prometheus off --web off >"$out/logs/gaze_monitor.status" 2>"$out/logs/gaze_monitor.log" & p+=($!)
  GAZE_IDENTITY=vision_gateway "$bin/vision_gateway" --source sim --trajectory paper --min-readers 2 \
    --duration "$dur" >"$out/logs/vision_gateway.log" 2>&1 & p+=($!)
  pids+=("${p[@]}")
  local -a cpu=(0 0 0 0) life=(0 0 0 0)
  local t0 t_end
  t0=$(date +%s.%N)
  # Until the monitor has its summary (it stops 0.25 s after the run's end), at most DURATION + 60 s.
  t_end=$(python3 -c "print($t0 + $dur + 60)")
  while kill -0 "${p[2]}" 2>/dev/null && python3 -c "import sys; sys.exit(0 if $(date +%s.%N) < $t_end else 1)"; do
    for i in 0 1 2 3; do
      c=$(cpu_of "${p[$i]}"); [ -n "$c" ] && read -r "cpu[$i]" "life[$i]" <<<"$c"
    done
    sleep 0.2
  done
  for i in 0 1 2 3; do c=$(cpu_of "${p[$i]}"); [ -n "$c" ] && read -r "cpu[$i]" "life[$i]" <<<"$c"; done
  for i in 1 0 3 2; do kill -TERM "${p[$i]}" 2>/dev/null || true; done
  for i in 0 1 2 3; do
    for _ in $(seq 50); do kill -0 "${p[$i]}" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "${p[$i]}" 2>/dev/null || true
    wait "${p[$i]}" 2>/dev/null || true
  done
  python3 - "$prof" "$out/summary.json" "$dur" "$hz" "${cpu[@]}" "${life[@]}" <<'PY'
import json, sys
prof, path, dur, hz = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
cpu = [float(x) / hz for x in sys.argv[5:9]]
life = [max(float(x), 1e-9) for x in sys.argv[9:13]]
try:
    d = json.load(open(path))
except Exception as e:
    print(f"| {prof} | no summary ({e}) |")
    sys.exit(0)
c, l, p = d["compute_time_us"], d["latency_ms"]["command_to_servo"], d["pointing_error_deg"]
cells = [prof, f"{d['cycles']}", f"{c['p50']:.1f} / {c['p99']:.1f}", f"{l['p50']:.3f} / {l['p99']:.3f}", f"{p['rms']:.3f}"]
cells += [f"{s:.2f} s / {t:.1f} s = {100 * s / t:.1f} %" for s, t in zip(cpu, life)]
print("| " + " | ".join(cells) + " |")
PY
}

echo "| profile | cycles | cycle compute p50 / p99 [µs] | command -> servo apply p50 / p99 [ms] | pointing error rms [°] | CPU servo_gateway (CPU time / life = % of a core) | gaze_controller | gaze_monitor | vision_gateway |"
echo "|---|---|---|---|---|---|---|---|---|"
for prof in $profiles; do one "$prof"; done
