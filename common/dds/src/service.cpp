#include "gaze/dds/service.hpp"

#include "gaze/dds/dds.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <sched.h>
#include <sys/mman.h>

namespace gaze::service {

void setup_logging(const std::string& service, const std::string& level) {
  auto logger = spdlog::stderr_color_mt(service);
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%H:%M:%S.%e] [%n] [%^%l%$] %v");
  spdlog::set_level(spdlog::level::from_str(level));
  spdlog::flush_on(spdlog::level::info);
}

GazeConfig load_or_exit(const std::string& path) {
  try {
    GazeConfig c = load_config(path);
    dds::require_cyclone_config(c.services.dds.require_config_uri);
    return c;
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    std::exit(2);
  }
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
