#!/usr/bin/env bash
# The fuzz campaign of the vision side's image-decoding path (docs/FUZZING.md
# "Image decoding"): cv::imdecode -> StereoDetector (tests/fuzz/
# image_decode_fuzz.cpp). Builds only its two targets in the sanitizer tree
# (clang-14, ASan + UBSan, build-sanitize/ as scripts/run-fuzz.sh; -j 1, the
# machine is shared), runs the regression test under the sanitizers, writes
# the seeds, fuzzes for SECONDS and minimises the working corpus. Exits
# non-zero on any finding.
#
#   scripts/run-fuzz-image.sh [SECONDS=60]
#
# OPENCV_IO_MAX_IMAGE_PIXELS=67108864 (64 Mpx) for the campaign: OpenCV's own
# bound (2^30 px) lets a 33-byte PNG header allocate 3 GB, which libFuzzer's
# malloc limit (2 GB) would report on every such input; the inputs above the
# bound are refused with cv::Exception either way (the regression test checks
# the 2^30 bound itself).
set -euo pipefail

main() {
  cd "$(dirname "$0")/.."
  seconds="${1:-60}"
  if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
    echo "run-fuzz-image: SECONDS: expected a positive integer, got '$seconds'" >&2
    exit 2
  fi
  build="${GAZE_SANITIZE_BUILD:-build-sanitize}"
  work="$build/fuzz-image"
  mkdir -p "$build"
  exec 9>"$build/.run-fuzz-image.lock"
  flock 9
  if [ ! -f "$build/CMakeCache.txt" ]; then
    generator=()
    command -v ninja >/dev/null && generator=(-G Ninja)
    cmake -S . -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
      -DGAZE_SANITIZE=ON -DGAZE_FUZZ=ON -DGAZE_BUILD_TESTS=OFF >/dev/null
  fi
  nice -n 19 cmake --build "$build" -j 1 --target image_decode_fuzz image_decode_seeds

  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=0:print_summary=1}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1:print_summary=1}"
  mkdir -p "$work/corpus" "$work/artifacts"
  rm -rf "$work/seeds" && mkdir -p "$work/seeds"
  # The regression test, sanitized (OpenCV's default bound).
  if ! "$build/bin/image_decode_seeds" --gtest_color=no >"$work/seeds_test.log" 2>&1; then
    grep -E 'Failure|ERROR: |runtime error|SUMMARY' "$work/seeds_test.log" | head -20 >&2 || true
    echo "run-fuzz-image: FINDING: the sanitized regression test failed, see $work/seeds_test.log" >&2
    exit 1
  fi
  grep -E '^image decode: ' "$work/seeds_test.log" || true
  "$build/bin/image_decode_seeds" --write-seeds "$work/seeds"
  export OPENCV_IO_MAX_IMAGE_PIXELS="${OPENCV_IO_MAX_IMAGE_PIXELS:-67108864}"
  corpus_before=$(find "$work/corpus" -type f | wc -l)
  artifacts_before=$(find "$work/artifacts" -type f | wc -l)
  echo "run-fuzz-image: fuzzing cv::imdecode -> StereoDetector for $seconds s (working corpus: $corpus_before inputs)"
  set +e
  nice -n 10 "$build/bin/image_decode_fuzz" -max_total_time="$seconds" -max_len=16384 -timeout=20 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/" "$work/corpus" "$work/seeds" >"$work/fuzz.log" 2>&1
  fuzz_rc=$?
  set -e
  fuzz_stat() { sed -n "s/^stat::$1: *//p" "$work/fuzz.log" | tail -1; }
  last_line=$(grep -E '^#[0-9]+' "$work/fuzz.log" | tail -1 || true)
  artifacts_after=$(find "$work/artifacts" -type f | wc -l)
  echo "run-fuzz-image: fuzzer exit $fuzz_rc; $(fuzz_stat number_of_executed_units) executions," \
    "$(fuzz_stat average_exec_per_sec) exec/s, $(fuzz_stat new_units_added) new units, peak RSS $(fuzz_stat peak_rss_mb) MB"
  echo "run-fuzz-image: last status: $last_line"
  result="OK"
  if [ "$fuzz_rc" -ne 0 ] || [ "$artifacts_after" -ne "$artifacts_before" ]; then
    grep -E 'INVARIANT VIOLATED|ERROR: |runtime error|SUMMARY' "$work/fuzz.log" | head -20 >&2 || true
    echo "run-fuzz-image: FINDING: see $work/fuzz.log and $work/artifacts/" >&2
    result="FAILED"
  else
    rm -rf "$work/corpus.min" && mkdir -p "$work/corpus.min"
    if "$build/bin/image_decode_fuzz" -merge=1 -max_len=16384 "$work/corpus.min" "$work/corpus" >"$work/merge.log" 2>&1; then
      rm -rf "$work/corpus" && mv "$work/corpus.min" "$work/corpus"
    fi
    echo "run-fuzz-image: working corpus $corpus_before -> $(find "$work/corpus" -type f | wc -l) inputs (minimised)"
  fi
  echo "$(date -u +%FT%TZ) seconds $seconds executions $(fuzz_stat number_of_executed_units) exec/s $(fuzz_stat average_exec_per_sec)" \
    "$(echo "$last_line" | grep -oE 'cov: [0-9]+ ft: [0-9]+') $result" >>"$work/history.txt"
  [ "$result" = "OK" ] || exit 1
  echo "run-fuzz-image: OK"
}

main "$@"
