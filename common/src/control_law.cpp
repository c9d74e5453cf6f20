#include "gaze/control_law.hpp"

#include "gaze/kinematics.hpp"

#include <algorithm>
#include <cmath>

namespace gaze {

double smoothstep(double lo, double hi, double x) {
  if (hi <= lo) return x >= hi ? 1.0 : 0.0;
  const double s = std::clamp((x - lo) / (hi - lo), 0.0, 1.0);
  return s * s * (3.0 - 2.0 * s);
}

double adaptive_kp(const ControlParams& p, double dtheta_rad) {
  const double e = std::abs(dtheta_rad);
  return std::min(p.a_kp * e * e + p.b_kp * e + p.c_kp, p.kp_max);
}

double adaptive_kff(const ControlParams& p, double predicted_speed_radps, double dtheta_rad) {
  const double v = std::abs(predicted_speed_radps);
  const double e = std::abs(dtheta_rad);
  // Off only when the target is slow AND the error small: either one turns it on.
  const double needed = std::max(smoothstep(p.ff_slow_speed_lo_radps, p.ff_slow_speed_hi_radps, v),
                                 smoothstep(p.ff_small_err_lo_rad, p.ff_small_err_hi_rad, e));
  // Off when the predicted speed is not admissible, whatever the error.
  const double admissible = 1.0 - smoothstep(p.ff_max_speed_lo_radps, p.ff_max_speed_hi_radps, v);
  return needed * admissible;
}

double ControlLaw::kp_cap() const {
  if (params_.kp_delay_margin_rad <= 0.0) return params_.kp_max;
  return std::min(params_.kp_max, params_.kp_delay_margin_rad / (0.5 * params_.period_s + loop_delay_s_));
}

ControlOutput ControlLaw::step(const Eigen::Vector2d& theta_rad, const Eigen::Vector3d& p_cam_m,
                               const Eigen::Vector3d& estimate_m, const Eigen::Vector3d& prediction_m) const {
  return step_angles(theta_rad, pointing_angles(estimate_m - p_cam_m), pointing_angles(prediction_m - p_cam_m));
}

ControlOutput ControlLaw::step_angles(const Eigen::Vector2d& theta_rad, const Eigen::Vector2d& theta_f_rad,
                                      const Eigen::Vector2d& theta_f_next_rad) const {
  ControlOutput out;
  out.theta_rad = theta_rad;
  out.theta_f_rad = theta_f_rad;
  out.theta_f_next_rad = theta_f_next_rad;
  const double T = params_.period_s;
  const double cap = kp_cap();
  for (int i = 0; i < 2; ++i) {
    const double dtheta = wrap_angle(out.theta_f_rad[i] - theta_rad[i]);
    const double theta_f_rate = wrap_angle(out.theta_f_next_rad[i] - out.theta_f_rad[i]) / T;
    out.dtheta_rad[i] = dtheta;
    out.kp[i] = params_.gain_mode == GainMode::kConstant ? params_.kp_constant : std::min(adaptive_kp(params_, dtheta), cap);
    switch (params_.ff_mode) {
      case FeedforwardMode::kOff: out.kff[i] = 0.0; break;
      case FeedforwardMode::kUnit: out.kff[i] = 1.0; break;
      case FeedforwardMode::kAdaptive: out.kff[i] = adaptive_kff(params_, theta_f_rate, dtheta); break;
    }
    out.theta_dot_fb_radps[i] = out.kp[i] * dtheta;                // eq. (12)
    out.theta_dot_ff_radps[i] = out.kff[i] * theta_f_rate;         // eq. (14)
  }
  out.theta_dot_radps = out.theta_dot_fb_radps + out.theta_dot_ff_radps;  // eq. (11)
  return out;
}

RowControl ControlLaw::step_row(double theta_rad, double theta_f_rad, double theta_f_next_rad) const {
  // The body of step_angles for one component.
  RowControl r;
  r.theta_rad = theta_rad;
  r.theta_f_rad = theta_f_rad;
  r.theta_f_next_rad = theta_f_next_rad;
  const double T = params_.period_s;
  r.dtheta_rad = wrap_angle(theta_f_rad - theta_rad);
  const double theta_f_rate = wrap_angle(theta_f_next_rad - theta_f_rad) / T;
  r.kp = params_.gain_mode == GainMode::kConstant ? params_.kp_constant : std::min(adaptive_kp(params_, r.dtheta_rad), kp_cap());
  switch (params_.ff_mode) {
    case FeedforwardMode::kOff: r.kff = 0.0; break;
    case FeedforwardMode::kUnit: r.kff = 1.0; break;
    case FeedforwardMode::kAdaptive: r.kff = adaptive_kff(params_, theta_f_rate, r.dtheta_rad); break;
  }
  r.theta_dot_fb_radps = r.kp * r.dtheta_rad;
  r.theta_dot_ff_radps = r.kff * theta_f_rate;
  r.theta_dot_radps = r.theta_dot_fb_radps + r.theta_dot_ff_radps;
  return r;
}

}  // namespace gaze
