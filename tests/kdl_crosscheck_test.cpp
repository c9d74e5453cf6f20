// Cross-check of the head kinematics against Orocos KDL: at random joint
// configurations, KDL's recursive FK solver must give the same camera frame
// B T_E as gaze::forward_kinematics, and KDL's ChainJntToJacSolver the same
// 6 x n geometric Jacobian as gaze::geometric_jacobian (KDL's reference point
// is the tip origin, expressed in the base frame: linear rows 0-2, angular
// rows 3-5, as ours).
#include "gaze/kinematics.hpp"
#include "kdl_chain.hpp"
#include "support/random_q.hpp"

#include <gtest/gtest.h>

#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include <algorithm>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

namespace {

using gaze::HeadModel;
using gaze::KinematicsData;
using gaze::VecJ;
using gaze_test::KdlLayout;

constexpr double kTol = 1e-9;
constexpr int kConfigurations = 500;

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

HeadModel load(const std::string& urdf, const std::string& camera) {
  return HeadModel::from_urdf_file(config_path(urdf), "head_base", camera);
}

/// The 6-dof chain plus a second eye pan joint on the same axis (7 joints).
HeadModel synthetic_7() {
  const HeadModel m6 = load("armar3_head_6dof.urdf", "camera");
  std::vector<gaze::Joint> joints = m6.joints();
  gaze::Joint dup = joints.back();
  dup.name += "_dup";
  joints.push_back(dup);
  return HeadModel(joints, m6.tip(), "synthetic 7-joint chain");
}

/// Uniform in the joint ranges, widened by 0.5 rad beyond each limit so that
/// the whole neighbourhood of the workspace is covered.
VecJ random_q(const HeadModel& model, std::mt19937_64& rng) { return gaze::testing::random_q(model, rng, 0.5); }

void cross_check(const HeadModel& model, KdlLayout layout, uint64_t seed) {
  const KDL::Chain chain = gaze_test::to_kdl_chain(model, layout);
  ASSERT_EQ(static_cast<int>(chain.getNrOfJoints()), model.dof());
  const unsigned int expected_segments =
      static_cast<unsigned int>(layout == KdlLayout::kUrdf ? model.dof() + 1 : 2 * model.dof() + 1);
  ASSERT_EQ(chain.getNrOfSegments(), expected_segments);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::ChainJntToJacSolver jac_solver(chain);
  KDL::Jacobian jac(chain.getNrOfJoints());
  KDL::Frame frame;
  KinematicsData d;
  std::mt19937_64 rng(seed);
  double max_frame_err = 0.0, max_jac_err = 0.0;
  for (int k = 0; k < kConfigurations; ++k) {
    const VecJ q = random_q(model, rng);
    const KDL::JntArray qk = gaze_test::to_kdl_joints(q);
    ASSERT_GE(fk.JntToCart(qk, frame), 0);
    ASSERT_GE(jac_solver.JntToJac(qk, jac), 0);
    gaze::forward_kinematics(model, q, d);
    const auto jg = gaze::geometric_jacobian(model, d);
    ASSERT_EQ(jg.cols(), model.dof());

    const Eigen::Isometry3d t_kdl = gaze_test::from_kdl(frame);
    const double frame_err = std::max((t_kdl.linear() - d.T_base_cam.linear()).cwiseAbs().maxCoeff(),
                                      (t_kdl.translation() - d.T_base_cam.translation()).cwiseAbs().maxCoeff());
    const double jac_err = (jac.data - jg).cwiseAbs().maxCoeff();
    max_frame_err = std::max(max_frame_err, frame_err);
    max_jac_err = std::max(max_jac_err, jac_err);
    ASSERT_LE(frame_err, kTol) << "B T_E differs at configuration " << k << ": q = " << q.transpose() << "\nKDL:\n"
                               << t_kdl.matrix() << "\nours:\n" << d.T_base_cam.matrix();
    ASSERT_LE(jac_err, kTol) << "geometric Jacobian differs at configuration " << k << ": q = " << q.transpose()
                             << "\nKDL:\n" << jac.data << "\nours:\n" << jg;
  }
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.3e / %.3e", max_frame_err, max_jac_err);
  ::testing::Test::RecordProperty(std::string("max_err_frame_jacobian_") + (layout == KdlLayout::kUrdf ? "urdf" : "split"),
                                  buf);
}

TEST(KdlCrossCheck, Head6DofUrdfLayout) { cross_check(load("armar3_head_6dof.urdf", "camera"), KdlLayout::kUrdf, 1); }
TEST(KdlCrossCheck, Head6DofSplitLayout) { cross_check(load("armar3_head_6dof.urdf", "camera"), KdlLayout::kSplit, 2); }
TEST(KdlCrossCheck, Head7DofLeftEye) {
  const HeadModel m = load("armar3_head_7dof.urdf", "eye_left_camera");
  cross_check(m, KdlLayout::kUrdf, 3);
  cross_check(m, KdlLayout::kSplit, 4);
}
TEST(KdlCrossCheck, Head7DofRightEye) {
  const HeadModel m = load("armar3_head_7dof.urdf", "eye_right_camera");
  cross_check(m, KdlLayout::kUrdf, 5);
  cross_check(m, KdlLayout::kSplit, 6);
}
TEST(KdlCrossCheck, Synthetic7JointChain) {
  const HeadModel m = synthetic_7();
  ASSERT_EQ(m.dof(), 7);
  cross_check(m, KdlLayout::kUrdf, 7);
  cross_check(m, KdlLayout::kSplit, 8);
}

// The conversion itself: at q = 0 the chain is the product of the origins and the tip.
TEST(KdlCrossCheck, ZeroConfigurationIsProductOfOrigins) {
  const HeadModel m = load("armar3_head_6dof.urdf", "camera");
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (const gaze::Joint& j : m.joints()) t = t * j.origin;
  t = t * m.tip();
  const KDL::Chain chain = gaze_test::to_kdl_chain(m);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::Frame frame;
  ASSERT_GE(fk.JntToCart(gaze_test::to_kdl_joints(VecJ::Zero(m.dof())), frame), 0);
  EXPECT_LE((gaze_test::from_kdl(frame).matrix() - t.matrix()).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
