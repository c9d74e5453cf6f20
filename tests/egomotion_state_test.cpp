// The controller's egomotion state (egomotion_state.hpp, docs/CORE.md
// "Egomotion compensation"): OFF -> COMPENSATING -> STALE -> COMPENSATING,
// the base held at a fallback, the velocity hand-over, and the estimate's
// way into B. The closed loop is egomotion_test's.
#include "gaze/egomotion_state.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace {

using namespace gaze;

BaseMotion sample(double t_s, double yaw_rate = 0.5) {
  BaseMotion b;
  b.t_s = t_s;
  b.R_wb = Eigen::AngleAxisd(yaw_rate * t_s, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.p_wb_m = Eigen::Vector3d(0.1 * t_s, 0.0, 0.0);
  b.omega_w_radps = Eigen::Vector3d(0.0, 0.0, yaw_rate);
  b.v_w_mps = Eigen::Vector3d(0.1, 0.0, 0.0);
  return b;
}

// Catches: samples used while compensation is switched off.
TEST(EgomotionState, OffWhenCompensationIsOff) {
  EgomotionParams p;
  p.compensation = false;
  Egomotion e(p);
  EXPECT_EQ(e.offer(sample(0.0), 0.0), BaseMotionVerdict::kDisabled);
  EXPECT_EQ(e.update(0.0), EgomotionChange::kNone);
  EXPECT_EQ(e.state(), EgomotionState::kOff);
  EXPECT_FALSE(e.gate().have());
}

// Catches: compensation before any sample, no change reported at the first
// one, or a start reported as a resumption.
TEST(EgomotionState, TheFirstSampleStartsCompensating) {
  Egomotion e(EgomotionParams{});
  EXPECT_EQ(e.update(0.0), EgomotionChange::kNone);
  EXPECT_EQ(e.state(), EgomotionState::kOff);
  EXPECT_TRUE(std::isinf(e.age_s(0.0)));
  ASSERT_EQ(e.offer(sample(0.0), 0.001), BaseMotionVerdict::kAccepted);
  EXPECT_EQ(e.update(0.002), EgomotionChange::kStarted);
  EXPECT_EQ(e.state(), EgomotionState::kCompensating);
  EXPECT_EQ(e.update(0.003), EgomotionChange::kNone);
  ASSERT_EQ(e.offer(sample(0.005), 0.006), BaseMotionVerdict::kAccepted);
  // COMPENSATING: the gate's pose at the instant.
  BaseMotion expect;
  e.gate().pose_at(0.0025, expect);
  const BaseMotion& b = e.base_at(0.0025);
  EXPECT_LT((b.R_wb - expect.R_wb).norm(), 1e-15);
  EXPECT_LT((b.p_wb_m - expect.p_wb_m).norm(), 1e-15);
}

// Catches: no fallback when the stream stops, a held base that moves (or is
// extrapolated), a hand-over of the wrong sign or frame, a resumption not
// reported, fallbacks not counted.
TEST(EgomotionState, AStaleStreamFallsBackAndComesBack) {
  EgomotionParams p;
  p.max_age_s = 0.05;
  Egomotion e(p);
  for (int i = 0; i <= 20; ++i) e.offer(sample(0.005 * i), 0.005 * i);
  EXPECT_EQ(e.update(0.1), EgomotionChange::kStarted);
  EXPECT_EQ(e.update(0.15), EgomotionChange::kNone);  // 50 ms: still fresh
  EXPECT_EQ(e.update(0.151), EgomotionChange::kLost);
  EXPECT_EQ(e.state(), EgomotionState::kStale);
  EXPECT_EQ(e.fallbacks(), 1U);
  const BaseMotion& newest = e.gate().newest();
  EXPECT_EQ(e.held().R_wb, newest.R_wb);
  EXPECT_EQ(e.held().p_wb_m, newest.p_wb_m);
  EXPECT_EQ(e.held().omega_w_radps, Eigen::Vector3d::Zero());
  EXPECT_EQ(e.held().v_w_mps, Eigen::Vector3d::Zero());
  EXPECT_EQ(&e.base_at(0.3), &e.held());  // STALE: held, whatever the instant
  const Eigen::Vector3d p_w(1.0, 0.5, 0.2);
  const Eigen::Vector3d dv = e.fallback_velocity_change_w(p_w);
  EXPECT_LT((dv + (newest.v_w_mps + newest.omega_w_radps.cross(p_w - newest.p_wb_m))).norm(), 1e-15);
  EXPECT_EQ(e.update(0.2), EgomotionChange::kNone);
  ASSERT_EQ(e.offer(sample(0.3), 0.3), BaseMotionVerdict::kAccepted);
  EXPECT_EQ(e.update(0.3), EgomotionChange::kResumed);
  EXPECT_EQ(e.state(), EgomotionState::kCompensating);
  EXPECT_EQ(e.fallbacks(), 1U);
}

// Catches: the estimate left in W, the prediction moved by the target's
// velocity in W instead of relative to the moving base, a lead that is not
// half a period plus the loop's delay, a non-finite delay used.
TEST(EgomotionState, IntoBaseFeedsTheBasesMotionForward) {
  EgomotionParams p;
  p.lead_loop_delay = false;
  Egomotion e(p);
  for (int i = 0; i <= 20; ++i) e.offer(sample(0.005 * i), 0.005 * i);
  e.update(0.1);
  const double T = 0.03;
  const Eigen::Vector3d p_w(1.2, 0.1, 0.3), v_w(0.0, 0.2, 0.0);
  Eigen::Vector3d est = p_w, pred = p_w + T * v_w;
  e.into_base(0.1, T, 0.01, 0.0, est, pred);
  BaseMotion b;
  e.gate().pose_at(0.1, b);
  EXPECT_LT((est - to_base(b, p_w)).norm(), 1e-12);
  EXPECT_LT((pred - (est + T * relative_velocity_b(b, p_w, v_w))).norm(), 1e-12);

  // With the lead: the base carried to t + T/2 + lag + delay; a NaN delay counts as 0.
  Egomotion lead(EgomotionParams{});
  for (int i = 0; i <= 20; ++i) lead.offer(sample(0.005 * i), 0.005 * i);
  lead.update(0.1);
  Eigen::Vector3d est1 = p_w, pred1 = p_w + T * v_w, est2 = p_w, pred2 = p_w + T * v_w;
  lead.into_base(0.1, T, 0.01, std::numeric_limits<double>::quiet_NaN(), est1, pred1);
  lead.into_base(0.1, T, 0.01, 0.0, est2, pred2);
  EXPECT_EQ(pred1, pred2);
  BaseMotion ahead = b;
  lead.gate().predict(0.1 + 0.5 * T + 0.01, ahead);
  EXPECT_LT((pred1 - (est1 + T * relative_velocity_b(ahead, p_w, v_w))).norm(), 1e-12);
}

}  // namespace
