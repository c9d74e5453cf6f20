#pragma once
// What one stall can add to the pointing error (the one widening a
// StallBudget allows, tests/support/stall_budget.hpp), from the trajectory
// and the configuration, not from a measured run.
#include "gaze/config.hpp"
#include "gaze/trajectory.hpp"

#include <algorithm>
#include <cmath>

namespace gaze::testing {

/// During a stall of s the loop does not run while the target moves on: the
/// error grows by at most e0 = w_max s (w_max: the target's largest angular
/// speed seen from the head base), then decays at least as fast as the
/// constant-gain loop, exp(-K_p,min t). Its integral of e^2 is at most
/// e0^2 (s / 3 + 1 / (2 K_p,min)); by Minkowski's inequality the rms over a
/// window of W seconds grows by at most e0 sqrt((s / 3 + 1 / (2 K_p,min)) / W),
/// and the stall touches a fraction (s + 3 / K_p,min) / W of the window.
struct StallSlack {
  double w_max_deg_s = 0;  ///< the target's largest angular speed [deg/s]
  double kp_min = 1;       ///< the loop's smallest gain [1/s]
  double peak_deg(double stall_ms) const { return w_max_deg_s * stall_ms * 1e-3; }
  double rms_deg(double stall_ms, double window_s) const {
    const double s = stall_ms * 1e-3;
    return peak_deg(stall_ms) * std::sqrt((s / 3.0 + 0.5 / kp_min) / window_s);
  }
  /// The p95 rises by at most the peak, and only when the stall touches more
  /// than a few per cent of the window: scaled by that fraction over 5 %.
  double p95_deg(double stall_ms, double window_s) const {
    const double f = (stall_ms * 1e-3 + 3.0 / kp_min) / window_s;
    return peak_deg(stall_ms) * std::min(1.0, f / 0.05);
  }
};

inline StallSlack stall_slack(const GazeConfig& cfg, const Trajectory& traj) {
  StallSlack k;
  k.kp_min = std::min(cfg.controller.control.kp_constant, cfg.controller.control.c_kp);
  const double dt = 1e-3;
  for (double t = 0; t < traj.duration_s(); t += dt) {
    const Eigen::Vector3d a = traj.position_m(t), b = traj.position_m(t + dt);
    const double ang = std::atan2(a.cross(b).norm(), a.dot(b));
    k.w_max_deg_s = std::max(k.w_max_deg_s, ang / dt * 180.0 / M_PI);
  }
  return k;
}

}  // namespace gaze::testing
