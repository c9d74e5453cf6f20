#pragma once
/// Simulated head for the 1 kHz servo loop: each joint follows its commanded
/// velocity through a first-order lag with an acceleration limit, saturates at
/// its velocity limit and stops hard at its position limits.
#include "gaze/head_model.hpp"
#include "gaze/sim_params.hpp"

namespace gaze {

/// SimHeadParams: gaze/sim_params.hpp (section sim_head).
class SimHead {
 public:
  SimHead(const HeadModel& model, const SimHeadParams& params);
  /// Sets the velocity command [rad/s], held until the next call. Non-finite
  /// or wrongly sized commands are refused (counted) and treated as zero.
  bool command(const VecJ& qd_cmd_radps);
  /// Advances by one servo period.
  void step();
  /// Advances by dt_s [s] (a part of a servo period: a command applied
  /// between two ticks); dt_s <= 0 does nothing.
  void step(double dt_s);
  /// The head's motion state (positions, velocities, the held command), to
  /// go back to: the servo gateway's simulated backend replays the part of a
  /// period after a command that arrived between two ticks.
  struct State {
    VecJ q_rad, qd_radps, cmd_radps;
  };
  State state() const { return {q_, qd_, cmd_}; }
  void restore(const State& s);
  const VecJ& q_rad() const { return q_; }
  const VecJ& qd_radps() const { return qd_; }
  const VecJ& qd_cmd_radps() const { return cmd_; }
  /// Times a joint ran into a position limit (hard stop).
  long limit_hits() const { return limit_hits_; }
  long refused_commands() const { return refused_; }
  const SimHeadParams& params() const { return params_; }
  void reset(const VecJ& q_rad);

 private:
  const HeadModel& model_;
  SimHeadParams params_;
  VecJ q_, qd_, cmd_;
  long limit_hits_ = 0;
  long refused_ = 0;
};

}  // namespace gaze
