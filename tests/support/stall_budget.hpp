#pragma once
// The stall budget of a timing test (issue 10, docs/MUTATIONS.md): a bound
// may be widened only by a stall measured on the path that matters, once (by
// the largest stall, never a sum), and up to a cap. A try whose stall exceeds
// the cap, or that had more than one stall above the margin, is INCONCLUSIVE:
// it never passes; it is recorded in ${GAZE_BINARY_DIR}/test-output/
// inconclusive.txt and retried, a bounded number of times; when every try is
// inconclusive the test fails.
#include "stall_probe.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace gaze::testing {

#ifndef GAZE_BINARY_DIR
#error "GAZE_BINARY_DIR must be defined"
#endif

/// One try judged against its budget.
struct StallVerdict {
  bool conclusive = true;
  double stall_ms = 0;  ///< the largest stall measured on the path
  double widen_ms = 0;  ///< 0 for a quiet try; else the stall (<= cap): the one widening allowed
  bool widened() const { return widen_ms > 0; }
};

class StallBudget {
 public:
  /// margin_ms: a stall up to this leaves the bound as it is; cap_ms: the
  /// largest stall a bound may be widened by; max_tries: tries in all;
  /// record_file: where inconclusive tries are appended.
  StallBudget(double margin_ms, double cap_ms, int max_tries = 3, std::string record_file = inconclusive_file())
      : margin_ms_(margin_ms), cap_ms_(cap_ms), max_tries_(max_tries), file_(std::move(record_file)) {}

  /// Judges one try by the largest stall measured on the path that matters
  /// and the number of stalls above the margin. Prints the verdict; an
  /// inconclusive one is appended to test-output/inconclusive.txt.
  StallVerdict judge(double stall_ms, long stalls_above_margin) {
    ++tries_;
    StallVerdict v;
    v.stall_ms = stall_ms;
    if (stall_ms <= margin_ms_) {
      std::printf("stall budget: try %d/%d quiet (largest stall %.1f ms <= margin %.1f ms): tight bounds\n", tries_, max_tries_,
                  stall_ms, margin_ms_);
    } else if (stall_ms <= cap_ms_ && stalls_above_margin <= 1) {
      v.widen_ms = stall_ms;
      std::printf("stall budget: try %d/%d widened once by the stall of %.1f ms (cap %.1f ms)\n", tries_, max_tries_, stall_ms,
                  cap_ms_);
    } else {
      v.conclusive = false;
      char why[160];
      if (stall_ms > cap_ms_) {
        std::snprintf(why, sizeof why, "stall %.1f ms > cap %.1f ms", stall_ms, cap_ms_);
      } else {
        std::snprintf(why, sizeof why, "%ld stalls above the margin %.1f ms (largest %.1f ms, cap %.1f ms): one may be excused",
                      stalls_above_margin, margin_ms_, stall_ms, cap_ms_);
      }
      record(why);
      stalls_.push_back(stall_ms);
    }
    std::fflush(stdout);
    return v;
  }
  StallVerdict judge(const StallProbe& probe) { return judge(probe.max_ms(), probe.stalls()); }

  /// After an inconclusive try: true while another try is allowed; false,
  /// with a test failure, once every try was inconclusive.
  bool retry() {
    if (tries_ < max_tries_) return true;
    std::string all;
    for (double s : stalls_) all += (all.empty() ? "" : ", ") + std::to_string(s);
    ADD_FAILURE() << "all " << max_tries_ << " tries inconclusive (largest stalls " << all << " ms; margin " << margin_ms_
                  << " ms, cap " << cap_ms_ << " ms): not judged, so not passed";
    return false;
  }
  /// Where a judgement pools several independent runs (each its own system
  /// on fresh namespaces or processes, so a quiet run's result stands): the
  /// index of the run to repeat after an inconclusive try, the one whose
  /// stalls are the worse (a stall above the cap first, then the larger
  /// count, then the larger stall). `runs`: (largest stall ms, stalls above
  /// the margin) of each run.
  size_t spoiled(const std::vector<std::pair<double, long>>& runs) const {
    size_t w = 0;
    for (size_t k = 1; k < runs.size(); ++k) {
      const auto& x = runs[k];
      const auto& y = runs[w];
      const bool x_over = x.first > cap_ms_, y_over = y.first > cap_ms_;
      if (x_over != y_over ? x_over : x.second != y.second ? x.second > y.second : x.first > y.first) w = k;
    }
    return w;
  }
  int tries() const { return tries_; }
  double margin_ms() const { return margin_ms_; }
  double cap_ms() const { return cap_ms_; }

  static std::string inconclusive_file() { return std::string(GAZE_BINARY_DIR) + "/test-output/inconclusive.txt"; }

 private:
  void record(const char* why) const {
    const ::testing::TestInfo* t = ::testing::UnitTest::GetInstance()->current_test_info();
    const std::string name = t ? std::string(t->test_suite_name()) + "." + t->name() : "?";
    char line[400];
    std::snprintf(line, sizeof line, "%s try %d/%d INCONCLUSIVE: %s", name.c_str(), tries_, max_tries_, why);
    std::printf("%s\n", line);
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(file_).parent_path(), ec);
    if (FILE* f = std::fopen(file_.c_str(), "a")) {
      std::fprintf(f, "%s\n", line);
      std::fclose(f);
    }
  }

  double margin_ms_, cap_ms_;
  int max_tries_;
  std::string file_;
  int tries_ = 0;
  std::vector<double> stalls_;
};

}  // namespace gaze::testing
