#pragma once
/// The controller's measure of its loop delay beyond the in-process loop
/// (full_controller.kp_delay_margin_rad): how much slower than its fastest
/// the network between controller and servo gateway is. Fed each cycle with
/// the joint state's transit above its writer's step-free floor
/// (JointStateGate::excess_ns: no clock offset between the computers enters)
/// counted twice, for the command's way there and the state's way back. A
/// rise is taken at once, a fall slowly (a gain drops at the first slow
/// sample and rises again only when the network has been fast for a while).
/// Pure, no allocation.
#include <algorithm>
#include <cmath>

namespace gaze {

class LoopDelayMeter {
 public:
  /// release_s: time constant of a fall [s]; max_s: larger delays count as max_s.
  explicit LoopDelayMeter(double release_s = 2.0, double max_s = 0.1) : release_s_(release_s), max_s_(max_s) {}
  /// One measured delay [s] at now_s (a monotonic clock [s]).
  void observe(double delay_s, double now_s) {
    if (!std::isfinite(delay_s) || !std::isfinite(now_s)) return;
    delay_s = std::clamp(delay_s, 0.0, max_s_);
    if (!have_ || delay_s >= delay_s_) {
      delay_s_ = delay_s;
    } else {
      const double dt = std::max(0.0, now_s - last_s_);
      delay_s_ += std::min(1.0, dt / release_s_) * (delay_s - delay_s_);
    }
    have_ = true;
    last_s_ = now_s;
  }
  /// The loop delay [s]: 0 before anything was observed.
  double delay_s() const { return delay_s_; }

 private:
  double release_s_, max_s_;
  bool have_ = false;
  double delay_s_ = 0.0, last_s_ = 0.0;
};

}  // namespace gaze
