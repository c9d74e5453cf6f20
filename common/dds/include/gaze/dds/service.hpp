#pragma once
/// What every service's main() shares: logging set-up, the real-time set-up
/// (SCHED_FIFO, mlockall) with its outcome logged, a periodic loop on
/// absolute-time sleeps, and the start-up sequence (config, Cyclone config check).
#include "gaze/log_sink.hpp"
#include "gaze/config.hpp"

#include <cstdint>
#include <ctime>
#include <string>

namespace CLI {
class App;
}

namespace gaze::service {

/// spdlog default logger named after the service: "[time] [service] [level] text".
/// level: trace|debug|info|warn|error.
void setup_logging(const std::string& service, const std::string& level);
/// The core's log lines (gaze::LogSink) to the service's spdlog logger.
class SpdlogSink final : public gaze::LogSink {
 public:
  void write(gaze::LogLevel level, const char* line) override;
};

/// Loads the configuration (with the head model variant `model`, see
/// effective_model) and checks CYCLONEDDS_URI. On error logs it and exits
/// with status 2 (a clear message naming the file and key).
GazeConfig load_or_exit(const std::string& path, const std::string& model = "");

/// The head model variant a service runs: `option` (--model) when given,
/// else $GAZE_MODEL, else "" (the configuration's model section as written).
/// Every service of one head must run the same one (deploy/launch.sh --model).
std::string effective_model(const std::string& option);

/// Registers --model on a CLI11 app.
void add_model_option(CLI::App& app, std::string& model);

/// The options every periodic service shares (--config, --log-level,
/// --duration, --sched-fifo-priority, --no-realtime).
struct LoopOptions {
  std::string config_path;      ///< default: config/gaze.yaml of the source tree
  std::string log_level = "info";
  double duration_s = 0.0;      ///< 0: until SIGINT/SIGTERM
  int sched_fifo_priority = -1; ///< -1: from the configuration
  bool no_realtime = false;
  std::string model;            ///< --model: see effective_model
};
/// Registers those options on a CLI11 app (declared in <CLI/CLI.hpp>).
void add_loop_options(CLI::App& app, LoopOptions& o);
/// Registers --skip-start-check (the start-up check of gaze/dds/start_check.hpp
/// skipped: only for the test of the runtime INTRUSION path).
void add_start_check_option(CLI::App& app, bool& skip);
/// SCHED_FIFO/mlockall as the options and the configuration say; returns the sentence to log.
std::string apply_realtime(const LoopOptions& o, int configured_priority, bool lock_memory);

/// Tries SCHED_FIFO at `priority` (0: skip) and mlockall; returns a sentence
/// for the log ("SCHED_FIFO 80, memory locked" or why not).
std::string try_realtime(int priority, bool lock_memory);

/// CLOCK_MONOTONIC in nanoseconds (loop timing, never on the wire).
int64_t monotonic_ns();

/// A periodic loop on clock_nanosleep(TIMER_ABSTIME): no drift, and a late
/// cycle does not shift the following ones (missed ticks are skipped and counted).
/// Fixed log-spaced histogram of durations (1 us .. 10 s, 2 % bins), for a
/// loop's wake-up lateness: no allocation, percentiles within 2 %.
class LatencyHistogram {
 public:
  void add(int64_t ns);
  uint64_t count() const { return count_; }
  double percentile_us(double p) const;  ///< p in [0, 1]
  double max_us() const { return static_cast<double>(max_ns_) * 1e-3; }
  uint64_t above(int64_t ns) const;      ///< samples longer than ns (bin resolution)

 private:
  static constexpr int kBins = 820;  // 1.02^820 ~ 1e7 (us)
  uint64_t bins_[kBins] = {};
  uint64_t count_ = 0;
  int64_t max_ns_ = 0;
};

/// One line per interval (gaze/log_sink.hpp: the core uses it too).
using LogLimiter = gaze::LogLimiter;

/// A wake-up from another thread (a DDS listener) for a loop that sleeps on
/// absolute times: post() from any thread (async-signal-safe); the loop's
/// wait_until() returns true as soon as a post came (each post is one
/// wake-up), false at the deadline. clear() forgets the posts so far.
class Wakeup {
 public:
  Wakeup();
  ~Wakeup();
  Wakeup(const Wakeup&) = delete;
  Wakeup& operator=(const Wakeup&) = delete;
  void post();
  /// Sleeps until a post or the deadline [monotonic ns].
  bool wait_until(int64_t deadline_mono_ns);
  void clear();

 private:
  alignas(64) unsigned char sem_[64];  // a sem_t (kept out of this header)
};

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
  /// Moves the next tick (and every later one) by d [ns] (negative: earlier):
  /// a phase adjustment, not a change of the period.
  void shift_next_ns(int64_t d) { next_ns_ += d; }
  /// The next tick's scheduled time [monotonic ns].
  int64_t next_tick_ns() const { return next_ns_; }

 private:
  int64_t period_ns_;
  int64_t next_ns_;
  int64_t lateness_ns_ = 0;
  int64_t max_lateness_ns_ = 0;
  uint64_t skipped_ = 0;
};

}  // namespace gaze::service
