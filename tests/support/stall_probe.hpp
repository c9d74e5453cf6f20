#pragma once
// A probe of this machine's scheduling stalls for the multi-process tests.
#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <thread>
#include <utility>

namespace gaze::testing {

/// Measures this machine's scheduling stalls while the system runs: a thread
/// at SCHED_FIFO 99 wakes every 5 ms and records how late. It outranks every
/// product thread (controller FIFO 80, servo gateway 90, and the Cyclone
/// threads that inherit those), so a late wake-up is the machine not running
/// this thread at all (a VM freeze), never the product starving itself.
/// Without the privilege it runs at normal priority and says so: then the
/// product's own load also reads as a stall.
class StallProbe {
 public:
  static constexpr int kPriority = 99;

  explicit StallProbe(double threshold_s) : threshold_ns_(static_cast<int64_t>(threshold_s * 1e9)) {
    thread_ = std::thread([this] {
      sched_param sp{};
      sp.sched_priority = kPriority;
      const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
      fifo_error_ = rc;
      fifo_ = rc == 0 ? 1 : -1;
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
        if (late > threshold_ns_) {
          ++stalls_;
          const size_t k = n_events_.load();
          if (k < kMaxEvents) {
            timespec rt{};
            clock_gettime(CLOCK_REALTIME, &rt);
            events_[k] = {static_cast<int64_t>(rt.tv_sec) * 1000000000LL + rt.tv_nsec, late};
            n_events_.store(k + 1);
          }
        }
        if (late > 5000000) t = n;  // resynchronise after a stall
      }
    });
    while (fifo_.load() == 0) std::this_thread::yield();
    if (fifo()) {
      std::printf("stall probe: SCHED_FIFO %d (above every product thread), stalls > %.1f ms counted\n", kPriority,
                  static_cast<double>(threshold_ns_) * 1e-6);
    } else {
      std::printf("stall probe: NOT SCHED_FIFO %d (%s): it runs at normal priority, so the product's own load "
                  "also reads as a machine stall\n",
                  kPriority, std::strerror(fifo_error_));
    }
    std::fflush(stdout);
  }
  ~StallProbe() { stop(); }
  void stop() {
    run_ = false;
    if (thread_.joinable()) thread_.join();
  }
  /// Late wake-ups above the threshold since the start or the last reset().
  long stalls() const { return stalls_; }
  /// Starts a new window: stalls() and max_ms() count from now.
  void reset() {
    stalls_ = 0;
    max_ns_ = 0;
  }
  /// The latest wake-up since the start or the last reset() [ms].
  double max_ms() const { return static_cast<double>(max_ns_) * 1e-6; }
  /// The largest stall above the threshold that ended in [t0_ns, t1_ns)
  /// (CLOCK_REALTIME, the stamps of the recordings) and how many there were
  /// (0 and 0 when none; not cleared by reset()).
  std::pair<double, long> in_window(int64_t t0_ns, int64_t t1_ns) const {
    std::pair<double, long> r{0.0, 0};
    const size_t n = n_events_.load();
    for (size_t i = 0; i < n; ++i) {
      if (events_[i].end_rt_ns < t0_ns || events_[i].end_rt_ns >= t1_ns) continue;
      r.first = std::max(r.first, static_cast<double>(events_[i].late_ns) * 1e-6);
      ++r.second;
    }
    return r;
  }
  double threshold_ms() const { return static_cast<double>(threshold_ns_) * 1e-6; }
  /// True when the probe runs at SCHED_FIFO 99.
  bool fifo() const { return fifo_.load() == 1; }

 private:
  struct Event {
    int64_t end_rt_ns, late_ns;
  };
  static constexpr size_t kMaxEvents = 4096;
  int64_t threshold_ns_;
  Event events_[kMaxEvents] = {};
  std::atomic<size_t> n_events_{0};  // events_[0, n) written before n is stored
  std::atomic<bool> run_{true};
  std::atomic<long> stalls_{0};
  std::atomic<int64_t> max_ns_{0};
  std::atomic<int> fifo_{0};  // 0 starting, 1 SCHED_FIFO, -1 not
  int fifo_error_ = 0;        // written before fifo_ is set
  std::thread thread_;
};

}  // namespace gaze::testing
