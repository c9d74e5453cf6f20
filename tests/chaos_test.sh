#!/usr/bin/env bash
# The chaos CTest (issue 22; docs/FAULTS.md "Chaos"): scripts/chaos.sh for
# DURATION s with a fault every 5-8 s, from the seeded deck of every kind and
# target (18 cards: each tried at least once), judged by chaos_report.py
# against the issue's goals: every fault detected (or without effect), the
# head at rest within 150 ms of the last fresh command whenever the servo
# stops it, 0 stale commands applied, every fault back to TRACKING, no joint
# state the independent observer saw missing from the recordings outside the
# fault windows, a monitor kill -9 losing at most its commit interval,
# resources flat. A try INCONCLUSIVE (a timing goal missed during a machine
# stall above the 100 ms cap: exit 3) is run again, once; it never passes.
#   tests/chaos_test.sh BUILD_DIR [DURATION_S=240] [SEED=22]
# Root only (namespaces, nftables, a tmpfs): exit 77 (skipped) otherwise.
set -uo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
build=${1:?usage: chaos_test.sh BUILD_DIR [DURATION_S] [SEED]}
duration=${2:-240} seed=${3:-${GAZE_CHAOS_SEED:-22}}
[ "$(id -u)" -eq 0 ] || { echo "chaos_test: not root: skipped"; exit 77; }
# The same preconditions as the netns tests (tests/netns_test.cpp), and a tmpfs mount.
ip netns list >/dev/null 2>&1 || { echo "chaos_test: \`ip netns\` is not available: skipped"; exit 77; }
command -v nft >/dev/null 2>&1 || { echo "chaos_test: nft (nftables) is not installed: skipped"; exit 77; }
probe=$(mktemp -d)
if ! mount -t tmpfs -o size=1m chaos-probe "$probe" 2>/dev/null; then
  rmdir "$probe"; echo "chaos_test: cannot mount a tmpfs (no CAP_SYS_ADMIN?): skipped"; exit 77
fi
umount "$probe"; rmdir "$probe"
out_base="$build/test-output/chaos-$(date -u +%Y%m%dT%H%M%SZ)"
rc=1
for try in 1 2; do
  out="$out_base-try$try"
  echo "== chaos_test: try $try: $duration s, seed $seed, out $out"
  "$repo/scripts/chaos.sh" --duration "$duration" --gap 5:8 --seed "$seed" --bin "$build/bin" --out "$out"
  rc=$?
  [ $rc -eq 3 ] || break
  echo "== chaos_test: try $try INCONCLUSIVE (a machine stall above the cap): once more"
  echo "chaos_test try $try: $(grep -o '"inconclusive": [0-9]*' "$out/chaos.json")" >> "$build/test-output/inconclusive.txt"
  seed=$((seed + 1))
done
[ $rc -eq 0 ] || { echo "chaos_test: FAILED (chaos.sh exit $rc; see $out)"; exit 1; }
# Every card of the deck was drawn (a run too short, or a deck that skips a kind, fails).
python3 - "$out" <<'PY' || exit 1
import json, sys
out = sys.argv[1]
rows = [l.rstrip("\n").split("\t") for l in open(f"{out}/faults.tsv")][1:]
drawn = {(r[2], r[3]) for r in rows}
services = ["vision_gateway", "gaze_controller", "servo_gateway", "gaze_monitor"]
nodes = ["vision", "control", "servo"]
deck = {(k, t) for k in ("kill9", "stop") for t in services} | {(k, n) for k in ("loss", "delay") for n in nodes} | \
       {("clock", "servo"), ("clock", "control"), ("hog", "cpu"), ("disk", "recording")}
missing = sorted(deck - drawn)
if missing:
    print(f"chaos_test: FAILED: {len(rows)} faults, cards never drawn: {missing}")
    sys.exit(1)
j = json.load(open(f"{out}/chaos.json"))
stops = [f for f in j["faults"] if f.get("stop_begins_s") is not None]
print(f"chaos_test: passed: {len(rows)} faults, every one of the {len(deck)} cards; {len(stops)} servo stops; "
      f"stale applies {j['stale_applied']}; recording missing outside windows "
      f"{j['recording'].get('missing_outside')}")
PY
