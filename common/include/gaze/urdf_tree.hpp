#pragma once
/// Every joint of a URDF as parent link -> child link, for publishing a
/// transform tree (ROS tf, as robot_state_publisher does): the moving joints'
/// transforms from a joint state, the fixed ones once. Unlike HeadModel,
/// which folds fixed joints into a chain, this keeps every link's name.
#include <Eigen/Geometry>

#include <string>
#include <vector>

namespace gaze {

struct UrdfTreeJoint {
  enum class Type { kFixed, kRevolute, kPrismatic };  ///< continuous joints are kRevolute
  std::string name;
  std::string parent_link, child_link;
  Type type = Type::kFixed;
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();  ///< parent link -> joint frame at q = 0
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();           ///< unit, in the joint frame
  /// parent link -> child link at position q [rad, or m for prismatic joints].
  Eigen::Isometry3d transform(double q) const;
};

/// The joints of the URDF text in parent-before-child order (breadth first
/// from the root link). Floating and planar joints are refused: throws
/// ModelError "<source>: joint '<name>': ..." (as HeadModel does).
std::vector<UrdfTreeJoint> urdf_tree_from_string(const std::string& xml, const std::string& source);
std::vector<UrdfTreeJoint> urdf_tree_from_file(const std::string& path);

/// The root link of the URDF (the one link without a parent joint).
std::string urdf_root_link(const std::vector<UrdfTreeJoint>& tree);

/// base_link -> link at the joint positions given by name (joints not in
/// `names` at 0), walking the tree; false when link is not below base_link.
bool urdf_tree_pose(const std::vector<UrdfTreeJoint>& tree, const std::string& base_link, const std::string& link,
                    const std::vector<std::string>& names, const std::vector<double>& q, Eigen::Isometry3d& out);

}  // namespace gaze
