#!/usr/bin/env bash
# The fuzz campaign of the vision UDP parser and the UDP flood of the gateway
# (docs/FUZZING.md). Builds the sanitizer tree (clang-14, AddressSanitizer +
# UndefinedBehaviorSanitizer, build-sanitize/; the normal build/ is not
# touched), runs the libFuzzer harness for SECONDS, then the flood test against
# the sanitized vision_gateway. Prints executions, corpus size and results;
# exits non-zero on any finding (crash, invariant, leak, sanitizer report,
# wrong count).
#
#   scripts/run-fuzz.sh [SECONDS=60]      CI (the CTest test fuzz.vision runs it with 60)
#   scripts/run-fuzz.sh 3600              a long campaign
#
# Environment: GAZE_SANITIZE_BUILD (build folder, default build-sanitize),
# GAZE_FLOOD_DATAGRAMS (bad datagrams of the flood, default 100000),
# GAZE_FLOOD_DOMAIN (DDS domain, default 76). The working corpus stays in
# <build>/fuzz/corpus and grows from run to run (delete it for a fresh start);
# <build>/fuzz/history.txt gets one line per run; fuzz.log and flood.log are
# the last run's.
set -euo pipefail

# All in one function, read whole before it runs: editing or updating this
# file while a run is going on cannot change what that run does.
main() {
  cd "$(dirname "$0")/.."
  seconds="${1:-60}"
  if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
    echo "run-fuzz: SECONDS: expected a positive integer, got '$seconds'" >&2
    exit 2
  fi
  build="${GAZE_SANITIZE_BUILD:-build-sanitize}"
  work="$build/fuzz"
  # One run at a time per tree (the CTest test and a campaign by hand share it).
  mkdir -p "$build"
  exec 9>"$build/.run-fuzz.lock"
  if ! flock -n 9; then
    echo "run-fuzz: waiting for the other run-fuzz.sh on $build"
    flock 9
  fi

  # 1. The sanitizer tree: low priority, two jobs (other builds share the machine).
  t_build=$(date +%s)
  if [ ! -f "$build/CMakeCache.txt" ]; then
    generator=()
    command -v ninja >/dev/null && generator=(-G Ninja)
    cmake -S . -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
      -DGAZE_SANITIZE=ON -DGAZE_FUZZ=ON -DGAZE_BUILD_TESTS=OFF >/dev/null
  fi
  nice -n 19 cmake --build "$build" -j 2 --target vision_wire_fuzz vision_wire_seeds vision_flood_test vision_gateway
  echo "run-fuzz: sanitizer tree $build up to date ($(( $(date +%s) - t_build )) s)"

  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=0:print_summary=1}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1:print_summary=1}"
  findings=()

  # 2. The fuzzer: seeds regenerated every run, the working corpus kept.
  mkdir -p "$work/corpus" "$work/artifacts"
  rm -rf "$work/seeds" && mkdir -p "$work/seeds"
  "$build/bin/vision_wire_seeds" "$work/seeds"
  corpus_before=$(find "$work/corpus" -type f | wc -l)
  artifacts_before=$(find "$work/artifacts" -type f | wc -l)
  echo "run-fuzz: fuzzing parse_observation for $seconds s (working corpus: $corpus_before inputs)"
  set +e
  "$build/bin/vision_wire_fuzz" -max_total_time="$seconds" -max_len=1024 -use_value_profile=1 -timeout=10 \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/" "$work/corpus" "$work/seeds" >"$work/fuzz.log" 2>&1
  fuzz_rc=$?
  set -e
  corpus_after=$(find "$work/corpus" -type f | wc -l)
  artifacts_after=$(find "$work/artifacts" -type f | wc -l)
  fuzz_stat() { sed -n "s/^stat::$1: *//p" "$work/fuzz.log" | tail -1; }
  last_line=$(grep -E '^#[0-9]+' "$work/fuzz.log" | tail -1 || true)
  echo "run-fuzz: fuzzer exit $fuzz_rc; $(fuzz_stat number_of_executed_units) executions, $(fuzz_stat average_exec_per_sec) exec/s," \
    "$(fuzz_stat new_units_added) new units, peak RSS $(fuzz_stat peak_rss_mb) MB"
  echo "run-fuzz: working corpus $corpus_before -> $corpus_after inputs; last status: $last_line"
  if [ "$fuzz_rc" -ne 0 ] || [ "$artifacts_after" -ne "$artifacts_before" ]; then
    grep -E 'INVARIANT VIOLATED|ERROR: |runtime error|SUMMARY' "$work/fuzz.log" | head -20 >&2 || true
    echo "run-fuzz: FINDING: see $work/fuzz.log and $work/artifacts/ (reproduce: $build/bin/vision_wire_fuzz <artifact>)" >&2
    findings+=("fuzzer")
  else
    # Minimise the working corpus (libFuzzer only adds files): the inputs that
    # keep every feature seen, so that its size means something from run to run.
    rm -rf "$work/corpus.min" && mkdir -p "$work/corpus.min"
    if "$build/bin/vision_wire_fuzz" -merge=1 -max_len=1024 -use_value_profile=1 "$work/corpus.min" "$work/corpus" \
      >"$work/merge.log" 2>&1; then
      rm -rf "$work/corpus" && mv "$work/corpus.min" "$work/corpus"
      corpus_after=$(find "$work/corpus" -type f | wc -l)
      echo "run-fuzz: working corpus minimised to $corpus_after inputs"
    else
      echo "run-fuzz: corpus merge failed (see $work/merge.log); corpus kept as it is" >&2
    fi
  fi

  # 3. The flood of the sanitized gateway.
  echo "run-fuzz: flooding the sanitized vision_gateway over UDP on 127.0.0.1"
  set +e
  "$build/bin/vision_flood_test" --gtest_color=no >"$work/flood.log" 2>&1
  flood_rc=$?
  set -e
  grep -E '^flood: ' "$work/flood.log" || true
  if [ "$flood_rc" -ne 0 ]; then
    grep -E 'Failure|Expected|expected|Which is|ERROR: |runtime error|SUMMARY' "$work/flood.log" | head -30 >&2 || true
    echo "run-fuzz: FINDING: flood test exit $flood_rc, see $work/flood.log and $build/test-output/vision_flood_test/gateway.log" >&2
    findings+=("flood")
  fi

  # One line per run: the corpus and coverage growth across campaigns.
  result="OK"
  if [ ${#findings[@]} -gt 0 ]; then result="FAILED(${findings[*]})"; fi
  echo "$(date -u +%FT%TZ) seconds $seconds executions $(fuzz_stat number_of_executed_units) exec/s $(fuzz_stat average_exec_per_sec)" \
    "corpus $corpus_before->$corpus_after $(echo "$last_line" | grep -oE 'cov: [0-9]+ ft: [0-9]+') $result" >>"$work/history.txt"
  if [ ${#findings[@]} -gt 0 ]; then
    echo "run-fuzz: FAILED (${findings[*]})" >&2
    exit 1
  fi
  echo "run-fuzz: OK (no finding; history of runs in $work/history.txt)"
}

main "$@"
