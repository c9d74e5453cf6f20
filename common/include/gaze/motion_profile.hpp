#pragma once
/// Planned movements of the gaze (docs/GOALS.md "Saccades", "Options"): a
/// minimum-jerk profile of the pointing angles (and, on a two-eye head, of the
/// vergence) from where the camera pointed when it started to where the goal
/// is now,
///
///     theta_ref(t) = theta0 + (theta_goal(t) - theta0) s(tau),  tau = (t - t0) / D,
///     s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5               (min_jerk, goals.hpp)
///
/// so a goal that moves (a target, the parallax of a point) is followed. Two
/// kinds: a goal's movement time (D = movement_time_s, ends at D) and a
/// saccade (D = saccade_duration_s, ends at D + saccade_settle_s: the stiff
/// feedback on the profile goes on while the servos' lag is caught up). Both
/// are tracked with the profile's feedback gain and a feed-forward of the
/// profile's speed (ProfileTiming). Pure, allocation free.
#include "gaze/control_law.hpp"

#include <Eigen/Core>

#include <cstdint>

namespace gaze {

enum class ProfileKind : uint8_t {
  kNone = 0,      ///< no planned movement: the gaze law
  kMovementTime,  ///< a goal's movement_time_s: minimum jerk over that time, no settle phase
  kSaccade,       ///< a saccade: minimum jerk at the saccade's peak speed and acceleration, then the settle time
};

/// A saccade's duration for an amplitude move_rad: min_jerk_duration at the
/// given peak speed and acceleration, and at least two control periods [s].
double saccade_duration_s(double move_rad, double peak_speed_radps, double peak_accel_radps2, double period_s);

/// How a profile is tracked: the command holds for one period and the servos
/// answer it lag_s late, so the reference is taken at t + lag and t + T + lag;
/// the feed-forward is the profile's speed at t + lead_s (lead_s 0: its mean
/// over the period); the feedback gain is gain_per_s.
struct ProfileTiming {
  double lag_s = 0.0;       ///< ik.stop_lag_s [s]
  double period_s = 0.03;   ///< control.period_s [s]
  double lead_s = 0.0;      ///< goals.saccade_lead_s [s]
  double gain_per_s = 0.0;  ///< goals.saccade_gain_per_s [1/s]
};

/// The planned movement in force, if any, and the end of the last saccade
/// (for the inhibition of the next one).
class MotionProfile {
 public:
  /// Starts a profile at t0_s from the pointing angles theta0_rad (and the
  /// vergence gamma0_rad; 0 on one eye) lasting duration_s (> 0).
  void start(ProfileKind kind, double t0_s, double duration_s, const Eigen::Vector2d& theta0_rad, double gamma0_rad);
  /// Drops the profile (a new goal, a route leg, no joint state, target lost).
  void stop() { kind_ = ProfileKind::kNone; }
  bool active() const { return kind_ != ProfileKind::kNone; }
  bool saccade() const { return kind_ == ProfileKind::kSaccade; }
  ProfileKind kind() const { return kind_; }
  double t0_s() const { return t0_s_; }
  double duration_s() const { return duration_s_; }
  /// End of the last saccade (-1e300: none yet) [s].
  double saccade_end_s() const { return saccade_end_s_; }
  /// Ends the profile when t_s is at or past its end (a saccade's plus
  /// saccade_settle_s) and returns the kind that ended; kNone otherwise.
  ProfileKind finish(double t_s, double saccade_settle_s);
  /// The pointing rows at t_s toward the goal angles now and one period
  /// ahead, from the measured angles theta_rad: reference, feedback and
  /// feed-forward into c (every field written). Precondition: active().
  void pointing(double t_s, const ProfileTiming& timing, const Eigen::Vector2d& theta_rad, const Eigen::Vector2d& theta_goal_rad,
                const Eigen::Vector2d& theta_goal_next_rad, ControlOutput& c) const;
  /// The vergence row on the same profile (both eyes arrive together):
  /// from the measured vergence gamma_rad toward the demand now and one
  /// period ahead, into r (every field written). Precondition: active().
  void vergence(double t_s, const ProfileTiming& timing, double gamma_rad, double gamma_goal_rad, double gamma_goal_next_rad,
                RowControl& r) const;

 private:
  ProfileKind kind_ = ProfileKind::kNone;
  double t0_s_ = 0.0, duration_s_ = 0.0;
  Eigen::Vector2d theta0_rad_ = Eigen::Vector2d::Zero();
  double gamma0_rad_ = 0.0;
  double saccade_end_s_ = -1e300;
};

}  // namespace gaze
