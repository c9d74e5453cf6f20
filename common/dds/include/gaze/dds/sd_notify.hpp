#pragma once
/// systemd's notification protocol (sd_notify(3)) for the services' units
/// (Type=notify, WatchdogSec=, NotifyAccess=main; deploy/README.md):
///  - ready() once the service is set up (DDS entities made, backend or source
///    open): READY=1, so that `systemctl start` and units ordered after it wait;
///  - alive() from the main loop, every cycle the loop really ran: WATCHDOG=1,
///    sent from the calling thread at most every half watchdog interval. A loop
///    that stalls (blocked, SIGSTOPped, spinning elsewhere) stops the pings and
///    systemd kills and restarts the service after WatchdogSec;
///  - stopping() when the loop ends (STOPPING=1).
/// With NOTIFY_SOCKET unset (not started by systemd) every call does nothing;
/// without WATCHDOG_USEC (no WatchdogSec=) alive() does nothing.
/// One object per process, used by one thread (the main loop's).
#include <cstdint>
#include <string>

namespace gaze::service {

class SystemdNotifier {
 public:
  /// Reads NOTIFY_SOCKET and WATCHDOG_USEC/WATCHDOG_PID (sd_watchdog_enabled).
  SystemdNotifier();
  /// READY=1 with STATUS=status (shown by `systemctl status`).
  void ready(const std::string& status);
  /// The loop progressed at now_mono_ns (CLOCK_MONOTONIC): a WATCHDOG=1 when
  /// half the watchdog interval has passed since the last one. No allocation.
  void alive(int64_t now_mono_ns) {
    if (ping_period_ns_ > 0 && now_mono_ns - last_ping_ns_ >= ping_period_ns_) ping(now_mono_ns);
  }
  /// STOPPING=1 with STATUS=status.
  void stopping(const std::string& status);
  bool notifying() const { return notifying_; }
  /// The watchdog interval systemd asked for [ns]; 0: none.
  int64_t watchdog_ns() const { return watchdog_ns_; }

 private:
  void ping(int64_t now_mono_ns);
  bool notifying_ = false;
  int64_t watchdog_ns_ = 0, ping_period_ns_ = 0;
  int64_t last_ping_ns_ = INT64_MIN / 2;
};

}  // namespace gaze::service
