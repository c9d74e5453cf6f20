#include "gaze/dds/service.hpp"

#include "gaze/dds/dds.hpp"
#include "gaze/dds/net_security.hpp"

#include <CLI/CLI.hpp>

#include <spdlog/async.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sched.h>
#include <semaphore.h>
#include <sys/mman.h>

namespace gaze::service {

void setup_logging(const std::string& service, const std::string& level) {
  // Asynchronous: the 1 kHz and 30 ms loops (SCHED_FIFO) and Cyclone's
  // listener threads (which inherit it) only queue a line; one SCHED_OTHER
  // thread, created here before the real-time set-up, writes it. A full
  // queue drops the oldest line instead of blocking a real-time thread.
  spdlog::init_thread_pool(4096, 1);
  auto sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  auto logger = std::make_shared<spdlog::async_logger>(service, sink, spdlog::thread_pool(),
                                                       spdlog::async_overflow_policy::overrun_oldest);
  spdlog::register_logger(logger);
  spdlog::set_default_logger(logger);
  static bool registered = false;
  if (!registered) {
    registered = true;
    std::atexit([] { spdlog::shutdown(); });  // drains the queue before the process ends
  }
  spdlog::set_pattern("[%H:%M:%S.%e] [%n] [%^%l%$] %v");
  spdlog::set_level(spdlog::level::from_str(level));
  spdlog::flush_on(spdlog::level::info);
}

void SpdlogSink::write(gaze::LogLevel level, const char* line) {
  switch (level) {
    case gaze::LogLevel::kDebug: spdlog::debug("{}", line); break;
    case gaze::LogLevel::kInfo: spdlog::info("{}", line); break;
    case gaze::LogLevel::kWarn: spdlog::warn("{}", line); break;
    case gaze::LogLevel::kError: spdlog::error("{}", line); break;
  }
}

std::string effective_model(const std::string& option) {
  if (!option.empty()) return option;
  const char* env = std::getenv("GAZE_MODEL");
  return env ? env : "";
}

void add_model_option(CLI::App& app, std::string& model) {
  app.add_option("--model", model,
                 "head model variant: models.NAME of the configuration (6dof, 7dof in config/gaze.yaml; 7dof: both "
                 "eyes with vergence); default $GAZE_MODEL, else the configuration's model section as written. Every "
                 "service of one head runs the same one");
}

GazeConfig load_or_exit(const std::string& path, const std::string& model) {
  try {
    GazeConfig c = load_config(path, effective_model(model));
    dds::require_cyclone_config(c.services.dds);
    c.robot_id = dds::effective_robot_id(c.robot_id);  // a bad GAZE_ROBOT_ID is a configuration error (status 2)
    return c;
  } catch (const dds::CertificateError& e) {
    spdlog::critical("{}", e.what());
    spdlog::shutdown();
    std::exit(dds::kExitCertificateNotValid);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    spdlog::shutdown();
    std::exit(2);
  }
}

void add_loop_options(CLI::App& app, LoopOptions& o) {
  app.add_option("--config", o.config_path, "configuration file (YAML)")->capture_default_str();
  add_model_option(app, o.model);
  app.add_option("--sched-fifo-priority", o.sched_fifo_priority,
                 "SCHED_FIFO priority, 0 = SCHED_OTHER (default: from the configuration)")
      ->check(CLI::Range(0, 99));
  app.add_flag("--no-realtime", o.no_realtime, "neither SCHED_FIFO nor mlockall");
  app.add_option("--duration", o.duration_s, "stop after this many seconds (0: run until SIGINT/SIGTERM)")
      ->check(CLI::Range(0.0, 1e7));
  app.add_option("--log-level", o.log_level, "trace|debug|info|warn|error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}))
      ->capture_default_str();
}

void add_start_check_option(CLI::App& app, bool& skip) {
  app.add_flag("--skip-start-check", skip,
               "do not look for a live writer of this service's role for this robot id before writing (exit status 5 "
               "when there is one): for the test of the runtime INTRUSION detection only (docs/FAULTS.md)");
}

std::string apply_realtime(const LoopOptions& o, int configured_priority, bool lock_memory) {
  if (o.no_realtime) return "SCHED_OTHER, memory not locked (--no-realtime)";
  return try_realtime(o.sched_fifo_priority >= 0 ? o.sched_fifo_priority : configured_priority, lock_memory);
}

std::string try_realtime(int priority, bool lock_memory) {
  std::string out;
  if (priority > 0) {
    sched_param sp{};
    sp.sched_priority = priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
      out = "SCHED_FIFO priority " + std::to_string(priority);
    } else {
      out = std::string("SCHED_FIFO refused (") + std::strerror(errno) + "), running SCHED_OTHER";
    }
  } else {
    out = "SCHED_OTHER (sched_fifo_priority 0)";
  }
  if (lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      out += ", memory locked";
    } else {
      out += std::string(", mlockall refused (") + std::strerror(errno) + ")";
    }
  }
  return out;
}

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

namespace {
int bin_of(int64_t ns) {
  const double us = static_cast<double>(ns) * 1e-3;
  if (us <= 1.0) return 0;
  const int b = static_cast<int>(std::log(us) / std::log(1.02)) + 1;
  return std::min(b, 819);
}
double bin_upper_us(int b) { return b == 0 ? 1.0 : std::pow(1.02, b); }
}  // namespace

void LatencyHistogram::add(int64_t ns) {
  ++bins_[bin_of(ns)];
  ++count_;
  if (ns > max_ns_) max_ns_ = ns;
}

double LatencyHistogram::percentile_us(double p) const {
  if (count_ == 0) return 0.0;
  const auto target = static_cast<uint64_t>(p * static_cast<double>(count_ - 1));
  uint64_t acc = 0;
  for (int b = 0; b < kBins; ++b) {
    acc += bins_[b];
    if (acc > target) return std::min(bin_upper_us(b), max_us());
  }
  return max_us();
}

uint64_t LatencyHistogram::above(int64_t ns) const {
  uint64_t n = 0;
  for (int b = bin_of(ns) + 1; b < kBins; ++b) n += bins_[b];
  return n;
}

static_assert(sizeof(sem_t) <= 64 && alignof(sem_t) <= 64, "Wakeup keeps a sem_t in 64 bytes");

Wakeup::Wakeup() { ::sem_init(reinterpret_cast<sem_t*>(sem_), 0, 0); }
Wakeup::~Wakeup() { ::sem_destroy(reinterpret_cast<sem_t*>(sem_)); }
void Wakeup::post() { ::sem_post(reinterpret_cast<sem_t*>(sem_)); }
bool Wakeup::wait_until(int64_t deadline_mono_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_mono_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(deadline_mono_ns % 1000000000LL);
  for (;;) {
    if (::sem_clockwait(reinterpret_cast<sem_t*>(sem_), CLOCK_MONOTONIC, &ts) == 0) return true;
    if (errno != EINTR) return false;  // ETIMEDOUT
  }
}
void Wakeup::clear() {
  while (::sem_trywait(reinterpret_cast<sem_t*>(sem_)) == 0) {
  }
}

PeriodicTimer::PeriodicTimer(double period_s)
    : period_ns_(static_cast<int64_t>(period_s * 1e9)), next_ns_(monotonic_ns() + period_ns_) {}

int64_t PeriodicTimer::wait() {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(next_ns_ / 1000000000LL);
  ts.tv_nsec = static_cast<long>(next_ns_ % 1000000000LL);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
  const int64_t tick = next_ns_;
  const int64_t now = monotonic_ns();
  lateness_ns_ = now - tick;
  if (lateness_ns_ > max_lateness_ns_) max_lateness_ns_ = lateness_ns_;
  next_ns_ += period_ns_;
  // A cycle that overran by whole periods skips those ticks instead of bursting.
  while (next_ns_ <= now) {
    next_ns_ += period_ns_;
    ++skipped_;
  }
  return tick;
}

}  // namespace gaze::service
