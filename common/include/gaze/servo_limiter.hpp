#pragma once
/// The servo gateway's own safety layer, applied every servo tick (1 kHz)
/// to whatever velocity it is asked for, whoever asked: clamps to the
/// velocity limit, slows down in time to stop before each position limit
/// (v <= sqrt(2 a d) toward a limit at distance d), and ramps within the
/// acceleration limit. A stop request ramps every joint to zero within the
/// acceleration limits: the head never holds a last velocity and never jumps.
/// Pure, no allocation.
#include "gaze/head_model.hpp"

namespace gaze {

struct ServoLimiterCounters {
  uint64_t velocity_clamped = 0;  ///< ticks where a request exceeded qd_max
  uint64_t position_guarded = 0;  ///< ticks where the stopping-distance guard cut a request
  uint64_t accel_limited = 0;     ///< ticks where the ramp limited the change
};

class ServoLimiter {
 public:
  /// accel_max_radps2: per joint (the model's chain order); margin_rad kept
  /// from each limit; lag_s: the servos' velocity lag (first-order time
  /// constant): the head runs on for about v * lag_s after the command
  /// stops, so the stopping distance guard keeps that much more room.
  ServoLimiter(const HeadModel& model, const VecJ& accel_max_radps2, double period_s, double margin_rad = 0.005,
               double lag_s = 0.0);
  /// One tick: from the requested velocity and the measured position, the
  /// velocity to send [rad/s]. request must be finite and sized dof().
  /// ramp_fraction: the time since the previous step in servo periods, in
  /// (0, 1] (less than 1 for a command applied between two ticks): the
  /// acceleration ramp allows that fraction of one period's change, so that
  /// the steps of one period together never change a velocity by more than
  /// a * period. The stopping-distance guard always keeps a whole period.
  const VecJ& step(const VecJ& request_radps, const VecJ& q_rad, double ramp_fraction = 1.0);
  /// One tick of a controlled stop (request zero).
  const VecJ& stop(const VecJ& q_rad, double ramp_fraction = 1.0);
  const VecJ& output() const { return out_; }
  bool stopped() const;  ///< every joint at zero velocity
  void reset();
  /// The ramp continues from this (measured) velocity, clamped to the
  /// velocity limits: after a stall of the loop, the head's real velocity is
  /// the truth, not the last value sent.
  void resume_from(const VecJ& qd_radps);
  const ServoLimiterCounters& counters() const { return counters_; }

 private:
  const HeadModel& model_;
  VecJ accel_;
  double dt_;
  double margin_;
  double lag_;
  VecJ out_;
  VecJ zero_;
  ServoLimiterCounters counters_;
};

}  // namespace gaze
