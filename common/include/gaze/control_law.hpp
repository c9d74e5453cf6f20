#pragma once
/// Task-space control law of Sect. III-C: proportional feedback on the
/// pointing-angle error (eq. 12) with the adaptive gain of eq. (13), plus the
/// feedforward of the predicted target motion (eq. 14) with the adaptive
/// weight of Fig. 8. theta_dot = theta_dot_fb + theta_dot_ff (eq. 11).
#include <Eigen/Core>

#include <algorithm>

namespace gaze {

enum class GainMode : uint8_t { kConstant, kAdaptive };
enum class FeedforwardMode : uint8_t { kOff, kUnit, kAdaptive };

struct ControlParams {
  double period_s = 0.030;  ///< T [s]
  GainMode gain_mode = GainMode::kAdaptive;
  double kp_constant = 5.0;  ///< constant gain K_p [1/s] (paper's baseline)
  // Eq. (13), with |dtheta| (erratum): K_p = a dtheta^2 + b |dtheta| + c, capped at kp_max.
  double a_kp = 30.0;   ///< [1/(s rad^2)]
  double b_kp = 20.0;   ///< [1/(s rad)]
  double c_kp = 5.0;    ///< gain at zero error [1/s]
  double kp_max = 12.0; ///< cap [1/s]; keeps K_p T well below the discrete stability bound
  /// Beyond the paper: K_p is also capped at kp_delay_margin_rad / (T/2 +
  /// loop delay), the loop delay being the servos' lag plus the network's
  /// measured delay above its fastest (ControlLaw::set_loop_delay): a gain crossover of
  /// K_p with a phase lag K_p (T/2 + delay) of at most this [rad]. A longer
  /// loop (a slow network) gets a lower gain instead of an oscillation.
  /// 0 = off (the paper's law).
  double kp_delay_margin_rad = 0.0;
  FeedforwardMode ff_mode = FeedforwardMode::kAdaptive;
  // Fig. 8 weighting (smoothstep transitions between the given bounds):
  double ff_slow_speed_lo_radps = 0.05;  ///< below: "low" predicted task speed [rad/s]
  double ff_slow_speed_hi_radps = 0.15;  ///< above: no longer low [rad/s]
  double ff_small_err_lo_rad = 0.005;    ///< below: "small" error [rad]
  double ff_small_err_hi_rad = 0.015;    ///< above: no longer small [rad]
  double ff_max_speed_lo_radps = 4.0;    ///< above: fading out as inadmissible [rad/s]
  double ff_max_speed_hi_radps = 6.0;    ///< above: off [rad/s]
};

struct ControlOutput {
  Eigen::Vector2d theta_rad = Eigen::Vector2d::Zero();         ///< theta(q) of the camera (eq. 4)
  Eigen::Vector2d theta_f_rad = Eigen::Vector2d::Zero();       ///< theta^f(k) from p_t^f(k) - p(q)
  Eigen::Vector2d theta_f_next_rad = Eigen::Vector2d::Zero();  ///< theta^f(k+1) from p_t^f(k+1) - p(q)
  Eigen::Vector2d dtheta_rad = Eigen::Vector2d::Zero();        ///< theta^f(k) - theta(k), wrapped
  Eigen::Vector2d kp = Eigen::Vector2d::Zero();                ///< K_p diagonal [1/s]
  Eigen::Vector2d kff = Eigen::Vector2d::Zero();               ///< K_ff diagonal [-], in [0, 1]
  Eigen::Vector2d theta_dot_fb_radps = Eigen::Vector2d::Zero();
  Eigen::Vector2d theta_dot_ff_radps = Eigen::Vector2d::Zero();
  Eigen::Vector2d theta_dot_radps = Eigen::Vector2d::Zero();   ///< eq. (11)
};

/// The law on one scalar task coordinate (the vergence of a two-eye head,
/// docs/CORE.md "Two eyes"): the same K_p (eq. 13), K_ff (Fig. 8) and sum.
struct RowControl {
  double theta_rad = 0.0, theta_f_rad = 0.0, theta_f_next_rad = 0.0;  ///< current, desired now and one period ahead [rad]
  double dtheta_rad = 0.0;  ///< theta^f(k) - theta(k), wrapped [rad]
  double kp = 0.0;          ///< [1/s]
  double kff = 0.0;         ///< [-]
  double theta_dot_fb_radps = 0.0, theta_dot_ff_radps = 0.0, theta_dot_radps = 0.0;
};

/// Eq. (13) for one component (|dtheta| [rad]) -> K_p [1/s].
double adaptive_kp(const ControlParams& p, double dtheta_rad);
/// Fig. 8 for one component: predicted task speed |theta_dot^f(k+1)| [rad/s]
/// and |dtheta| [rad] -> K_ff in [0, 1].
double adaptive_kff(const ControlParams& p, double predicted_speed_radps, double dtheta_rad);
/// 0 below lo, 1 above hi, C1 cubic in between.
double smoothstep(double lo, double hi, double x);

class ControlLaw {
 public:
  explicit ControlLaw(const ControlParams& params) : params_(params) {}
  /// One step. theta_rad = f(q), camera position p_cam_m = p(q), estimate
  /// p_t^f(k) and prediction p_t^f(k+1) of the target, all in frame B.
  ControlOutput step(const Eigen::Vector2d& theta_rad, const Eigen::Vector3d& p_cam_m, const Eigen::Vector3d& estimate_m,
                     const Eigen::Vector3d& prediction_m) const;
  /// The same law on desired pointing angles given directly: theta^f(k) and
  /// theta^f(k+1) [rad] (angle goals, planned movements).
  ControlOutput step_angles(const Eigen::Vector2d& theta_rad, const Eigen::Vector2d& theta_f_rad,
                            const Eigen::Vector2d& theta_f_next_rad) const;
  /// One row of the same law: theta(k), theta^f(k), theta^f(k+1) [rad].
  RowControl step_row(double theta_rad, double theta_f_rad, double theta_f_next_rad) const;
  const ControlParams& params() const { return params_; }
  /// The control loop's delay beyond the period [s] (servo lag + the
  /// network's delay above its fastest), for kp_delay_margin_rad.
  void set_loop_delay(double delay_s) { loop_delay_s_ = std::max(0.0, delay_s); }
  /// The cap on K_p now [1/s]: kp_max, or lower for a long loop delay.
  double kp_cap() const;

 private:
  ControlParams params_;
  double loop_delay_s_ = 0.0;
};

}  // namespace gaze
