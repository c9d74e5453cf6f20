// The URDF transform tree (gaze/urdf_tree.hpp) against the core's own
// kinematics: composing the per-joint transforms base -> camera link must
// give HeadModel's forward kinematics (fixed joints folded into a chain) at
// random joint positions, for both ARMAR-III models and both eyes.
#include "gaze/head_model.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/urdf_tree.hpp"

#include <gtest/gtest.h>

#include <random>

namespace gaze {
namespace {

const std::string kDir = GAZE_SOURCE_DIR "/config/";

void expect_same_pose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, const std::string& what) {
  EXPECT_LT((a.translation() - b.translation()).norm(), 1e-12) << what;
  EXPECT_LT((a.linear() - b.linear()).norm(), 1e-12) << what;
}

TEST(UrdfTree, EveryJointOnceParentBeforeChildWithTheUrdfsNames) {
  const auto tree = urdf_tree_from_file(kDir + "armar3_head_7dof.urdf");
  ASSERT_EQ(tree.size(), 9u);  // 7 revolute + 2 fixed camera joints
  EXPECT_EQ(urdf_root_link(tree), "head_base");
  int fixed = 0;
  for (size_t i = 0; i < tree.size(); ++i) {
    fixed += tree[i].type == UrdfTreeJoint::Type::kFixed;
    if (tree[i].parent_link == "head_base") continue;
    bool parent_before = false;
    for (size_t k = 0; k < i; ++k) parent_before |= tree[k].child_link == tree[i].parent_link;
    EXPECT_TRUE(parent_before) << tree[i].name;
  }
  EXPECT_EQ(fixed, 2);
}

TEST(UrdfTree, ComposedTransformsEqualTheHeadModelsForwardKinematics) {
  struct Case {
    const char* file;
    const char* second;
  };
  for (const Case c : {Case{"armar3_head_6dof.urdf", ""}, Case{"armar3_head_7dof.urdf", "eye_right_camera"}}) {
    const std::string path = kDir + c.file;
    const auto tree = urdf_tree_from_file(path);
    const std::string cam = std::string(c.second).empty() ? "camera" : "eye_left_camera";
    const HeadModel model = std::string(c.second).empty()
                                ? HeadModel::from_urdf_file(path, "head_base", cam)
                                : HeadModel::from_urdf_file_two_eyes(path, "head_base", cam, c.second);
    std::vector<std::string> names;
    for (const Joint& j : model.joints()) names.push_back(j.name);
    std::mt19937 rng(7);
    KinematicsData kin;
    for (int trial = 0; trial < 200; ++trial) {
      VecJ q(model.dof());
      std::vector<double> qv;
      for (int i = 0; i < model.dof(); ++i) {
        std::uniform_real_distribution<double> u(model.joint(i).q_min_rad, model.joint(i).q_max_rad);
        q[i] = u(rng);
        qv.push_back(q[i]);
      }
      forward_kinematics(model, q, kin);
      Eigen::Isometry3d t;
      ASSERT_TRUE(urdf_tree_pose(tree, "head_base", cam, names, qv, t)) << cam;
      expect_same_pose(t, kin.T_base_cam, std::string(c.file) + " " + cam);
      if (model.two_eyes()) {
        ASSERT_TRUE(urdf_tree_pose(tree, "head_base", c.second, names, qv, t));
        expect_same_pose(t, kin.T_base_cam2, std::string(c.file) + " " + c.second);
      }
    }
  }
}

TEST(UrdfTree, ALinkNotBelowTheBaseAndABadFileAreRefused) {
  const auto tree = urdf_tree_from_file(kDir + "armar3_head_7dof.urdf");
  Eigen::Isometry3d t;
  EXPECT_FALSE(urdf_tree_pose(tree, "eye_left_camera", "head_base", {}, {}, t));
  EXPECT_FALSE(urdf_tree_pose(tree, "head_base", "no_such_link", {}, {}, t));
  EXPECT_THROW(urdf_tree_from_string("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='floating'>"
                                     "<parent link='a'/><child link='b'/></joint></robot>",
                                     "inline"),
               ModelError);
  EXPECT_THROW(urdf_tree_from_file("/nonexistent.urdf"), ModelError);
}

}  // namespace
}  // namespace gaze
