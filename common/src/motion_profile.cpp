#include "gaze/motion_profile.hpp"

#include "gaze/goals.hpp"
#include "gaze/kinematics.hpp"

#include <algorithm>

namespace gaze {

namespace {

Eigen::Vector2d wrapped(const Eigen::Vector2d& a) { return {wrap_angle(a[0]), wrap_angle(a[1])}; }

}  // namespace

double saccade_duration_s(double move_rad, double peak_speed_radps, double peak_accel_radps2, double period_s) {
  return std::max(2.0 * period_s, min_jerk_duration(move_rad, peak_speed_radps, peak_accel_radps2));
}

void MotionProfile::start(ProfileKind kind, double t0_s, double duration_s, const Eigen::Vector2d& theta0_rad,
                          double gamma0_rad) {
  kind_ = kind;
  t0_s_ = t0_s;
  duration_s_ = duration_s;
  theta0_rad_ = theta0_rad;
  gamma0_rad_ = gamma0_rad;
}

ProfileKind MotionProfile::finish(double t_s, double saccade_settle_s) {
  // The profile runs on past its end by the settle time (the reference then
  // stays on the goal, with the profile's stiff feedback), so that the servos'
  // lag is caught up at the profile's gain, not at the slow K_p of small errors.
  const double settle_s = kind_ == ProfileKind::kSaccade ? saccade_settle_s : 0.0;
  const ProfileKind ended = kind_;
  if (kind_ != ProfileKind::kNone && t_s - t0_s_ >= duration_s_ + settle_s) {
    kind_ = ProfileKind::kNone;
    if (ended == ProfileKind::kSaccade) saccade_end_s_ = t_s;
    return ended;
  }
  return ProfileKind::kNone;
}

void MotionProfile::pointing(double t_s, const ProfileTiming& timing, const Eigen::Vector2d& theta_rad,
                             const Eigen::Vector2d& theta_goal_rad, const Eigen::Vector2d& theta_goal_next_rad,
                             ControlOutput& c) const {
  // theta_ref(t) = theta0 + (theta_goal(t) - theta0) s(tau): the goal may
  // move (a target, the parallax of a point) and the profile follows it.
  // The command holds for one period and the servos answer it lag_s late:
  // the feed-forward is the profile's mean speed over [t + lag, t + T + lag].
  const double T = timing.period_s;
  const double lag_s = timing.lag_s;
  const double tau = (t_s + lag_s - t0_s_) / duration_s_;
  const double tau_next = (t_s + T + lag_s - t0_s_) / duration_s_;
  const Eigen::Vector2d ref = theta0_rad_ + wrapped(theta_goal_rad - theta0_rad_) * min_jerk(tau);
  const Eigen::Vector2d ref_next = theta0_rad_ + wrapped(theta_goal_next_rad - theta0_rad_) * min_jerk(tau_next);
  c.theta_rad = theta_rad;
  c.theta_f_rad = ref;
  c.theta_f_next_rad = ref_next;
  c.dtheta_rad = wrapped(ref - theta_rad);
  c.kp = Eigen::Vector2d::Constant(timing.gain_per_s);
  c.kff = Eigen::Vector2d::Ones();
  c.theta_dot_fb_radps = timing.gain_per_s * c.dtheta_rad;
  // The servos reach a commanded speed only at their acceleration limit,
  // within the period: the feed-forward asks for the profile's speed at
  // t + lead, so that the mean speed over the period is the profile's.
  const double tau_lead = (t_s + timing.lead_s - t0_s_) / duration_s_;
  c.theta_dot_ff_radps = timing.lead_s > 0.0
                             ? Eigen::Vector2d(wrapped(theta_goal_rad - theta0_rad_) * min_jerk_rate(tau_lead) / duration_s_)
                             : Eigen::Vector2d(wrapped(ref_next - ref) / T);
  c.theta_dot_radps = c.theta_dot_fb_radps + c.theta_dot_ff_radps;
}

void MotionProfile::vergence(double t_s, const ProfileTiming& timing, double gamma_rad, double gamma_goal_rad,
                             double gamma_goal_next_rad, RowControl& vr) const {
  // The vergence on the same profile (iCub's gaze controller moves the
  // vergence with the saccade too): both eyes arrive together.
  const double T = timing.period_s;
  const double lag_s = timing.lag_s;
  const double tau = (t_s + lag_s - t0_s_) / duration_s_;
  const double tau_next = (t_s + T + lag_s - t0_s_) / duration_s_;
  const double tau_lead = (t_s + timing.lead_s - t0_s_) / duration_s_;
  const double dg = wrap_angle(gamma_goal_rad - gamma0_rad_);
  vr.theta_rad = gamma_rad;
  vr.theta_f_rad = gamma0_rad_ + dg * min_jerk(tau);
  vr.theta_f_next_rad = gamma0_rad_ + wrap_angle(gamma_goal_next_rad - gamma0_rad_) * min_jerk(tau_next);
  vr.dtheta_rad = wrap_angle(vr.theta_f_rad - gamma_rad);
  vr.kp = timing.gain_per_s;
  vr.kff = 1.0;
  vr.theta_dot_fb_radps = timing.gain_per_s * vr.dtheta_rad;
  vr.theta_dot_ff_radps = timing.lead_s > 0.0 ? dg * min_jerk_rate(tau_lead) / duration_s_
                                              : (vr.theta_f_next_rad - vr.theta_f_rad) / T;
  vr.theta_dot_radps = vr.theta_dot_fb_radps + vr.theta_dot_ff_radps;
}

}  // namespace gaze
