#pragma once
/// Phase alignment of the control cycle to the servo loop's tick (beyond the
/// paper). The controller's period (30 ms) is a whole number of servo periods
/// (1 ms), so its command lands at the same phase of the servo's tick cycle
/// after cycle and waits there for the next tick: on average half a servo
/// period, up to a whole one, on every command. The servo gateway reports each
/// applied command's wait (tick instant minus arrival, both on its own clock:
/// no clock needs to be shared); this steers the controller's cycle by small
/// steps until the median wait is the target (just before a tick, with a
/// margin for the arrival's jitter). Pure: no clock, no middleware, no
/// allocation.
#include <algorithm>
#include <array>
#include <cstdint>

namespace gaze {

struct ServoPhaseParams {
  int64_t target_wait_ns = 200000;  ///< wanted arrival before the tick [ns]; 0 = off
  int64_t servo_period_ns = 1000000;///< the servo loop's period [ns]
  int64_t deadband_ns = 50000;      ///< no step while the median is this close to the target [ns]
  int64_t max_step_ns = 250000;     ///< largest shift of one cycle [ns] (0.8 % of 30 ms)
  int samples = 5;                  ///< waits per decision (after a step, only new ones count)
};

class ServoPhaseAligner {
 public:
  explicit ServoPhaseAligner(const ServoPhaseParams& p) : p_(p) {
    p_.samples = std::clamp(p_.samples, 1, static_cast<int>(kMax));
  }
  bool enabled() const { return p_.target_wait_ns > 0; }
  /// One applied command's wait at the servo [ns] (tick instant - arrival);
  /// values outside [0, one servo period] (a stalled loop, a clock step) are
  /// ignored and counted.
  void observe(int64_t wait_ns) {
    if (wait_ns < 0 || wait_ns > p_.servo_period_ns) {
      ++ignored_;
      return;
    }
    if (n_ < static_cast<int>(kMax)) w_[static_cast<size_t>(n_++)] = wait_ns;
  }
  /// Called once a cycle: how much later the next cycle should run [ns]
  /// (negative: earlier). 0 until enough waits were seen since the last step.
  int64_t step() {
    if (!enabled() || n_ < p_.samples) return 0;
    std::array<int64_t, kMax> s = w_;
    std::nth_element(s.begin(), s.begin() + n_ / 2, s.begin() + n_);
    median_ns_ = s[static_cast<size_t>(n_ / 2)];
    n_ = 0;
    // Waiting longer than wanted: publish later. The phase is modulo one
    // servo period, so the error is taken to the nearest equivalent phase
    // (within half a period): the shifts stay small and never add up to a
    // drift of the cycle (a wait of 0.95 ms is 0.15 ms too early for the tick
    // before, not 0.85 ms too late for this one).
    int64_t err = median_ns_ - p_.target_wait_ns;
    if (err > p_.servo_period_ns / 2) err -= p_.servo_period_ns;
    if (err < -p_.servo_period_ns / 2) err += p_.servo_period_ns;
    if (err > -p_.deadband_ns && err < p_.deadband_ns) {
      settled_ = true;
      return 0;
    }
    settled_ = false;
    const int64_t d = std::clamp(err, -p_.max_step_ns, p_.max_step_ns);
    ++steps_;
    shifted_ns_ += d;
    return d;
  }
  int64_t last_median_ns() const { return median_ns_; }
  /// The last decision found the median wait within the dead band of the
  /// target (last_median_ns() is then that fresh median).
  bool settled() const { return settled_; }
  uint64_t steps() const { return steps_; }
  uint64_t ignored() const { return ignored_; }
  int64_t total_shift_ns() const { return shifted_ns_; }

 private:
  static constexpr size_t kMax = 16;
  ServoPhaseParams p_;
  std::array<int64_t, kMax> w_{};
  int n_ = 0;
  int64_t median_ns_ = -1;
  uint64_t steps_ = 0, ignored_ = 0;
  bool settled_ = false;
  int64_t shifted_ns_ = 0;
};

}  // namespace gaze
