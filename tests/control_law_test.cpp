// Tests of the task-space control law of Sect. III-C: adaptive proportional
// gain (eq. 13, with |dtheta|), proportional feedback (eq. 12), the adaptive
// feedforward weight of Fig. 8, the feedforward term (eq. 14) and their sum
// (eq. 11).
#include "gaze/control_law.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/loop_delay.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace {

using gaze::ControlLaw;
using gaze::ControlOutput;
using gaze::ControlParams;
using gaze::FeedforwardMode;
using gaze::GainMode;

constexpr double kPi = std::numbers::pi;

/// Explicit parameters (the values of config/gaze.yaml at the time of
/// writing), so that retuning the defaults does not break the hand values.
ControlParams params() {
  ControlParams p;
  p.period_s = 0.030;
  p.kp_constant = 5.0;
  p.a_kp = 30.0;
  p.b_kp = 20.0;
  p.c_kp = 5.0;
  p.kp_max = 12.0;
  p.ff_slow_speed_lo_radps = 0.05;
  p.ff_slow_speed_hi_radps = 0.15;
  p.ff_small_err_lo_rad = 0.005;
  p.ff_small_err_hi_rad = 0.015;
  p.ff_max_speed_lo_radps = 4.0;
  p.ff_max_speed_hi_radps = 6.0;
  return p;
}

// ---------------------------------------------------------------------------
// Eq. (13): K_p = a dtheta^2 + b |dtheta| + c, capped at kp_max
// ---------------------------------------------------------------------------

TEST(AdaptiveKp, HandValues) {
  ControlParams p = params();
  p.a_kp = 30.0;
  p.b_kp = 20.0;
  p.c_kp = 5.0;
  p.kp_max = 12.0;
  EXPECT_DOUBLE_EQ(gaze::adaptive_kp(p, 0.0), 5.0);          // c at zero error
  EXPECT_NEAR(gaze::adaptive_kp(p, 0.1), 7.3, 1e-12);        // 30 * 0.01 + 20 * 0.1 + 5
  EXPECT_NEAR(gaze::adaptive_kp(p, 0.2), 10.2, 1e-12);       // 30 * 0.04 + 20 * 0.2 + 5
  EXPECT_DOUBLE_EQ(gaze::adaptive_kp(p, 0.3), 12.0);         // 13.7 capped at kp_max
  EXPECT_DOUBLE_EQ(gaze::adaptive_kp(p, 3.0), 12.0);
  // Other coefficients: 100 * 0.0025 + 4 * 0.05 + 2 = 2.45.
  ControlParams q = params();
  q.a_kp = 100.0;
  q.b_kp = 4.0;
  q.c_kp = 2.0;
  q.kp_max = 50.0;
  EXPECT_NEAR(gaze::adaptive_kp(q, 0.05), 2.45, 1e-12);
}

TEST(AdaptiveKp, SymmetricInTheSignOfTheError) {
  // Erratum: |dtheta| in the linear term.
  const ControlParams p = params();
  for (double e = 0.0; e < 1.0; e += 0.001) {
    ASSERT_DOUBLE_EQ(gaze::adaptive_kp(p, e), gaze::adaptive_kp(p, -e)) << "e = " << e;
  }
  EXPECT_NEAR(gaze::adaptive_kp(p, -0.1), p.a_kp * 0.01 + p.b_kp * 0.1 + p.c_kp, 1e-12);
}

TEST(AdaptiveKp, NonDecreasingInTheErrorAndCapped) {
  const ControlParams p = params();
  double prev = gaze::adaptive_kp(p, 0.0);
  for (double e = 0.001; e < 2.0; e += 0.001) {
    const double k = gaze::adaptive_kp(p, e);
    ASSERT_GE(k, prev);
    ASSERT_LE(k, p.kp_max);
    ASSERT_GT(k, 0.0);  // K_p > 0 (eq. 12)
    prev = k;
  }
  EXPECT_DOUBLE_EQ(prev, p.kp_max);
}

// ---------------------------------------------------------------------------
// Fig. 8: K_ff in [0, 1]
// ---------------------------------------------------------------------------

TEST(AdaptiveKff, TheFourSituationsOfFig8) {
  const ControlParams p = params();  // slow < 0.05..0.15 rad/s, small < 0.005..0.015 rad, max 4..6 rad/s
  // Slow target and small error: the feedback suffices -> 0.
  EXPECT_EQ(gaze::adaptive_kff(p, 0.02, 0.002), 0.0);
  EXPECT_EQ(gaze::adaptive_kff(p, -0.02, -0.002), 0.0);
  EXPECT_EQ(gaze::adaptive_kff(p, 0.0, 0.0), 0.0);
  // Moderate speed: on.
  EXPECT_NEAR(gaze::adaptive_kff(p, 1.0, 0.0), 1.0, 1e-12);
  EXPECT_NEAR(gaze::adaptive_kff(p, -2.0, 0.001), 1.0, 1e-12);
  EXPECT_NEAR(gaze::adaptive_kff(p, 0.5, 0.3), 1.0, 1e-12);
  // Slow but large error: on.
  EXPECT_NEAR(gaze::adaptive_kff(p, 0.0, 0.1), 1.0, 1e-12);
  EXPECT_NEAR(gaze::adaptive_kff(p, 0.01, -0.05), 1.0, 1e-12);
  // Inadmissibly fast: off whatever the error.
  for (const double e : {0.0, 0.001, 0.01, 0.1, 1.0, -0.5}) {
    EXPECT_EQ(gaze::adaptive_kff(p, 6.5, e), 0.0) << "e = " << e;
    EXPECT_EQ(gaze::adaptive_kff(p, -7.0, e), 0.0) << "e = " << e;
    EXPECT_EQ(gaze::adaptive_kff(p, 100.0, e), 0.0) << "e = " << e;
  }
  // In the fade-out band it is strictly between 0 and 1.
  const double mid = gaze::adaptive_kff(p, 5.0, 0.0);
  EXPECT_GT(mid, 0.0);
  EXPECT_LT(mid, 1.0);
}

TEST(AdaptiveKff, BoundedAndContinuousOnAFineGrid) {
  const ControlParams p = params();
  // Steepest slopes: 1.5 / 0.1 per rad/s (speed), 1.5 / 0.01 per rad (error);
  // steps of 0.002 rad/s and 1e-4 rad keep neighbours within 0.03.
  const double dv = 0.002, de = 1e-4;
  const int nv = static_cast<int>(7.0 / dv), ne = static_cast<int>(0.04 / de);
  std::vector<double> prev_row(static_cast<size_t>(2 * ne + 1));
  double max_jump = 0.0;
  for (int iv = -nv; iv <= nv; ++iv) {
    const double v = iv * dv;
    double left = 0.0;
    for (int ie = -ne; ie <= ne; ++ie) {
      const double e = ie * de;
      const double k = gaze::adaptive_kff(p, v, e);
      ASSERT_GE(k, 0.0) << "v = " << v << " e = " << e;
      ASSERT_LE(k, 1.0) << "v = " << v << " e = " << e;
      const size_t col = static_cast<size_t>(ie + ne);
      if (ie > -ne) max_jump = std::max(max_jump, std::abs(k - left));
      if (iv > -nv) max_jump = std::max(max_jump, std::abs(k - prev_row[col]));
      prev_row[col] = k;
      left = k;
    }
  }
  EXPECT_LT(max_jump, 0.05);
  // Larger errors on a coarser grid (K_ff no longer depends on the error there).
  for (double v = -7.0; v <= 7.0; v += 0.01) {
    for (double e = 0.04; e < 3.0; e += 0.01) {
      const double k = gaze::adaptive_kff(p, v, e);
      ASSERT_GE(k, 0.0);
      ASSERT_LE(k, 1.0);
      ASSERT_NEAR(k, gaze::adaptive_kff(p, v, 0.04), 1e-12);
    }
  }
}

TEST(Smoothstep, EndsAndMiddle) {
  EXPECT_EQ(gaze::smoothstep(1.0, 2.0, 0.5), 0.0);
  EXPECT_EQ(gaze::smoothstep(1.0, 2.0, 2.5), 1.0);
  EXPECT_NEAR(gaze::smoothstep(1.0, 2.0, 1.5), 0.5, 1e-15);
  EXPECT_NEAR(gaze::smoothstep(1.0, 2.0, 1.25), 0.15625, 1e-15);  // 3 s^2 - 2 s^3 at s = 0.25
}

// ---------------------------------------------------------------------------
// ControlLaw::step: eqs. (11), (12), (14)
// ---------------------------------------------------------------------------

TEST(ControlLawStep, ThetaFIsMeasuredFromTheCamera) {
  // theta^f from g^f = p_t^f - p(q) (Sect. III-C1), not from the base origin.
  ControlParams p = params();
  p.gain_mode = GainMode::kConstant;
  p.ff_mode = FeedforwardMode::kOff;
  const ControlLaw law(p);
  const Eigen::Vector3d p_cam(0.12, 0.05, 0.17), est(1.0, 0.3, 0.5), pred(1.0, 0.32, 0.5);
  const ControlOutput out = law.step(Eigen::Vector2d::Zero(), p_cam, est, pred);
  // g^f = (0.88, 0.25, 0.33).
  const double pan = std::atan2(0.25, 0.88);
  const double tilt = std::atan2(0.33, std::hypot(0.88, 0.25));
  EXPECT_NEAR(out.theta_f_rad[0], pan, 1e-12);
  EXPECT_NEAR(out.theta_f_rad[1], tilt, 1e-12);
  // Seen from the base origin the angles would be clearly different.
  const Eigen::Vector2d from_origin = gaze::pointing_angles(est);
  EXPECT_GT(std::abs(from_origin[0] - pan), 0.01);
  EXPECT_GT(std::abs(from_origin[1] - tilt), 0.01);
  // theta^f(k+1) from the prediction, same camera position.
  EXPECT_NEAR(out.theta_f_next_rad[0], std::atan2(0.27, 0.88), 1e-12);
  EXPECT_NEAR(out.theta_f_next_rad[1], std::atan2(0.33, std::hypot(0.88, 0.27)), 1e-12);
}

TEST(ControlLawStep, ProportionalFeedbackEq12) {
  const Eigen::Vector3d p_cam(0.12, 0.0, 0.1745);
  const Eigen::Vector3d est = p_cam + gaze::direction_from_angles({0.2, -0.1});
  const Eigen::Vector2d theta(0.05, 0.02);
  ControlParams p = params();
  p.ff_mode = FeedforwardMode::kOff;
  p.gain_mode = GainMode::kConstant;
  p.kp_constant = 5.0;  // the paper's baseline K_p = 5 1/s
  ControlOutput out = ControlLaw(p).step(theta, p_cam, est, est);
  EXPECT_NEAR(out.dtheta_rad[0], 0.15, 1e-12);
  EXPECT_NEAR(out.dtheta_rad[1], -0.12, 1e-12);
  EXPECT_NEAR(out.kp[0], 5.0, 1e-15);
  EXPECT_NEAR(out.theta_dot_fb_radps[0], 5.0 * 0.15, 1e-12);
  EXPECT_NEAR(out.theta_dot_fb_radps[1], 5.0 * -0.12, 1e-12);
  EXPECT_EQ(out.theta_dot_ff_radps, Eigen::Vector2d::Zero());
  EXPECT_LT((out.theta_dot_radps - out.theta_dot_fb_radps).norm(), 1e-15);
  EXPECT_EQ(out.theta_rad, theta);

  // Adaptive gain, per component (eq. 13): 30 * 0.0225 + 20 * 0.15 + 5 = 8.675; 30 * 0.0144 + 20 * 0.12 + 5 = 7.832.
  p.gain_mode = GainMode::kAdaptive;
  out = ControlLaw(p).step(theta, p_cam, est, est);
  EXPECT_NEAR(out.kp[0], 8.675, 1e-9);
  EXPECT_NEAR(out.kp[1], 7.832, 1e-9);
  EXPECT_NEAR(out.theta_dot_fb_radps[0], 8.675 * 0.15, 1e-9);
  EXPECT_NEAR(out.theta_dot_fb_radps[1], 7.832 * -0.12, 1e-9);
}

TEST(ControlLawStep, ErrorWrapsAcrossPi) {
  ControlParams p = params();
  p.gain_mode = GainMode::kConstant;
  p.ff_mode = FeedforwardMode::kUnit;
  const ControlLaw law(p);
  const Eigen::Vector3d p_cam = Eigen::Vector3d::Zero();
  // Camera at pan pi - 0.05, target behind at pan -pi + 0.05: 0.1 to the left, not 2 pi - 0.1 to the right.
  const Eigen::Vector3d est = 2.0 * gaze::direction_from_angles({-kPi + 0.05, 0.0});
  // Prediction further left across the cut: -pi + 0.05 -> -pi + 0.08.
  const Eigen::Vector3d pred = 2.0 * gaze::direction_from_angles({-kPi + 0.08, 0.0});
  const ControlOutput out = law.step({kPi - 0.05, 0.0}, p_cam, est, pred);
  EXPECT_NEAR(out.dtheta_rad[0], 0.1, 1e-9);
  EXPECT_NEAR(out.theta_dot_fb_radps[0], 5.0 * 0.1, 1e-9);
  EXPECT_NEAR(out.theta_dot_ff_radps[0], 0.03 / p.period_s, 1e-9);
  // The feedforward rate wraps too: theta^f from pi - 0.01 to -pi + 0.01 is +0.02.
  const Eigen::Vector3d est2 = 2.0 * gaze::direction_from_angles({kPi - 0.01, 0.0});
  const Eigen::Vector3d pred2 = 2.0 * gaze::direction_from_angles({-kPi + 0.01, 0.0});
  const ControlOutput out2 = law.step({kPi - 0.01, 0.0}, p_cam, est2, pred2);
  EXPECT_NEAR(out2.dtheta_rad[0], 0.0, 1e-9);
  EXPECT_NEAR(out2.theta_dot_ff_radps[0], 0.02 / p.period_s, 1e-6);
}

TEST(ControlLawStep, FeedforwardEq14InEachMode) {
  const Eigen::Vector3d p_cam(0.12, 0.0, 0.1745);
  const Eigen::Vector2d theta_f(0.1, 0.05), theta_f_next(0.13, 0.04);
  const Eigen::Vector3d est = p_cam + 1.1 * gaze::direction_from_angles(theta_f);
  const Eigen::Vector3d pred = p_cam + 1.1 * gaze::direction_from_angles(theta_f_next);
  const Eigen::Vector2d theta(0.098, 0.05);  // small error
  ControlParams p = params();
  p.gain_mode = GainMode::kConstant;
  const double T = p.period_s;
  const Eigen::Vector2d rate = (theta_f_next - theta_f) / T;  // 1 rad/s, -1/3 rad/s

  p.ff_mode = FeedforwardMode::kOff;
  ControlOutput out = ControlLaw(p).step(theta, p_cam, est, pred);
  EXPECT_EQ(out.kff, Eigen::Vector2d::Zero());
  EXPECT_EQ(out.theta_dot_ff_radps, Eigen::Vector2d::Zero());

  p.ff_mode = FeedforwardMode::kUnit;  // Sect. IV: unitary K_ff
  out = ControlLaw(p).step(theta, p_cam, est, pred);
  EXPECT_EQ(out.kff, Eigen::Vector2d::Ones());
  EXPECT_NEAR(out.theta_dot_ff_radps[0], rate[0], 1e-9);
  EXPECT_NEAR(out.theta_dot_ff_radps[1], rate[1], 1e-9);
  EXPECT_LT((out.theta_dot_radps - (out.theta_dot_fb_radps + out.theta_dot_ff_radps)).norm(), 1e-15);  // eq. (11)
  EXPECT_NEAR(out.theta_dot_radps[0], 5.0 * 0.002 + rate[0], 1e-9);

  p.ff_mode = FeedforwardMode::kAdaptive;
  out = ControlLaw(p).step(theta, p_cam, est, pred);
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(out.kff[i], gaze::adaptive_kff(p, rate[i], out.dtheta_rad[i]), 1e-9);
    EXPECT_NEAR(out.theta_dot_ff_radps[i], out.kff[i] * rate[i], 1e-9);
  }
  EXPECT_NEAR(out.kff[0], 1.0, 1e-9);  // 1 rad/s: moderate speed

  // A slow target with a small error: adaptive K_ff = 0.
  const Eigen::Vector3d pred_slow = p_cam + 1.1 * gaze::direction_from_angles(theta_f + Eigen::Vector2d(0.0006, 0.0));
  out = ControlLaw(p).step(theta, p_cam, est, pred_slow);  // 0.02 rad/s, error 0.002 rad
  EXPECT_EQ(out.kff[0], 0.0);
  EXPECT_EQ(out.theta_dot_ff_radps[0], 0.0);
  // An inadmissibly fast prediction: 0.3 rad in one period = 10 rad/s -> 0.
  const Eigen::Vector3d pred_fast = p_cam + 1.1 * gaze::direction_from_angles(theta_f + Eigen::Vector2d(0.3, 0.0));
  out = ControlLaw(p).step(theta, p_cam, est, pred_fast);
  EXPECT_EQ(out.kff[0], 0.0);
}

}  // namespace

// The gain cap by the loop delay (full_controller.kp_delay_margin_rad):
// K_p <= margin / (T/2 + delay), never above kp_max, off at 0.
TEST(ControlLawDelayCap, CapFallsWithTheLoopDelay) {
  gaze::ControlParams p;
  p.period_s = 0.03;
  p.a_kp = 100.0;
  p.b_kp = 100.0;
  p.c_kp = 10.0;
  p.kp_max = 25.0;
  p.kp_delay_margin_rad = 0.54;
  gaze::ControlLaw law(p);
  law.set_loop_delay(0.010);
  EXPECT_NEAR(law.kp_cap(), 0.54 / 0.025, 1e-12);
  law.set_loop_delay(0.030);
  EXPECT_NEAR(law.kp_cap(), 12.0, 1e-12);
  law.set_loop_delay(0.0);
  EXPECT_DOUBLE_EQ(law.kp_cap(), 25.0);  // 0.54 / 0.015 = 36: kp_max caps
  law.set_loop_delay(-1.0);  // a nonsense delay is no delay
  EXPECT_DOUBLE_EQ(law.kp_cap(), 25.0);
  // The gain in force obeys the cap at a large error.
  law.set_loop_delay(0.030);
  const gaze::ControlOutput o = law.step_angles(Eigen::Vector2d::Zero(), Eigen::Vector2d(0.3, -0.3), Eigen::Vector2d(0.3, -0.3));
  EXPECT_NEAR(o.kp[0], 12.0, 1e-12);
  EXPECT_NEAR(o.kp[1], 12.0, 1e-12);
  // Off: the paper's cap only.
  p.kp_delay_margin_rad = 0.0;
  gaze::ControlLaw paper(p);
  paper.set_loop_delay(0.1);
  EXPECT_DOUBLE_EQ(paper.kp_cap(), 25.0);
}

TEST(LoopDelayMeter, FollowsASlowerNetworkWithinASecondAndIgnoresJitterAndNonsense) {
  gaze::LoopDelayMeter m(1.0, 0.1);
  EXPECT_EQ(m.delay_s(), 0.0);
  double t = 0.0;
  // Loopback: 0.5 ms with a 7 ms spike every 10th cycle (scheduling jitter).
  for (int i = 0; i < 200; ++i, t += 0.03) m.observe(i % 10 == 0 ? 0.007 : 0.0005, t);
  EXPECT_LT(m.delay_s(), 0.0025);
  // The network becomes 20 ms slower (both ways): within 1.5 s the meter says so.
  for (int i = 0; i < 50; ++i, t += 0.03) m.observe(0.0205, t);
  EXPECT_GT(m.delay_s(), 0.015);
  // Nonsense changes nothing; a lost sample counts as the maximum, not 5 s.
  const double before = m.delay_s();
  m.observe(std::nan(""), t);
  m.observe(0.01, std::nan(""));
  EXPECT_DOUBLE_EQ(m.delay_s(), before);
  for (int i = 0; i < 300; ++i, t += 0.03) m.observe(5.0, t);
  EXPECT_NEAR(m.delay_s(), 0.1, 1e-3);
}
