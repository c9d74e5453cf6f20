#pragma once
// A probe of this machine's scheduling stalls for the multi-process tests.
#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <thread>

namespace gaze::testing {

/// Measures this machine's scheduling stalls while the system runs: a
/// SCHED_FIFO thread (when allowed) wakes every 5 ms and records how late.
/// A stall longer than a deadline's margin makes DDS deadlines and
/// liveliness fire rightly and degrades tracking; the test then says so.
class StallProbe {
 public:
  explicit StallProbe(double threshold_s) : threshold_ns_(static_cast<int64_t>(threshold_s * 1e9)) {
    thread_ = std::thread([this] {
      sched_param sp{};
      sp.sched_priority = 70;
      pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
      timespec t{};
      clock_gettime(CLOCK_MONOTONIC, &t);
      while (run_) {
        t.tv_nsec += 5000000;
        while (t.tv_nsec >= 1000000000) {
          t.tv_nsec -= 1000000000;
          ++t.tv_sec;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr);
        timespec n{};
        clock_gettime(CLOCK_MONOTONIC, &n);
        const int64_t late = (n.tv_sec - t.tv_sec) * 1000000000LL + (n.tv_nsec - t.tv_nsec);
        max_ns_ = std::max(max_ns_.load(), late);
        if (late > threshold_ns_) ++stalls_;
        if (late > 5000000) t = n;  // resynchronise after a stall
      }
    });
  }
  ~StallProbe() { stop(); }
  void stop() {
    run_ = false;
    if (thread_.joinable()) thread_.join();
  }
  long stalls() const { return stalls_; }
  /// Starts a new window: stalls() and max_ms() count from now.
  void reset() {
    stalls_ = 0;
    max_ns_ = 0;
  }
  double max_ms() const { return static_cast<double>(max_ns_) * 1e-6; }

 private:
  int64_t threshold_ns_;
  std::atomic<bool> run_{true};
  std::atomic<long> stalls_{0};
  std::atomic<int64_t> max_ns_{0};
  std::thread thread_;
};

}  // namespace gaze::testing
