// Tests of the comfortable-posture solver (gaze/posture.hpp): the lowest
// posture cost H0 (eq. 23) with the gaze held on a target, used to judge the
// self-motion of eq. (24) against what the geometry allows.
#include "gaze/inverse_kinematics.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/posture.hpp"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>
#include <string>

namespace {

using gaze::HeadModel;
using gaze::KinematicsData;
using gaze::PostureSolution;
using gaze::VecJ;

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

const HeadModel& head6() {
  static const HeadModel m = HeadModel::from_urdf_file(config_path("armar3_head_6dof.urdf"), "head_base", "camera");
  return m;
}
const HeadModel& head7_left() {
  static const HeadModel m =
      HeadModel::from_urdf_file(config_path("armar3_head_7dof.urdf"), "head_base", "eye_left_camera");
  return m;
}

// A target in front of the head, in the region the paper's experiment uses
// (plane x = 1.10 m, within +-0.6 m sideways, -0.2..0.5 m in height).
Eigen::Vector3d random_target(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> y(-0.6, 0.6), z(-0.2, 0.5), x(0.8, 1.5);
  return {x(rng), y(rng), z(rng)};
}

VecJ random_posture(const HeadModel& m, std::mt19937_64& rng, double fraction) {
  VecJ q(m.dof());
  for (int i = 0; i < m.dof(); ++i) {
    std::uniform_real_distribution<double> u(-0.5 * fraction, 0.5 * fraction);
    q[i] = m.joint(i).centre_rad() + u(rng) * m.joint(i).range_rad();
  }
  return q;
}

using ModelFn = const HeadModel& (*)();
class PostureOnTarget : public ::testing::TestWithParam<ModelFn> {};

TEST_P(PostureOnTarget, HoldsTheGazeAndIsTheLowestCostOfAllGazeHoldingPostures) {
  const HeadModel& m = GetParam()();
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d target = random_target(rng);
    const PostureSolution best = gaze::comfortable_posture_on_target(m, target, random_posture(m, rng, 0.3));
    ASSERT_TRUE(best.converged) << "trial " << trial << ": " << best.iterations << " iterations";
    EXPECT_LT(best.gaze_error_rad, 1e-8) << "trial " << trial;
    EXPECT_NEAR(best.cost, gaze::posture_cost(m, best.q_rad), 1e-12);
    // Other postures that hold the same gaze (closest to random references)
    // never have a lower H0.
    for (int k = 0; k < 10; ++k) {
      const PostureSolution other = gaze::posture_on_target(m, target, random_posture(m, rng, 0.6), best.q_rad);
      ASSERT_TRUE(other.converged);
      ASSERT_LT(other.gaze_error_rad, 1e-8);
      EXPECT_GE(gaze::posture_cost(m, other.q_rad), best.cost - 1e-12) << "trial " << trial << " k " << k;
    }
  }
}

TEST_P(PostureOnTarget, FirstOrderOptimality) {
  // At a constrained minimum the gradient of H0 has no component in the null
  // space of the gaze constraint: self-motion (eq. 24) would not move it.
  const HeadModel& m = GetParam()();
  std::mt19937_64 rng(11);
  KinematicsData d;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d target = random_target(rng);
    const PostureSolution best = gaze::comfortable_posture_on_target(m, target, m.centre());
    ASSERT_TRUE(best.converged);
    // Constraint Jacobian by central differences of theta^f(q) - theta(q).
    auto residual = [&](const VecJ& q) {
      gaze::forward_kinematics(m, q, d);
      const Eigen::Vector2d tf = gaze::pointing_angles(target - d.p_m);
      return Eigen::Vector2d(gaze::wrap_angle(tf[0] - d.theta_rad[0]), gaze::wrap_angle(tf[1] - d.theta_rad[1]));
    };
    Eigen::MatrixXd A(2, m.dof());
    for (int i = 0; i < m.dof(); ++i) {
      VecJ qp = best.q_rad, qm = best.q_rad;
      qp[i] += 1e-6;
      qm[i] -= 1e-6;
      A.col(i) = (residual(qp) - residual(qm)) / 2e-6;
    }
    VecJ grad;
    gaze::posture_cost_gradient(m, best.q_rad, grad);
    const Eigen::MatrixXd N = Eigen::MatrixXd::Identity(m.dof(), m.dof()) -
                              A.transpose() * (A * A.transpose()).inverse() * A;
    EXPECT_LT((N * grad).norm(), 1e-7 * std::max(1.0, grad.norm())) << "trial " << trial;
  }
}

INSTANTIATE_TEST_SUITE_P(Models, PostureOnTarget, ::testing::Values(&head6, &head7_left));

TEST(PostureOnTarget, ZeroCostWhereTheCentrePostureAlreadyLooks) {
  const HeadModel& m = head6();
  KinematicsData d;
  gaze::forward_kinematics(m, m.centre(), d);
  const Eigen::Vector3d target = d.p_m + 1.2 * d.n;
  const PostureSolution best = gaze::comfortable_posture_on_target(m, target, m.centre());
  ASSERT_TRUE(best.converged);
  EXPECT_LT(best.cost, 1e-16);
  EXPECT_LT((best.q_rad - m.centre()).norm(), 1e-7);
}

TEST(PostureOnTarget, ReferencePostureIsKeptWhenItHoldsTheGaze) {
  // With a reference that already looks at the target, the solution is the reference.
  const HeadModel& m = head6();
  std::mt19937_64 rng(3);
  KinematicsData d;
  const VecJ q_ref = random_posture(m, rng, 0.5);
  gaze::forward_kinematics(m, q_ref, d);
  const PostureSolution s = gaze::posture_on_target(m, d.p_m + 0.9 * d.n, q_ref, m.centre());
  ASSERT_TRUE(s.converged);
  EXPECT_LT((s.q_rad - q_ref).norm(), 1e-7);
  EXPECT_LT(s.cost, 1e-14);
}

TEST(PostureOnTarget, WrongSizesThrow) {
  const HeadModel& m = head6();
  EXPECT_THROW(gaze::posture_on_target(m, {1.0, 0.0, 0.0}, VecJ::Zero(5), m.centre()), std::invalid_argument);
  EXPECT_THROW(gaze::posture_on_target(m, {1.0, 0.0, 0.0}, m.centre(), VecJ::Zero(7)), std::invalid_argument);
}

}  // namespace
