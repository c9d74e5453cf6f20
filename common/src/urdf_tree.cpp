#include "gaze/urdf_tree.hpp"

#include "urdf_parse.hpp"

#include <deque>
#include <fstream>
#include <sstream>

namespace gaze {

Eigen::Isometry3d UrdfTreeJoint::transform(double q) const {
  switch (type) {
    case Type::kRevolute: return origin * Eigen::AngleAxisd(q, axis);
    case Type::kPrismatic: return origin * Eigen::Translation3d(q * axis);
    case Type::kFixed: break;
  }
  return origin;
}

std::vector<UrdfTreeJoint> urdf_tree_from_string(const std::string& xml, const std::string& source) {
  const urdf::ModelInterfaceSharedPtr model = detail::parse_urdf(xml, source);
  std::vector<UrdfTreeJoint> out;
  std::deque<urdf::LinkConstSharedPtr> pending_links;
  pending_links.push_back(model->getRoot());
  while (!pending_links.empty()) {
    const urdf::LinkConstSharedPtr link = pending_links.front();
    pending_links.pop_front();
    for (const urdf::JointSharedPtr& uj : link->child_joints) {
      UrdfTreeJoint j;
      j.name = uj->name;
      j.parent_link = uj->parent_link_name;
      j.child_link = uj->child_link_name;
      j.origin = detail::to_isometry(uj->parent_to_joint_origin_transform);
      switch (uj->type) {
        case urdf::Joint::REVOLUTE:
        case urdf::Joint::CONTINUOUS: j.type = UrdfTreeJoint::Type::kRevolute; break;
        case urdf::Joint::PRISMATIC: j.type = UrdfTreeJoint::Type::kPrismatic; break;
        case urdf::Joint::FIXED: j.type = UrdfTreeJoint::Type::kFixed; break;
        default: throw ModelError(source + ": joint '" + uj->name + "': floating and planar joints have no one position");
      }
      if (j.type != UrdfTreeJoint::Type::kFixed) {
        const Eigen::Vector3d a(uj->axis.x, uj->axis.y, uj->axis.z);
        if (!(a.allFinite() && a.norm() > 1e-12)) throw ModelError(source + ": joint '" + uj->name + "': zero axis");
        j.axis = a.normalized();
      }
      out.push_back(std::move(j));
    }
    for (const urdf::LinkSharedPtr& child : link->child_links) pending_links.push_back(child);
  }
  return out;
}

std::vector<UrdfTreeJoint> urdf_tree_from_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ModelError(path + ": cannot open the URDF file");
  std::stringstream ss;
  ss << in.rdbuf();
  return urdf_tree_from_string(ss.str(), path);
}

std::string urdf_root_link(const std::vector<UrdfTreeJoint>& tree) {
  return tree.empty() ? std::string() : tree.front().parent_link;
}

bool urdf_tree_pose(const std::vector<UrdfTreeJoint>& tree, const std::string& base_link, const std::string& link,
                    const std::vector<std::string>& names, const std::vector<double>& q, Eigen::Isometry3d& out) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  std::string at = link;
  while (at != base_link) {
    const UrdfTreeJoint* parent = nullptr;
    for (const UrdfTreeJoint& j : tree) {
      if (j.child_link == at) parent = &j;
    }
    if (parent == nullptr) return false;
    double qj = 0.0;
    for (size_t i = 0; i < names.size() && i < q.size(); ++i) {
      if (names[i] == parent->name) qj = q[i];
    }
    t = parent->transform(qj) * t;
    at = parent->parent_link;
  }
  out = t;
  return true;
}

}  // namespace gaze
