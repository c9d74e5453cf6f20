#!/usr/bin/env bash
# The systemd units of deploy/systemd/ against systemd's own checks, offline
# (no running systemd needed; docs/DEPLOY.md, "systemd units"):
#   - `systemd-analyze verify`: every key known and parsed, the ExecStart
#     command (/bin/sh) executable; any warning fails;
#   - `systemd-analyze security --offline=yes`: the overall exposure of each
#     unit, printed; above MAX (default 4.0) fails.
#   scripts/check-units.sh [MAX=4.0] [UNIT_FILE...]
# Exit 0: all good; 1: a unit fails; 77: systemd-analyze is missing (CTest
# reports the test as skipped).
set -uo pipefail
cd "$(dirname "$0")/.."
max=${1:-4.0}
shift || true
units=("$@")
[ ${#units[@]} -gt 0 ] || units=(deploy/systemd/*.service)

if ! command -v systemd-analyze >/dev/null 2>&1; then
  echo "check-units.sh: systemd-analyze not found: skipped" >&2
  exit 77
fi
if ! [[ $max =~ ^[0-9]+(\.[0-9])?$ ]]; then
  echo "check-units.sh: MAX must be an exposure such as 4.0, not '$max'" >&2
  exit 2
fi
# --threshold is the exposure times 10 (0-100).
threshold=$(awk -v m="$max" 'BEGIN { printf "%d", m * 10 + 0.5 }')
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

fail=0
for u in "${units[@]}"; do
  name=$(basename "$u")
  if ! systemd-analyze verify "$u" >"$tmp/verify" 2>&1 || [ -s "$tmp/verify" ]; then
    echo "FAIL $name: systemd-analyze verify:"
    sed 's/^/  /' "$tmp/verify"
    fail=1
  fi
  systemd-analyze security --offline=yes --threshold="$threshold" "$u" >"$tmp/security" 2>&1
  rc=$?
  exposure=$(sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p' "$tmp/security")
  if [ -z "$exposure" ]; then
    echo "FAIL $name: no exposure from systemd-analyze security (status $rc):"
    sed 's/^/  /' "$tmp/security"
    fail=1
  elif [ $rc -ne 0 ]; then
    echo "FAIL $name: exposure $exposure (at most $max); what is still open:"
    grep '✗' "$tmp/security" | sed 's/^/  /'
    fail=1
  else
    echo "ok   $name: exposure $exposure (at most $max)"
  fi
done
exit $fail
