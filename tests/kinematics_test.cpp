// Tests of the head kinematics of Sect. III-A: pointing angles (eqs. 1-2),
// task function (eq. 4), analytic task Jacobian (eqs. 5-6) and the geometric
// Jacobian of the camera frame.
#include "gaze/kinematics.hpp"
#include "support/random_q.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>

namespace {

using gaze::HeadModel;
using gaze::KinematicsData;
using gaze::VecJ;
using gaze::testing::random_q;  // uniform in the joint ranges

constexpr double kPi = std::numbers::pi;

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

HeadModel load_6dof() { return HeadModel::from_urdf_file(config_path("armar3_head_6dof.urdf"), "head_base", "camera"); }
HeadModel load_7dof_left() {
  return HeadModel::from_urdf_file(config_path("armar3_head_7dof.urdf"), "head_base", "eye_left_camera");
}

Eigen::Vector2d theta_of(const HeadModel& model, const VecJ& q) {
  KinematicsData d;
  gaze::forward_kinematics(model, q, d);
  return d.theta_rad;
}

Eigen::Vector3d p_of(const HeadModel& model, const VecJ& q) {
  KinematicsData d;
  gaze::forward_kinematics(model, q, d);
  return d.p_m;
}

// ---------------------------------------------------------------------------
// Eqs. (1)-(2): pointing angles <-> direction
// ---------------------------------------------------------------------------

TEST(PointingAngles, RoundTripOverTheOpenDomain) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-kPi / 2, kPi / 2);
  for (int k = 0; k < 10000; ++k) {
    Eigen::Vector2d theta(u(rng), u(rng));
    // Keep strictly inside (-pi/2, pi/2), where eq. (1) is invertible.
    theta = theta.cwiseMax(-kPi / 2 + 1e-6).cwiseMin(kPi / 2 - 1e-6);
    const Eigen::Vector3d g = gaze::direction_from_angles(theta);
    ASSERT_NEAR(g.norm(), 1.0, 1e-14);
    const Eigen::Vector2d back = gaze::pointing_angles(g);
    ASSERT_NEAR(back[0], theta[0], 1e-12) << theta.transpose();
    ASSERT_NEAR(back[1], theta[1], 1e-12) << theta.transpose();
    // And the other way round: the direction of the recovered angles is g.
    ASSERT_LT((gaze::direction_from_angles(back) - g).norm(), 1e-12);
  }
}

TEST(PointingAngles, KnownDirections) {
  // Eq. (1) at hand-picked angles.
  EXPECT_LT((gaze::direction_from_angles({0.0, 0.0}) - Eigen::Vector3d::UnitX()).norm(), 1e-15);
  EXPECT_LT((gaze::direction_from_angles({kPi / 2, 0.0}) - Eigen::Vector3d::UnitY()).norm(), 1e-15);
  EXPECT_LT((gaze::direction_from_angles({0.0, kPi / 2}) - Eigen::Vector3d::UnitZ()).norm(), 1e-15);
  // Eq. (2): 45 deg left, 45 deg up.
  const Eigen::Vector2d t = gaze::pointing_angles({1.0, 1.0, std::sqrt(2.0)});
  EXPECT_NEAR(t[0], kPi / 4, 1e-15);
  EXPECT_NEAR(t[1], kPi / 4, 1e-15);
  // Straight down: tilt -pi/2.
  EXPECT_NEAR(gaze::pointing_angles({0.0, 0.0, -1.0})[1], -kPi / 2, 1e-15);
}

TEST(PointingAngles, ScaleInvariant) {
  // Eq. (2) uses g / |g|: any positive scale gives the same angles.
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> s(-6.0, 6.0);
  for (int k = 0; k < 5000; ++k) {
    const Eigen::Vector3d g(u(rng), u(rng), u(rng));
    if (g.norm() < 1e-3) continue;
    const double scale = std::pow(10.0, s(rng));
    const Eigen::Vector2d a = gaze::pointing_angles(scale * g);
    const Eigen::Vector2d b = gaze::pointing_angles(g.normalized());
    ASSERT_NEAR(a[0], b[0], 1e-12);
    ASSERT_NEAR(a[1], b[1], 1e-12);
  }
}

TEST(WrapAngle, WrapsIntoHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(gaze::wrap_angle(0.0), 0.0);
  EXPECT_DOUBLE_EQ(gaze::wrap_angle(1.0), 1.0);
  EXPECT_DOUBLE_EQ(gaze::wrap_angle(-1.0), -1.0);
  EXPECT_NEAR(gaze::wrap_angle(kPi), kPi, 1e-15);    // pi stays pi
  EXPECT_NEAR(gaze::wrap_angle(-kPi), kPi, 1e-15);   // -pi maps to pi: interval (-pi, pi]
  EXPECT_NEAR(gaze::wrap_angle(3 * kPi), kPi, 1e-14);
  EXPECT_NEAR(gaze::wrap_angle(2 * kPi + 0.1), 0.1, 1e-14);
  EXPECT_NEAR(gaze::wrap_angle(-2 * kPi - 0.1), -0.1, 1e-14);
  EXPECT_NEAR(gaze::wrap_angle(kPi + 0.1), -kPi + 0.1, 1e-14);
  EXPECT_NEAR(gaze::wrap_angle(-kPi - 0.1), kPi - 0.1, 1e-14);
  EXPECT_NEAR(gaze::wrap_angle(100.0), 100.0 - 32 * kPi, 1e-12);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  for (int k = 0; k < 10000; ++k) {
    const double a = u(rng);
    const double w = gaze::wrap_angle(a);
    ASSERT_GT(w, -kPi);
    ASSERT_LE(w, kPi);
    const double turns = (a - w) / (2 * kPi);
    ASSERT_NEAR(turns, std::round(turns), 1e-12);
  }
}

// ---------------------------------------------------------------------------
// Eqs. (5)-(6): analytic task Jacobian against finite differences of f(q)
// ---------------------------------------------------------------------------

void check_task_jacobian_against_fd(const HeadModel& model, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double h = 1e-6;
  int checked = 0;
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    const VecJ q = random_q(model, rng);
    KinematicsData d;
    gaze::kinematics(model, q, d);
    ASSERT_EQ(d.J.cols(), model.dof());
    // Within 0.1 of the tilt singularity the central difference itself loses
    // accuracy (pan curvature ~ 1/rho^3); the singularity has its own test.
    if (std::hypot(d.n.x(), d.n.y()) < 0.1) continue;
    ++checked;
    for (int j = 0; j < model.dof(); ++j) {
      VecJ qp = q, qm = q;
      qp[j] += h;
      qm[j] -= h;
      const Eigen::Vector2d tp = theta_of(model, qp), tm = theta_of(model, qm);
      const Eigen::Vector2d fd(gaze::wrap_angle(tp[0] - tm[0]) / (2 * h), (tp[1] - tm[1]) / (2 * h));
      const double err = (fd - d.J.col(j)).cwiseAbs().maxCoeff();
      worst = std::max(worst, err);
      ASSERT_LT(err, 1e-6) << "sample " << k << " joint " << j << " q = " << q.transpose() << "\nfd = " << fd.transpose()
                           << "\nJ  = " << d.J.col(j).transpose();
    }
  }
  EXPECT_GT(checked, 900);  // the singular neighbourhood is small
  ::testing::Test::RecordProperty("worst_abs_error", std::to_string(worst));
}

TEST(TaskJacobian, MatchesFiniteDifferences6Dof) { check_task_jacobian_against_fd(load_6dof(), 42); }

TEST(TaskJacobian, MatchesFiniteDifferences7DofLeftCamera) { check_task_jacobian_against_fd(load_7dof_left(), 43); }

TEST(TaskJacobian, AtZeroPostureNeckYawAndEyePanMovePan) {
  // At q = 0 (n = +x): the yaw axis is -z (positive = right) and the eye pan
  // axis is +z (positive = left), so d pan / d q3 = -1 and d pan / d q6 = +1;
  // the pitch axes (q1 +y down, q4 -y up, q5 +y down) move only the tilt.
  const HeadModel m = load_6dof();
  KinematicsData d;
  gaze::kinematics(m, VecJ::Zero(6), d);
  EXPECT_NEAR(d.J(0, 2), -1.0, 1e-12);
  EXPECT_NEAR(d.J(0, 5), 1.0, 1e-12);
  EXPECT_NEAR(d.J(1, 0), -1.0, 1e-12);
  EXPECT_NEAR(d.J(1, 3), 1.0, 1e-12);
  EXPECT_NEAR(d.J(1, 4), -1.0, 1e-12);
  EXPECT_NEAR(d.J(0, 0), 0.0, 1e-12);
  EXPECT_NEAR(d.J(1, 2), 0.0, 1e-12);
  EXPECT_NEAR(d.J.row(1)(1), 0.0, 1e-12);  // roll about the pointing axis: no tilt change
  EXPECT_NEAR(d.J.row(0)(1), 0.0, 1e-12);
}

// ---------------------------------------------------------------------------
// Geometric Jacobian: linear part = dp/dq, angular part = joint axes
// ---------------------------------------------------------------------------

void check_geometric_jacobian(const HeadModel& model, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double h = 1e-6;
  for (int k = 0; k < 1000; ++k) {
    const VecJ q = random_q(model, rng);
    KinematicsData d;
    gaze::forward_kinematics(model, q, d);
    const auto jg = gaze::geometric_jacobian(model, d);
    ASSERT_EQ(jg.cols(), model.dof());
    for (int j = 0; j < model.dof(); ++j) {
      VecJ qp = q, qm = q;
      qp[j] += h;
      qm[j] -= h;
      const Eigen::Vector3d fd = (p_of(model, qp) - p_of(model, qm)) / (2 * h);
      ASSERT_LT((fd - jg.col(j).head<3>()).norm(), 1e-8) << "sample " << k << " joint " << j;
      // Angular part: R(q+h) R(q-h)^T = exp(2h [w]x).
      KinematicsData dp, dm;
      gaze::forward_kinematics(model, qp, dp);
      gaze::forward_kinematics(model, qm, dm);
      const Eigen::AngleAxisd aa(dp.T_base_cam.linear() * dm.T_base_cam.linear().transpose());
      const Eigen::Vector3d w_fd = aa.axis() * aa.angle() / (2 * h);
      ASSERT_LT((w_fd - jg.col(j).tail<3>()).norm(), 1e-6) << "sample " << k << " joint " << j;
      // dn/dq = w x n, which the task Jacobian is built on.
      const Eigen::Vector3d dn_fd = (dp.n - dm.n) / (2 * h);
      ASSERT_LT((dn_fd - jg.col(j).tail<3>().cross(d.n)).norm(), 1e-8);
    }
  }
}

TEST(GeometricJacobian, LinearPartMatchesFiniteDifferences6Dof) { check_geometric_jacobian(load_6dof(), 5); }

TEST(GeometricJacobian, LinearPartMatchesFiniteDifferences7DofLeftCamera) {
  check_geometric_jacobian(load_7dof_left(), 6);
}

// ---------------------------------------------------------------------------
// Tilt singularity (|n_xy| -> 0, theta_tilt = +-pi/2, excluded by eq. 1)
// ---------------------------------------------------------------------------

/// One joint about +y: q = -pi/2 points the camera straight up.
HeadModel pitch_only_model() {
  gaze::Joint j;
  j.name = "pitch";
  j.axis = Eigen::Vector3d::UnitY();
  j.q_min_rad = -2.0;
  j.q_max_rad = 2.0;
  j.qd_max_radps = 1.0;
  gaze::Joint yaw;
  yaw.name = "yaw";
  yaw.axis = Eigen::Vector3d::UnitZ();
  yaw.q_min_rad = -2.0;
  yaw.q_max_rad = 2.0;
  yaw.qd_max_radps = 1.0;
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();
  tip.translation() = Eigen::Vector3d(0.02, 0.0, 0.0);
  // Yaw first, then pitch: at pitch = -pi/2 the yaw axis is parallel to n.
  return HeadModel({yaw, j}, tip, "pitch_only");
}

TEST(TaskJacobian, FiniteAtTheTiltSingularity) {
  const HeadModel m = pitch_only_model();
  for (const double eps : {0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3}) {
    VecJ q(2);
    q << 0.3, -kPi / 2 + eps;
    KinematicsData d;
    gaze::kinematics(m, q, d);
    EXPECT_NEAR(d.n.z(), 1.0, 1e-6);
    ASSERT_TRUE(d.J.allFinite()) << "eps = " << eps << "\n" << d.J;
    ASSERT_TRUE(d.theta_rad.allFinite());
    // The pan row is bounded by |dn| / min_horizontal_norm (1e-6 default).
    EXPECT_LE(d.J.cwiseAbs().maxCoeff(), 1.0 / 1e-6 * (1.0 + 1e-9)) << "eps = " << eps;
    // The tilt row is bounded too (|d tilt / d n| = 1 for a unit n), and it is
    // exact once |n_xy| exceeds the bound: d tilt / d pitch = -1 (pitch positive = down).
    EXPECT_LE(d.J.row(1).cwiseAbs().maxCoeff(), 1.0 + 1e-9) << "eps = " << eps;
    if (eps >= 1e-3) {
      EXPECT_NEAR(d.J(1, 1), -1.0, 1e-6) << "eps = " << eps;
    }
  }
}

TEST(TaskJacobian, FiniteWhenTheArmarHeadLooksStraightUp) {
  // q1 = -15 deg (up), q4 = +45 deg (up), q5 = -30 deg (up): 90 deg up in total.
  const HeadModel m = load_6dof();
  VecJ q = VecJ::Zero(6);
  const double deg = kPi / 180.0;
  q[0] = -15 * deg;
  q[3] = 45 * deg;
  q[4] = -30 * deg;
  KinematicsData d;
  gaze::kinematics(m, q, d);
  EXPECT_NEAR(d.n.z(), 1.0, 1e-12);
  EXPECT_TRUE(d.J.allFinite()) << d.J;
  EXPECT_TRUE(d.theta_rad.allFinite());
  EXPECT_NEAR(d.theta_rad[1], kPi / 2, 1e-7);
  EXPECT_LE(d.J.cwiseAbs().maxCoeff(), 1.0 / 1e-6 * (1.0 + 1e-9));
  // A custom bound is honoured too.
  gaze::task_jacobian(m, d, 1e-2);
  EXPECT_TRUE(d.J.allFinite());
  EXPECT_LE(d.J.row(0).cwiseAbs().maxCoeff(), 1.0 / 1e-2 * (1.0 + 1e-9));
}

}  // namespace
