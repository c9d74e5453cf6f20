// Tests of the whole estimation-and-control step (Fig. 3) and its
// supervision: no joint state, no target yet, tracking, coasting on the
// prediction, target lost, re-acquisition.
#include "gaze/gaze_controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

namespace {

using gaze::CycleInput;
using gaze::CycleOutput;
using gaze::GazeController;
using gaze::GazeControllerParams;
using gaze::GazeStatus;
using gaze::HeadModel;
using gaze::Measurement;
using gaze::VecJ;

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

const HeadModel& head() {
  static const HeadModel m =
      HeadModel::from_urdf_file(config_path("armar3_head_6dof.urdf"), "head_base", "camera");
  return m;
}

GazeControllerParams params() {
  GazeControllerParams p;
  p.ik.priority = VecJ(6);
  p.ik.priority << 4, 4, 4, 3, 1, 1;
  return p;
}

// A static target up and to the left of the straight-ahead gaze.
const Eigen::Vector3d kTarget(1.1, 0.3, 0.35);

Measurement meas(double t_s, uint64_t seq, const Eigen::Vector3d& p = kTarget) {
  Measurement m;
  m.capture_time_s = t_s;
  m.seq = seq;
  m.p_m = p;
  return m;
}

CycleInput input(double t_s, const VecJ& q, bool valid = true) {
  CycleInput in;
  in.t_s = t_s;
  in.q_rad = q;
  in.joint_state_valid = valid;
  return in;
}

bool is_zero(const VecJ& v) { return v.size() == 6 && v.cwiseAbs().maxCoeff() == 0.0; }

/// Pointing error (pan, tilt) of the camera at q toward p (eq. 12's dtheta).
Eigen::Vector2d pointing_error(const VecJ& q, const Eigen::Vector3d& p) {
  gaze::KinematicsData d;
  gaze::forward_kinematics(head(), q, d);
  const Eigen::Vector2d theta_f = gaze::pointing_angles(p - d.p_m);
  return {gaze::wrap_angle(theta_f[0] - d.theta_rad[0]), theta_f[1] - d.theta_rad[1]};
}

TEST(GazeController, NoJointStateMeansNoMotion) {
  GazeController c(head(), params());
  // Give it a target so that a valid state would produce motion.
  ASSERT_EQ(c.add_measurement(meas(0.0, 1), 0.04), gaze::MeasurementVerdict::kFused);
  const VecJ q0 = VecJ::Zero(6);
  const CycleOutput& ok = c.step(input(0.06, q0));
  ASSERT_EQ(ok.status, GazeStatus::kTracking);
  ASSERT_GT(ok.qd_cmd_radps.norm(), 0.0);

  // joint_state_valid = false
  const CycleOutput& invalid = c.step(input(0.09, q0, false));
  EXPECT_EQ(invalid.status, GazeStatus::kNoJointState);
  EXPECT_TRUE(is_zero(invalid.qd_cmd_radps)) << invalid.qd_cmd_radps.transpose();
  // NaN in q
  VecJ qnan = q0;
  qnan[3] = std::numeric_limits<double>::quiet_NaN();
  const CycleOutput& nan = c.step(input(0.12, qnan));
  EXPECT_EQ(nan.status, GazeStatus::kNoJointState);
  EXPECT_TRUE(is_zero(nan.qd_cmd_radps));
  // Infinity in q
  VecJ qinf = q0;
  qinf[0] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(c.step(input(0.12, qinf)).status, GazeStatus::kNoJointState);
  EXPECT_TRUE(is_zero(c.last().qd_cmd_radps));
  // Wrong size
  const CycleOutput& small = c.step(input(0.15, VecJ::Zero(5)));
  EXPECT_EQ(small.status, GazeStatus::kNoJointState);
  EXPECT_TRUE(is_zero(small.qd_cmd_radps));
  EXPECT_EQ(c.step(input(0.15, VecJ())).status, GazeStatus::kNoJointState);
  // Valid again: motion again.
  ASSERT_EQ(c.add_measurement(meas(0.10, 2), 0.15), gaze::MeasurementVerdict::kFused);
  const CycleOutput& back = c.step(input(0.18, q0));
  EXPECT_EQ(back.status, GazeStatus::kTracking);
  EXPECT_GT(back.qd_cmd_radps.norm(), 0.0);
}

TEST(GazeController, WaitsForTheFirstObservation) {
  GazeController c(head(), params());
  for (int k = 0; k < 10; ++k) {
    const CycleOutput& out = c.step(input(0.03 * k, VecJ::Zero(6)));
    EXPECT_EQ(out.status, GazeStatus::kWaitingForTarget);
    EXPECT_TRUE(is_zero(out.qd_cmd_radps));
  }
  // A rejected observation does not start tracking either.
  EXPECT_EQ(c.add_measurement(meas(0.3, 1, {std::nan(""), 0, 0}), 0.3), gaze::MeasurementVerdict::kRejectedNotFinite);
  EXPECT_EQ(c.step(input(0.33, VecJ::Zero(6))).status, GazeStatus::kWaitingForTarget);
}

/// Closed loop on a static target with the head following the command
/// exactly (q += qd T). Checks every tracking cycle while the pointing error is
/// above `shrink_above_rad`: the command is nonzero and toward the target, and
/// the pan error and the error norm shrink over the period. Returns the final error.
Eigen::Vector2d track_static_target(const GazeControllerParams& p, double shrink_above_rad, int cycles) {
  GazeController c(head(), p);
  const double T = c.params().control.period_s;
  VecJ q = VecJ::Zero(6);
  uint64_t seq = 0;
  double next_capture = 0.007;
  const double latency = 0.040;
  Eigen::Vector2d err = pointing_error(q, kTarget);
  EXPECT_GT(std::abs(err[0]), 0.1);  // starts well off target
  EXPECT_GT(std::abs(err[1]), 0.05);
  int checked = 0;
  for (int k = 0; k < cycles; ++k) {
    const double t = k * T;
    while (next_capture + latency <= t) {
      c.add_measurement(meas(next_capture, ++seq), t);
      next_capture += 0.050;
    }
    const CycleOutput& out = c.step(input(t, q));
    if (seq == 0) {
      EXPECT_EQ(out.status, GazeStatus::kWaitingForTarget);
      EXPECT_TRUE(is_zero(out.qd_cmd_radps));
      continue;
    }
    EXPECT_EQ(out.status, GazeStatus::kTracking) << "t = " << t;
    EXPECT_EQ(out.qd_cmd_radps.size(), 6);
    EXPECT_TRUE(out.qd_cmd_radps.allFinite());
    const Eigen::Vector2d before = pointing_error(q, kTarget);
    const Eigen::Vector2d theta_dot = c.kinematics_data().J * out.qd_cmd_radps;
    q += out.qd_cmd_radps * T;  // the head follows the command for one period
    const Eigen::Vector2d after = pointing_error(q, kTarget);
    if (std::abs(before[0]) > shrink_above_rad) {
      ++checked;
      EXPECT_GT(out.qd_cmd_radps.norm(), 0.0);
      EXPECT_GT(theta_dot[0] * before[0], 0.0) << "t = " << t;            // toward the target
      EXPECT_LT(std::abs(after[0]), std::abs(before[0])) << "t = " << t;  // the pan error shrinks
      EXPECT_LT(after.norm(), before.norm()) << "t = " << t;
    }
    err = after;
  }
  EXPECT_GT(checked, 5);
  for (int i = 0; i < 6; ++i) {
    EXPECT_GE(q[i], head().joint(i).q_min_rad);
    EXPECT_LE(q[i], head().joint(i).q_max_rad);
  }
  return err;
}

TEST(GazeController, TracksAndReducesThePointingError) {
  // Full controller (weighted IK, self-motion). Once on target the self-motion
  // (eq. 24) moves the camera centre: J only covers the orientation of n, so
  // the parallax changes theta^f by ~1 mrad, which the feedback then removes.
  // The error must shrink every period while it is above 5 mrad.
  const Eigen::Vector2d err = track_static_target(params(), 0.005, 200);
  EXPECT_LT(err.norm(), 0.003);  // on target after 6 s
}

TEST(GazeController, TracksMonotonicallyWithoutSelfMotion) {
  GazeControllerParams p = params();
  p.ik.self_motion = false;
  const Eigen::Vector2d err = track_static_target(p, 2e-4, 200);
  EXPECT_LT(err.norm(), 2e-4);
}

TEST(GazeController, CoastsThenLosesThenReacquiresTheTarget) {
  const GazeControllerParams p = params();
  GazeController c(head(), p);
  const double T = p.control.period_s;
  const VecJ q = VecJ::Zero(6);  // kept still so the error stays
  uint64_t seq = 0;
  double last_capture = 0.0;
  // Observations every 50 ms (40 ms latency) until t = 1 s.
  double next_capture = 0.007;
  int k = 0;
  for (; k * T <= 1.0; ++k) {
    const double t = k * T;
    while (next_capture + 0.040 <= t) {
      c.add_measurement(meas(next_capture, ++seq), t);
      last_capture = next_capture;
      next_capture += 0.050;
    }
    if (seq > 0) {
      EXPECT_EQ(c.step(input(t, q)).status, GazeStatus::kTracking) << "t = " << t;
    }
  }
  // No more observations.
  bool saw_coasting = false, saw_lost = false;
  for (; k * T <= 2.0; ++k) {
    const double t = k * T;
    const CycleOutput& out = c.step(input(t, q));
    const double age = t - last_capture;
    EXPECT_NEAR(out.observation_age_s, age, 1e-12);
    if (age <= p.supervisor.stale_after_s) {
      EXPECT_EQ(out.status, GazeStatus::kTracking) << "age = " << age;
    } else if (age <= p.supervisor.coast_s && !saw_lost) {
      EXPECT_EQ(out.status, GazeStatus::kCoasting) << "age = " << age;
      EXPECT_TRUE(out.qd_cmd_radps.allFinite());
      EXPECT_GT(out.qd_cmd_radps.norm(), 0.0);  // still following the prediction
      saw_coasting = true;
    } else {
      EXPECT_EQ(out.status, GazeStatus::kTargetLost) << "age = " << age;
      EXPECT_TRUE(is_zero(out.qd_cmd_radps)) << out.qd_cmd_radps.transpose();
      saw_lost = true;
    }
  }
  EXPECT_TRUE(saw_coasting);
  EXPECT_TRUE(saw_lost);
  EXPECT_EQ(c.last().status, GazeStatus::kTargetLost);
  // New observations: tracking again.
  const double t_new = k * T;
  ASSERT_EQ(c.add_measurement(meas(t_new - 0.04, ++seq), t_new), gaze::MeasurementVerdict::kFused);
  const CycleOutput& again = c.step(input(t_new, q));
  EXPECT_EQ(again.status, GazeStatus::kTracking);
  EXPECT_GT(again.qd_cmd_radps.norm(), 0.0);
  EXPECT_NEAR(again.observation_age_s, 0.04, 1e-12);
}

TEST(GazeController, ObservationAgeKeepsGrowingWhenLost) {
  // observation_age_s is "t_k minus the capture time of the newest fused
  // observation" in every status, also after the filter was reset.
  GazeController c(head(), params());
  const VecJ q = VecJ::Zero(6);
  ASSERT_EQ(c.add_measurement(meas(0.0, 1), 0.04), gaze::MeasurementVerdict::kFused);
  EXPECT_EQ(c.step(input(0.06, q)).status, GazeStatus::kTracking);
  EXPECT_EQ(c.step(input(0.50, q)).status, GazeStatus::kTargetLost);
  EXPECT_NEAR(c.last().observation_age_s, 0.50, 1e-12);
  EXPECT_EQ(c.step(input(2.00, q)).status, GazeStatus::kTargetLost);
  EXPECT_NEAR(c.last().observation_age_s, 2.00, 1e-12);
}

TEST(GazeController, StatusNamesAndDescriptions) {
  for (const GazeStatus s : {GazeStatus::kWaitingForTarget, GazeStatus::kTracking, GazeStatus::kCoasting,
                             GazeStatus::kTargetLost, GazeStatus::kNoJointState}) {
    EXPECT_STRNE(gaze::to_string(s), "UNKNOWN");
    EXPECT_GT(std::string(gaze::describe(s)).size(), 10u);
  }
  EXPECT_STREQ(gaze::to_string(GazeStatus::kCoasting), "COASTING");
}

}  // namespace
