// The planned movements of the gaze (motion_profile.hpp, goals.hpp
// min_jerk*): the minimum-jerk identities, the duration bounds, and the
// profile's reference, feedback and feed-forward as docs/GOALS.md
// "Saccades" describes them. Pure maths, no simulator.
#include "gaze/goals.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/motion_profile.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace {

using gaze::min_jerk;
using gaze::min_jerk_duration;
using gaze::min_jerk_rate;
using gaze::MotionProfile;
using gaze::ProfileKind;
using gaze::ProfileTiming;

double accel(double tau) {  // d^2 s / d tau^2 by central differences of the rate
  const double h = 1e-6;
  return (min_jerk_rate(tau + h) - min_jerk_rate(tau - h)) / (2.0 * h);
}

// Catches: a wrong polynomial (not 0 -> 1), a profile that starts or ends
// with a speed or an acceleration step (not minimum jerk).
TEST(MinJerk, BoundaryValuesOfPositionVelocityAndAcceleration) {
  EXPECT_DOUBLE_EQ(min_jerk(0.0), 0.0);
  EXPECT_DOUBLE_EQ(min_jerk(1.0), 1.0);
  EXPECT_DOUBLE_EQ(min_jerk_rate(0.0), 0.0);
  EXPECT_DOUBLE_EQ(min_jerk_rate(1.0), 0.0);
  EXPECT_NEAR(accel(1e-5), 0.0, 1e-3);
  EXPECT_NEAR(accel(1.0 - 1e-5), 0.0, 1e-3);
  // Held outside [0, 1]: before the start at 0, after the end at 1, no speed.
  EXPECT_DOUBLE_EQ(min_jerk(-0.5), 0.0);
  EXPECT_DOUBLE_EQ(min_jerk(1.5), 1.0);
  EXPECT_DOUBLE_EQ(min_jerk_rate(-0.5), 0.0);
  EXPECT_DOUBLE_EQ(min_jerk_rate(1.5), 0.0);
}

// Catches: a rate that is not the derivative of the position.
TEST(MinJerk, RateIsTheDerivativeOfThePosition) {
  const double h = 1e-6;
  for (double tau = 0.01; tau < 1.0; tau += 0.01) {
    EXPECT_NEAR(min_jerk_rate(tau), (min_jerk(tau + h) - min_jerk(tau - h)) / (2.0 * h), 1e-7) << tau;
  }
}

// Catches: an asymmetric profile (a skewed bell).
TEST(MinJerk, SymmetricAboutTheMiddle) {
  for (double tau = 0.0; tau <= 1.0; tau += 0.05) {
    EXPECT_NEAR(min_jerk(tau) + min_jerk(1.0 - tau), 1.0, 1e-14) << tau;
    EXPECT_NEAR(min_jerk_rate(tau), min_jerk_rate(1.0 - tau), 1e-13) << tau;
  }
  EXPECT_DOUBLE_EQ(min_jerk(0.5), 0.5);
}

// Catches: a peak speed other than 1.875 times the mean (the duration bound
// 1.875 a / v of min_jerk_duration rests on it), or not in the middle.
TEST(MinJerk, PeakVelocityIs1875TimesTheMean) {
  double peak = 0.0, peak_tau = 0.0;
  for (int i = 0; i <= 10000; ++i) {
    const double tau = i / 10000.0;
    if (min_jerk_rate(tau) > peak) {
      peak = min_jerk_rate(tau);
      peak_tau = tau;
    }
  }
  const double mean = min_jerk(1.0) - min_jerk(0.0);  // over tau in [0, 1]
  EXPECT_NEAR(peak, 1.875 * mean, 1e-12);
  EXPECT_NEAR(peak_tau, 0.5, 1e-12);
  // The peak acceleration: 10 / sqrt(3) at tau = 1/2 - sqrt(3)/6.
  EXPECT_NEAR(accel(0.5 - std::sqrt(3.0) / 6.0), 10.0 / std::sqrt(3.0), 1e-6);
  EXPECT_NEAR(accel(0.5), 0.0, 1e-6);
}

// Catches: a duration that lets the movement exceed its peak speed or
// acceleration, or that is longer than the binding limit needs.
TEST(MinJerk, DurationMeetsTheBindingLimitExactly) {
  for (double a : {0.01, 0.1, 0.35, 1.0}) {
    const double v = 3.6, acc = 36.0;
    const double d = min_jerk_duration(a, v, acc);
    const double peak_speed = 1.875 * a / d;
    const double peak_accel = 10.0 / std::sqrt(3.0) * a / (d * d);
    EXPECT_LE(peak_speed, v * (1.0 + 1e-12)) << a;
    EXPECT_LE(peak_accel, acc * (1.0 + 1e-6)) << a;
    EXPECT_TRUE(std::abs(peak_speed - v) < 1e-9 * v || std::abs(peak_accel - acc) < 1e-6 * acc) << a;
  }
  EXPECT_DOUBLE_EQ(min_jerk_duration(-0.2, 3.6, 36.0), min_jerk_duration(0.2, 3.6, 36.0));
  EXPECT_DOUBLE_EQ(min_jerk_duration(0.2, 0.0, 0.0), 0.0);
}

// Catches: a saccade shorter than two control periods (one command could
// not follow it), or a long one cut.
TEST(SaccadeProfile, DurationIsAtLeastTwoPeriods) {
  EXPECT_DOUBLE_EQ(gaze::saccade_duration_s(1e-4, 3.6, 36.0, 0.03), 0.06);
  EXPECT_DOUBLE_EQ(gaze::saccade_duration_s(0.35, 3.6, 36.0, 0.03), min_jerk_duration(0.35, 3.6, 36.0));
}

// Catches: a movement time that runs on into a settle phase, a saccade that
// ends before its settle time, the inhibition clock not set at a saccade's
// end (or set by a movement time's).
TEST(SaccadeProfile, EndsAfterItsSettleTimeAndMovementTimesAtTheirEnd) {
  MotionProfile p;
  EXPECT_FALSE(p.active());
  EXPECT_EQ(p.saccade_end_s(), -1e300);
  p.start(ProfileKind::kMovementTime, 1.0, 0.5, Eigen::Vector2d::Zero(), 0.0);
  EXPECT_TRUE(p.active());
  EXPECT_FALSE(p.saccade());
  EXPECT_EQ(p.finish(1.49, 0.1), ProfileKind::kNone);
  EXPECT_EQ(p.finish(1.5, 0.1), ProfileKind::kMovementTime);
  EXPECT_FALSE(p.active());
  EXPECT_EQ(p.saccade_end_s(), -1e300);

  p.start(ProfileKind::kSaccade, 2.0, 0.2, Eigen::Vector2d::Zero(), 0.0);
  EXPECT_TRUE(p.saccade());
  EXPECT_EQ(p.finish(2.2, 0.1), ProfileKind::kNone);  // the settle phase goes on
  EXPECT_EQ(p.finish(2.31, 0.1), ProfileKind::kSaccade);
  EXPECT_EQ(p.saccade_end_s(), 2.31);
  EXPECT_EQ(p.finish(2.4, 0.1), ProfileKind::kNone);  // ended once

  p.start(ProfileKind::kSaccade, 3.0, 0.2, Eigen::Vector2d::Zero(), 0.0);
  p.stop();  // dropped (a new goal): no end, the inhibition clock kept
  EXPECT_FALSE(p.active());
  EXPECT_EQ(p.finish(9.0, 0.1), ProfileKind::kNone);
  EXPECT_EQ(p.saccade_end_s(), 2.31);
}

// Catches: a reference that does not start where the camera pointed or not
// end on the goal, taken at t instead of t + lag, a feed-forward that is not
// the profile's speed at t + lead (or its mean over the period without a
// lead), a feedback of the wrong gain or sign.
TEST(SaccadeProfile, ReferenceFollowsTheMinimumJerkShape) {
  const Eigen::Vector2d theta0(0.1, -0.05), goal(0.4, 0.15);
  const double t0 = 1.0, d = 0.25;
  MotionProfile p;
  p.start(ProfileKind::kSaccade, t0, d, theta0, 0.0);
  ProfileTiming timing;
  timing.lag_s = 0.01;
  timing.period_s = 0.03;
  timing.lead_s = 0.04;
  timing.gain_per_s = 8.0;
  gaze::ControlOutput c;
  const Eigen::Vector2d theta_now(0.12, -0.04);
  for (double t : {t0 - 0.01, t0 + 0.05, t0 + 0.125 - 0.01, t0 + 0.2, t0 + d}) {
    p.pointing(t, timing, theta_now, goal, goal, c);
    const double tau = (t + timing.lag_s - t0) / d;
    const Eigen::Vector2d ref = theta0 + (goal - theta0) * min_jerk(tau);
    EXPECT_LT((c.theta_f_rad - ref).norm(), 1e-15) << t;
    EXPECT_LT((c.theta_rad - theta_now).norm(), 1e-15);
    EXPECT_LT((c.dtheta_rad - (ref - theta_now)).norm(), 1e-15);
    EXPECT_LT((c.theta_dot_fb_radps - 8.0 * (ref - theta_now)).norm(), 1e-14);
    const double tau_lead = (t + timing.lead_s - t0) / d;
    EXPECT_LT((c.theta_dot_ff_radps - (goal - theta0) * min_jerk_rate(tau_lead) / d).norm(), 1e-13) << t;
    EXPECT_LT((c.theta_dot_radps - c.theta_dot_fb_radps - c.theta_dot_ff_radps).norm(), 1e-15);
    EXPECT_EQ(c.kp, Eigen::Vector2d::Constant(8.0));
    EXPECT_EQ(c.kff, Eigen::Vector2d::Ones());
  }
  p.pointing(t0 - timing.lag_s, timing, theta_now, goal, goal, c);
  EXPECT_LT((c.theta_f_rad - theta0).norm(), 1e-15);  // starts where the camera pointed
  p.pointing(t0 + d, timing, theta_now, goal, goal, c);
  EXPECT_LT((c.theta_f_rad - goal).norm(), 1e-15);  // ends on the goal, and stays
  EXPECT_LT(c.theta_dot_ff_radps.norm(), 1e-15);

  // Without a lead the feed-forward is the mean speed over [t + lag, t + T + lag]:
  // summed over the movement it covers the amplitude.
  timing.lead_s = 0.0;
  Eigen::Vector2d covered = Eigen::Vector2d::Zero();
  for (double t = t0 - 0.3; t < t0 + d + 0.3; t += timing.period_s) {
    p.pointing(t, timing, theta_now, goal, goal, c);
    EXPECT_LT((c.theta_dot_ff_radps - (c.theta_f_next_rad - c.theta_f_rad) / timing.period_s).norm(), 1e-12);
    covered += c.theta_dot_ff_radps * timing.period_s;
  }
  EXPECT_LT((covered - (goal - theta0)).norm(), 1e-12);
}

// Catches: the vergence on another profile than the pointing rows (the eyes
// would not arrive together), or its feedback and feed-forward apart from
// the pointing rows' law.
TEST(SaccadeProfile, VergenceOnTheSameProfile) {
  const double gamma0 = 0.02, gamma_goal = 0.12, t0 = 0.5, d = 0.2;
  MotionProfile p;
  p.start(ProfileKind::kMovementTime, t0, d, Eigen::Vector2d(0.0, 0.0), gamma0);
  ProfileTiming timing;
  timing.lag_s = 0.01;
  timing.lead_s = 0.04;
  timing.gain_per_s = 8.0;
  gaze::RowControl r;
  gaze::ControlOutput c;
  const Eigen::Vector2d goal(0.3, 0.0);
  for (double t = t0 - 0.05; t < t0 + d + 0.05; t += 0.01) {
    p.vergence(t, timing, 0.05, gamma_goal, gamma_goal, r);
    p.pointing(t, timing, Eigen::Vector2d::Zero(), goal, goal, c);
    // The same fraction of the way: s(tau) for both rows.
    const double s_pointing = c.theta_f_rad[0] / goal[0];
    EXPECT_NEAR((r.theta_f_rad - gamma0) / (gamma_goal - gamma0), s_pointing, 1e-12) << t;
    EXPECT_NEAR(r.dtheta_rad, r.theta_f_rad - 0.05, 1e-15);
    EXPECT_NEAR(r.theta_dot_fb_radps, 8.0 * r.dtheta_rad, 1e-15);
    EXPECT_NEAR(r.theta_dot_ff_radps / (gamma_goal - gamma0), c.theta_dot_ff_radps[0] / goal[0], 1e-12);
    EXPECT_DOUBLE_EQ(r.theta_dot_radps, r.theta_dot_fb_radps + r.theta_dot_ff_radps);
    EXPECT_EQ(r.kp, 8.0);
    EXPECT_EQ(r.kff, 1.0);
  }
}

}  // namespace
