#include "gaze/dds/sd_notify.hpp"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <cstdlib>
#include <cstring>

namespace gaze::service {

SystemdNotifier::SystemdNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  notifying_ = socket != nullptr && socket[0] != '\0';
  if (!notifying_) return;
  uint64_t usec = 0;
  const int r = sd_watchdog_enabled(0, &usec);
  if (r < 0) {
    spdlog::warn("systemd watchdog: WATCHDOG_USEC is not valid ({}): no watchdog pings", std::strerror(-r));
  } else if (r > 0 && usec > 0) {
    watchdog_ns_ = static_cast<int64_t>(usec) * 1000;
    ping_period_ns_ = watchdog_ns_ / 2;  // sd_watchdog_enabled(3): "every half of the time"
  }
  spdlog::info("systemd: notify socket {}, watchdog {}", socket,
               watchdog_ns_ > 0 ? fmt::format("{:.3f} s (a ping every {:.3f} s while the loop runs)",
                                              static_cast<double>(watchdog_ns_) * 1e-9,
                                              static_cast<double>(ping_period_ns_) * 1e-9)
                                : std::string("off"));
}

void SystemdNotifier::ready(const std::string& status) {
  if (!notifying_) return;
  const std::string msg = "READY=1\nSTATUS=" + status;
  if (const int r = sd_notify(0, msg.c_str()); r < 0) spdlog::warn("sd_notify READY=1: {}", std::strerror(-r));
}

void SystemdNotifier::stopping(const std::string& status) {
  if (!notifying_) return;
  const std::string msg = "STOPPING=1\nSTATUS=" + status;
  if (const int r = sd_notify(0, msg.c_str()); r < 0) spdlog::warn("sd_notify STOPPING=1: {}", std::strerror(-r));
}

void SystemdNotifier::ping(int64_t now_mono_ns) {
  last_ping_ns_ = now_mono_ns;
  // A failure is not logged from the loop (it would repeat every ping); the
  // manager's watchdog then reports the service.
  (void)sd_notify(0, "WATCHDOG=1");
}

}  // namespace gaze::service
