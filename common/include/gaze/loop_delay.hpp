#pragma once
/// The controller's measure of its loop delay beyond the in-process loop
/// (full_controller.kp_delay_margin_rad): how much slower than its fastest
/// the network between controller and servo gateway is. Fed each cycle with
/// the joint state's transit above its writer's step-free floor
/// (JointStateGate::excess_ns: no clock offset between the computers enters)
/// counted twice, for the command's way there and the state's way back, and
/// low-pass filtered over time_constant_s: a network that stays slower lowers
/// the gain within about a second, while the scheduling jitter of single
/// samples (3-7 ms spikes on loopback, measured) does not. A peak-hold of the
/// samples took those spikes for a slow network and lowered the gain from 21
/// to 14-17 on loopback. Pure, no allocation.
#include <algorithm>
#include <cmath>

namespace gaze {

class LoopDelayMeter {
 public:
  /// time_constant_s: of the low-pass [s]; max_s: larger delays count as max_s.
  explicit LoopDelayMeter(double time_constant_s = 1.0, double max_s = 0.1) : tau_s_(time_constant_s), max_s_(max_s) {}
  /// One measured delay [s] at now_s (a monotonic clock [s]).
  void observe(double delay_s, double now_s) {
    if (!std::isfinite(delay_s) || !std::isfinite(now_s)) return;
    delay_s = std::clamp(delay_s, 0.0, max_s_);
    if (have_) {
      const double dt = std::max(0.0, now_s - last_s_);
      delay_s_ += std::min(1.0, dt / tau_s_) * (delay_s - delay_s_);
    } else {
      delay_s_ = delay_s;
    }
    have_ = true;
    last_s_ = now_s;
  }
  /// The loop delay [s]: 0 before anything was observed.
  double delay_s() const { return delay_s_; }

 private:
  double tau_s_, max_s_;
  bool have_ = false;
  double delay_s_ = 0.0, last_s_ = 0.0;
};

}  // namespace gaze
