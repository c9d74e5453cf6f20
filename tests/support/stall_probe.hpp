#pragma once
// A probe of this machine's scheduling stalls for the multi-process tests.
#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cerrno>
#include <cstring>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace gaze::testing {

/// Measures this machine's scheduling stalls while the system runs: one
/// thread per CPU, pinned to it, at SCHED_FIFO 99, wakes every 5 ms and
/// records how late. It outranks every product thread (controller FIFO 80,
/// servo gateway 90, and the Cyclone threads that inherit those), so a late
/// wake-up is the machine not running that CPU at all (a VM freeze of one
/// vCPU or of all), never the product starving itself. One unpinned thread
/// missed the freeze of one vCPU: it ran on the other while the servo
/// gateway and the controller on the frozen one were held 24-28 ms
/// (System.PaperTrajectoryEndToEnd, a "quiet" run with 2 unexplained
/// deadline misses). Without the privilege it runs at normal priority and
/// says so: then the product's own load also reads as a stall.
class StallProbe {
 public:
  static constexpr int kPriority = 99;

  explicit StallProbe(double threshold_s) : threshold_ns_(static_cast<int64_t>(threshold_s * 1e9)) {
    cpu_set_t online;
    CPU_ZERO(&online);
    if (sched_getaffinity(0, sizeof online, &online) != 0 || CPU_COUNT(&online) == 0) CPU_SET(0, &online);
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
      if (CPU_ISSET(cpu, &online)) cpus_.push_back(cpu);
    }
    for (int cpu : cpus_) threads_.emplace_back([this, cpu] { probe(cpu); });
    while (started_.load() < static_cast<int>(cpus_.size())) std::this_thread::yield();
    if (fifo()) {
      std::printf("stall probe: SCHED_FIFO %d on each of %zu CPUs (above every product thread), stalls > %.1f ms counted\n",
                  kPriority, cpus_.size(), static_cast<double>(threshold_ns_) * 1e-6);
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
    for (std::thread& t : threads_) {
      if (t.joinable()) t.join();
    }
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
    std::lock_guard<std::mutex> lock(events_mutex_);
    for (size_t i = 0; i < n_events_; ++i) {
      if (events_[i].end_rt_ns < t0_ns || events_[i].end_rt_ns >= t1_ns) continue;
      r.first = std::max(r.first, static_cast<double>(events_[i].late_ns) * 1e-6);
      ++r.second;
    }
    return r;
  }
  /// The stalls above the threshold from the from-th on, as (end CLOCK_REALTIME [ns], late [ns]) (not cleared by reset()).
  std::vector<std::pair<int64_t, int64_t>> events_since(size_t from) const {
    std::vector<std::pair<int64_t, int64_t>> out;
    std::lock_guard<std::mutex> lock(events_mutex_);
    for (size_t i = from; i < n_events_; ++i) out.emplace_back(events_[i].end_rt_ns, events_[i].late_ns);
    return out;
  }
  double threshold_ms() const { return static_cast<double>(threshold_ns_) * 1e-6; }
  /// True when every probe thread runs at SCHED_FIFO 99 (pinned to its CPU).
  bool fifo() const { return fifo_.load() == 1; }

 private:
  void probe(int cpu) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    const bool pinned = pthread_setaffinity_np(pthread_self(), sizeof one, &one) == 0;
    sched_param sp{};
    sp.sched_priority = kPriority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    {
      std::lock_guard<std::mutex> lock(events_mutex_);
      if (rc != 0 || !pinned) {
        fifo_error_ = rc != 0 ? rc : EINVAL;
        fifo_ = -1;
      } else if (fifo_.load() == 0) {
        fifo_ = 1;
      }
    }
    ++started_;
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
      int64_t seen = max_ns_.load();
      while (late > seen && !max_ns_.compare_exchange_weak(seen, late)) {
      }
      if (late > threshold_ns_) {
        ++stalls_;
        timespec rt{};
        clock_gettime(CLOCK_REALTIME, &rt);
        std::lock_guard<std::mutex> lock(events_mutex_);
        if (n_events_ < kMaxEvents) events_[n_events_++] = {static_cast<int64_t>(rt.tv_sec) * 1000000000LL + rt.tv_nsec, late};
      }
      if (late > 5000000) t = n;  // resynchronise after a stall
    }
  }

  struct Event {
    int64_t end_rt_ns, late_ns;
  };
  static constexpr size_t kMaxEvents = 4096;
  int64_t threshold_ns_;
  mutable std::mutex events_mutex_;
  Event events_[kMaxEvents] = {};
  size_t n_events_ = 0;  // guarded by events_mutex_
  std::atomic<bool> run_{true};
  std::atomic<long> stalls_{0};
  std::atomic<int64_t> max_ns_{0};
  std::atomic<int> fifo_{0};  // 0 starting, 1 SCHED_FIFO (every thread), -1 not
  std::atomic<int> started_{0};
  int fifo_error_ = 0;        // written under events_mutex_ before started_ counts the thread
  std::vector<int> cpus_;
  std::vector<std::thread> threads_;
};

}  // namespace gaze::testing
