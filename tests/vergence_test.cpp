// The two-eye head (config/armar3_head_7dof.urdf) and its fixation task:
// the model against the two 6-joint chains of the same file, the 3-row task
// Jacobian against central finite differences, and the vergence geometry
// (both optical axes through the target) analytically and after a solver.
#include "gaze/inverse_kinematics.hpp"
#include "gaze/vergence.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

namespace {

using gaze::VecJ;

const std::string kUrdf = std::string(GAZE_SOURCE_DIR) + "/config/armar3_head_7dof.urdf";

gaze::HeadModel two_eyes() {
  return gaze::HeadModel::from_urdf_file_two_eyes(kUrdf, "head_base", "eye_left_camera", "eye_right_camera");
}

VecJ random_q(const gaze::HeadModel& m, std::mt19937_64& rng, double fraction = 0.9) {
  VecJ q(m.dof());
  for (int i = 0; i < m.dof(); ++i) {
    const gaze::Joint& j = m.joint(i);
    std::uniform_real_distribution<double> u(j.centre_rad() - 0.5 * fraction * j.range_rad(),
                                             j.centre_rad() + 0.5 * fraction * j.range_rad());
    q[i] = u(rng);
  }
  return q;
}

// The 3-row task function f(q) = (pan, tilt of the left camera, vergence).
Eigen::Vector3d task(const gaze::HeadModel& m, const VecJ& q) {
  gaze::KinematicsData d;
  gaze::forward_kinematics(m, q, d);
  return {d.theta_rad[0], d.theta_rad[1], gaze::vergence_angle(m, q)};
}

TEST(TwoEyeHead, JointOrderIsNeckTiltLeftPanRightPan) {
  const gaze::HeadModel m = two_eyes();
  ASSERT_EQ(m.dof(), 7);
  EXPECT_EQ(m.chain_dof(), 6);
  EXPECT_TRUE(m.two_eyes());
  const char* names[] = {"neck_1_pitch", "neck_2_roll", "neck_3_yaw", "head_tilt", "eye_tilt", "eye_left_pan", "eye_right_pan"};
  for (int i = 0; i < 7; ++i) EXPECT_EQ(m.joint(i).name, names[i]) << i;
  EXPECT_EQ(m.main_pan_index(), 5);
  EXPECT_EQ(m.second_pan_index(), 6);
  EXPECT_EQ(m.second_eye().parent, 4);
  EXPECT_EQ(m.second_eye().camera_link, "eye_right_camera");
  // Both eyes' optical axes cross their pan axes on the pan axis origin here.
  EXPECT_LT(m.eye_geometry(0).o_m.norm(), 1e-12);
  EXPECT_LT((m.eye_geometry(1).d - Eigen::Vector3d::UnitX()).norm(), 1e-12);
}

TEST(TwoEyeHead, EachCameraMatchesItsOwnSixJointChain) {
  const gaze::HeadModel m = two_eyes();
  const gaze::HeadModel left = gaze::HeadModel::from_urdf_file(kUrdf, "head_base", "eye_left_camera");
  const gaze::HeadModel right = gaze::HeadModel::from_urdf_file(kUrdf, "head_base", "eye_right_camera");
  std::mt19937_64 rng(7);
  for (int k = 0; k < 200; ++k) {
    const VecJ q = random_q(m, rng, 1.0);
    VecJ ql = q.head(6), qr = q.head(6);
    qr[5] = q[6];
    gaze::KinematicsData d, dl, dr;
    gaze::kinematics(m, q, d);
    gaze::kinematics(left, ql, dl);
    gaze::kinematics(right, qr, dr);
    EXPECT_LT((d.T_base_cam.matrix() - dl.T_base_cam.matrix()).norm(), 1e-12);
    EXPECT_LT((d.T_base_cam2.matrix() - dr.T_base_cam.matrix()).norm(), 1e-12);
    // The main camera's task Jacobian is the left chain's, plus a zero column for the right pan.
    EXPECT_LT((d.J.leftCols(6) - dl.J).norm(), 1e-12);
    EXPECT_EQ(d.J.col(6).norm(), 0.0);
  }
}

TEST(TwoEyeHead, FixationJacobianMatchesCentralDifferences) {
  const gaze::HeadModel m = two_eyes();
  std::mt19937_64 rng(12);
  const double h = 1e-6;
  double worst = 0.0;
  for (int k = 0; k < 500; ++k) {
    const VecJ q = random_q(m, rng);
    gaze::KinematicsData d;
    gaze::kinematics(m, q, d);
    gaze::FixationJacobian J3;
    gaze::fixation_jacobian(m, d, J3);
    ASSERT_EQ(J3.rows(), 3);
    ASSERT_EQ(J3.cols(), 7);
    for (int j = 0; j < 7; ++j) {
      VecJ qp = q, qm = q;
      qp[j] += h;
      qm[j] -= h;
      Eigen::Vector3d fd = (task(m, qp) - task(m, qm)) / (2.0 * h);
      fd[0] = gaze::wrap_angle(task(m, qp)[0] - task(m, qm)[0]) / (2.0 * h);
      worst = std::max(worst, (fd - J3.col(j)).cwiseAbs().maxCoeff());
      ASSERT_LT((fd - J3.col(j)).cwiseAbs().maxCoeff(), 1e-6) << "q " << q.transpose() << " joint " << j;
    }
  }
  EXPECT_LT(worst, 1e-6);
}

// The second camera's axis moves with the branch: d n2 / d q_j = omega_j x n2
// for the shared joints and the right pan, 0 for the left pan.
TEST(TwoEyeHead, SecondCameraAxisDerivativeFollowsItsBranch) {
  const gaze::HeadModel m = two_eyes();
  std::mt19937_64 rng(3);
  const double h = 1e-6;
  for (int k = 0; k < 200; ++k) {
    const VecJ q = random_q(m, rng);
    gaze::KinematicsData d;
    gaze::forward_kinematics(m, q, d);
    for (int j = 0; j < 7; ++j) {
      VecJ qp = q, qm = q;
      qp[j] += h;
      qm[j] -= h;
      gaze::KinematicsData dp, dm;
      gaze::forward_kinematics(m, qp, dp);
      gaze::forward_kinematics(m, qm, dm);
      const Eigen::Vector3d fd = (dp.n2 - dm.n2) / (2.0 * h);
      const Eigen::Vector3d an = j == 5 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(d.axis_base[static_cast<size_t>(j)].cross(d.n2));
      ASSERT_LT((fd - an).norm(), 1e-7) << "joint " << j;
    }
  }
}

// With the left eye on a target, the right eye's fixation pan puts its axis
// through the target too, exactly: both axes sweep the plane of the common tilt.
TEST(Vergence, FixationPanPutsBothAxesThroughTheTarget) {
  const gaze::HeadModel m = two_eyes();
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> depth(0.3, 2.5);
  int checked = 0;
  for (int k = 0; k < 2000; ++k) {
    VecJ q = random_q(m, rng);
    gaze::KinematicsData d;
    gaze::forward_kinematics(m, q, d);
    const Eigen::Vector3d target = d.p_m + depth(rng) * d.n;  // on the left axis
    EXPECT_NEAR(gaze::fixation_pan(m, d, 0, target), q[5], 1e-9);
    const double pan_r = gaze::fixation_pan(m, d, 1, target);
    const gaze::Joint& jr = m.joint(6);
    if (pan_r < jr.q_min_rad || pan_r > jr.q_max_rad) continue;  // not reachable by this eye
    q[6] = pan_r;
    gaze::forward_kinematics(m, q, d);
    const gaze::EyeErrors e = gaze::eye_errors(m, d, q, target);
    ASSERT_LT(e.main_rad, 1e-9);
    ASSERT_LT(e.second_rad, 1e-9) << "target " << target.transpose();
    ASSERT_LT(std::abs(e.vergence_rad), 1e-12);
    ++checked;
  }
  EXPECT_GT(checked, 1000);
}

// Closer targets need more vergence; a target straight ahead on the
// mid-plane is fixated symmetrically (q_left = -q_right).
TEST(Vergence, DemandGrowsAsTheTargetApproaches) {
  const gaze::HeadModel m = two_eyes();
  const VecJ q = VecJ::Zero(7);
  gaze::KinematicsData d;
  gaze::forward_kinematics(m, q, d);
  const Eigen::Vector3d mid = 0.5 * (d.T_base_pan[0].translation() + d.T_base_pan[1].translation());
  double last = 0.0;
  for (double z : {2.5, 1.5, 1.0, 0.5, 0.3}) {
    const Eigen::Vector3d t = mid + Eigen::Vector3d(z, 0.0, 0.0);
    const double g = gaze::vergence_demand(m, d, t);
    EXPECT_GT(g, last) << z;
    EXPECT_NEAR(g, 2.0 * std::atan2(0.0465, z), 1e-12) << z;
    EXPECT_NEAR(gaze::fixation_pan(m, d, 0, t), -gaze::fixation_pan(m, d, 1, t), 1e-12);
    last = g;
  }
}

// For random reachable targets the 3-row task solved by Gauss-Newton with the
// damped pseudoinverse (the IK's) from the centre posture fixates the target
// with both eyes.
TEST(Vergence, SolverConvergesWithBothAxesOnRandomTargets) {
  const gaze::HeadModel m = two_eyes();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> depth(0.3, 2.5);
  int solved = 0;
  for (int k = 0; k < 300; ++k) {
    // A target that some posture well inside the limits fixates.
    VecJ q_true = random_q(m, rng, 0.6);
    gaze::KinematicsData d;
    gaze::forward_kinematics(m, q_true, d);
    const Eigen::Vector3d target = d.p_m + depth(rng) * d.n;
    q_true[6] = gaze::fixation_pan(m, d, 1, target);
    if (std::abs(q_true[6]) > 0.9 * m.joint(6).q_max_rad) continue;
    VecJ q = m.centre();
    for (int it = 0; it < 200; ++it) {
      gaze::kinematics(m, q, d);
      const Eigen::Vector2d th = gaze::pointing_angles(target - d.p_m);
      const Eigen::Vector3d e(gaze::wrap_angle(th[0] - d.theta_rad[0]), th[1] - d.theta_rad[1],
                              gaze::vergence_demand(m, d, target) - gaze::vergence_angle(m, q));
      if (e.norm() < 1e-12) break;
      gaze::FixationJacobian J3;
      gaze::fixation_jacobian(m, d, J3);
      gaze::FixationJacobianPinv pinv;
      gaze::damped_pinv(J3, 0.01, 0.02, pinv);
      VecJ dq = pinv * e;
      if (dq.norm() > 0.2) dq *= 0.2 / dq.norm();
      q += dq;
    }
    gaze::forward_kinematics(m, q, d);
    const gaze::EyeErrors e = gaze::eye_errors(m, d, q, target);
    ASSERT_LT(e.main_rad, 1e-8) << "target " << target.transpose();
    ASSERT_LT(e.second_rad, 1e-8) << "target " << target.transpose();
    ++solved;
  }
  EXPECT_GT(solved, 200);
}

TEST(Vergence, ThreeRowPseudoinverseIsExactAwayFromSingularities) {
  const gaze::HeadModel m = two_eyes();
  std::mt19937_64 rng(9);
  for (int k = 0; k < 100; ++k) {
    const VecJ q = random_q(m, rng, 0.8);
    gaze::KinematicsData d;
    gaze::kinematics(m, q, d);
    gaze::FixationJacobian J3;
    gaze::fixation_jacobian(m, d, J3);
    gaze::FixationJacobianPinv pinv;
    const double smin = gaze::damped_pinv(J3, 0.1, 0.1, pinv);
    ASSERT_GT(smin, 0.1);
    EXPECT_LT((J3 * pinv - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  }
}

// The 3-row IK step: the weighted pseudoinverse solves the task, the
// self-motion stays in its null space (both eyes keep the target), and a
// locked right pan is held exactly.
TEST(Vergence, ThreeRowIkSolvesTheTaskAndSelfMotionKeepsIt) {
  const gaze::HeadModel m = two_eyes();
  gaze::IkParams p;
  p.priority = VecJ(7);
  p.priority << 4, 4, 4, 3, 1, 1, 1;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int k = 0; k < 200; ++k) {
    gaze::InverseKinematics ik(m, p);
    const VecJ q = random_q(m, rng, 0.6);
    gaze::KinematicsData d;
    gaze::kinematics(m, q, d);
    gaze::FixationJacobian J3;
    gaze::fixation_jacobian(m, d, J3);
    const Eigen::Vector3d task_dot(u(rng), u(rng), u(rng));
    const gaze::IkOutput& out = ik.step(q, J3, task_dot);
    ASSERT_GT(out.sigma_min, p.singular_region);
    EXPECT_LT((J3 * out.qd_w_radps - task_dot).norm(), 1e-9);
    EXPECT_LT((J3 * out.qd_0_radps).norm(), 1e-9);
    EXPECT_GT(out.qd_0_radps.norm(), 0.0);
    ik.set_lock_mask(1U << 6);
    const gaze::IkOutput& locked = ik.step(q, J3, task_dot);
    EXPECT_EQ(locked.qd_radps[6], 0.0);
  }
}

TEST(TwoEyeHead, BadSecondCameraIsRejectedByName) {
  auto message = [](const std::string& cam2) {
    try {
      gaze::HeadModel::from_urdf_file_two_eyes(kUrdf, "head_base", "eye_left_camera", cam2);
    } catch (const gaze::ModelError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("eye_left_camera").find("same joint 'eye_left_pan'"), std::string::npos) << message("eye_left_camera");
  EXPECT_NE(message("nope").find("camera link 'nope' not found"), std::string::npos) << message("nope");
  // A camera higher up the chain: chains of different length.
  EXPECT_NE(message("eye_tilt_link").find("expected chains of equal length"), std::string::npos) << message("eye_tilt_link");
}

}  // namespace
