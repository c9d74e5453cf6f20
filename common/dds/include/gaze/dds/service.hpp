#pragma once
/// What every service's main() shares: logging set-up, the real-time set-up
/// (SCHED_FIFO, mlockall) with its outcome logged, a periodic loop on
/// absolute-time sleeps, and the start-up sequence (config, Cyclone config check).
#include "gaze/config.hpp"

#include <cstdint>
#include <ctime>
#include <string>

namespace gaze::service {

/// spdlog default logger named after the service: "[time] [service] [level] text".
/// level: trace|debug|info|warn|error.
void setup_logging(const std::string& service, const std::string& level);

/// Loads the configuration and checks CYCLONEDDS_URI. On error logs it and
/// exits with status 2 (a clear message naming the file and key).
GazeConfig load_or_exit(const std::string& path);

/// Tries SCHED_FIFO at `priority` (0: skip) and mlockall; returns a sentence
/// for the log ("SCHED_FIFO 80, memory locked" or why not).
std::string try_realtime(int priority, bool lock_memory);

/// CLOCK_MONOTONIC in nanoseconds (loop timing, never on the wire).
int64_t monotonic_ns();

/// A periodic loop on clock_nanosleep(TIMER_ABSTIME): no drift, and a late
/// cycle does not shift the following ones (missed ticks are skipped and counted).
class PeriodicTimer {
 public:
  explicit PeriodicTimer(double period_s);
  /// Sleeps until the next tick; returns its scheduled time [monotonic ns].
  int64_t wait();
  /// Lateness of the last wake-up vs. its tick [ns].
  int64_t last_lateness_ns() const { return lateness_ns_; }
  uint64_t skipped_ticks() const { return skipped_; }
  int64_t max_lateness_ns() const { return max_lateness_ns_; }
  int64_t period_ns() const { return period_ns_; }

 private:
  int64_t period_ns_;
  int64_t next_ns_;
  int64_t lateness_ns_ = 0;
  int64_t max_lateness_ns_ = 0;
  uint64_t skipped_ = 0;
};

}  // namespace gaze::service
