#include "gaze/head_model.hpp"

#include "urdf_parse.hpp"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <mutex>
#include <sstream>

namespace gaze {
namespace {

// urdfdom reports why it rejects a file only through console_bridge; capture
// those messages so that our exception can say which element is wrong.
class CaptureHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) {
      if (!messages.empty()) messages += "; ";
      messages += text;
    }
  }
  std::string messages;
};

using detail::to_isometry;

const char* joint_type_name(int type) {
  switch (type) {
    case urdf::Joint::REVOLUTE: return "revolute";
    case urdf::Joint::CONTINUOUS: return "continuous";
    case urdf::Joint::PRISMATIC: return "prismatic";
    case urdf::Joint::FLOATING: return "floating";
    case urdf::Joint::PLANAR: return "planar";
    case urdf::Joint::FIXED: return "fixed";
    default: return "unknown";
  }
}

void validate_joint(const Joint& j, const std::string& source) {
  auto fail = [&](const std::string& what) {
    throw ModelError(source + ": joint '" + j.name + "': " + what);
  };
  if (!(std::isfinite(j.q_min_rad) && std::isfinite(j.q_max_rad) && j.q_min_rad < j.q_max_rad)) {
    fail("position limits must be finite with lower < upper, got [" + std::to_string(j.q_min_rad) + ", " +
         std::to_string(j.q_max_rad) + "] rad");
  }
  if (!(std::isfinite(j.qd_max_radps) && j.qd_max_radps > 0.0)) {
    fail("velocity limit must be > 0 rad/s, got " + std::to_string(j.qd_max_radps));
  }
  if (!(j.axis.allFinite() && std::abs(j.axis.norm() - 1.0) < 1e-9)) fail("axis must be a unit vector");
}

}  // namespace

namespace detail {

urdf::ModelInterfaceSharedPtr parse_urdf(const std::string& xml, const std::string& source) {
  // console_bridge's handler is process-global: serialise parsing.
  static std::mutex parse_mutex;
  std::lock_guard<std::mutex> lock(parse_mutex);
  CaptureHandler capture;
  console_bridge::OutputHandler* previous = console_bridge::getOutputHandler();
  console_bridge::useOutputHandler(&capture);
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
  console_bridge::useOutputHandler(previous);
  if (!model) throw ModelError(source + ": invalid URDF" + (capture.messages.empty() ? "" : ": " + capture.messages));
  return model;
}

Eigen::Isometry3d to_isometry(const urdf::Pose& pose) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  const Eigen::Quaterniond r(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  t.linear() = r.normalized().toRotationMatrix();
  t.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return t;
}

}  // namespace detail

HeadModel::HeadModel(std::vector<Joint> joints, const Eigen::Isometry3d& tip, std::string source)
    : joints_(std::move(joints)), tip_(tip), source_(std::move(source)) {
  if (joints_.empty()) throw ModelError(source_ + ": the chain has no revolute joint");
  if (static_cast<int>(joints_.size()) > kMaxJoints) {
    throw ModelError(source_ + ": the chain has " + std::to_string(joints_.size()) + " revolute joints, at most " +
                     std::to_string(kMaxJoints) + " are supported");
  }
  for (const Joint& j : joints_) validate_joint(j, source_);
  chain_dof_ = static_cast<int>(joints_.size());
}

namespace {

// Where the optical axis of a camera (tip, from the pan joint's moving frame)
// crosses the pan axis: it must cross it, at right angles.
EyeGeometry measure_eye(const Joint& pan, const Eigen::Isometry3d& tip, const std::string& camera,
                         const std::string& source) {
  const Eigen::Vector3d& a = pan.axis;
  const Eigen::Vector3d d = tip.linear().col(0);
  const Eigen::Vector3d c = tip.translation();
  const Eigen::Vector3d c_perp = c - c.dot(a) * a;
  if (std::abs(a.dot(d)) > 1e-9 || (c_perp - c_perp.dot(d) * d).norm() > 1e-9) {
    throw ModelError(source + ": joint '" + pan.name + "': the optical axis of '" + camera +
                     "' must cross the pan axis at right angles (expected |axis . x_camera| and the axes' distance "
                     "< 1e-9, got " + std::to_string(std::abs(a.dot(d))) + " and " +
                     std::to_string((c_perp - c_perp.dot(d) * d).norm()) + " m)");
  }
  EyeGeometry g;
  g.o_m = c.dot(a) * a;
  g.d = d;
  return g;
}

}  // namespace

HeadModel HeadModel::from_urdf_file_two_eyes(const std::string& path, const std::string& base_link,
                                             const std::string& camera_link, const std::string& second_camera_link) {
  std::ifstream in(path);
  if (!in) throw ModelError(path + ": cannot open the URDF file");
  std::stringstream ss;
  ss << in.rdbuf();
  return from_urdf_string_two_eyes(ss.str(), base_link, camera_link, second_camera_link, path);
}

HeadModel HeadModel::from_urdf_string_two_eyes(const std::string& xml, const std::string& base_link,
                                               const std::string& camera_link, const std::string& second_camera_link,
                                               const std::string& source) {
  HeadModel main = from_urdf_string(xml, base_link, camera_link, source);
  const HeadModel second = from_urdf_string(xml, base_link, second_camera_link, source);
  const int n = main.dof();
  // Both chains must be the same up to their last joint: the eyes' pans.
  if (second.dof() != n || n < 2) {
    throw ModelError(source + ": camera links '" + camera_link + "' and '" + second_camera_link +
                     "': expected chains of equal length (>= 2) that differ in their last joint only, got " +
                     std::to_string(n) + " and " + std::to_string(second.dof()) + " revolute joints");
  }
  for (int i = 0; i + 1 < n; ++i) {
    if (main.joint(i).name != second.joint(i).name) {
      throw ModelError(source + ": joint " + std::to_string(i) + " of the chain to '" + second_camera_link + "' is '" +
                       second.joint(i).name + "', expected '" + main.joint(i).name +
                       "' (the eyes must share every joint but their pans)");
    }
  }
  const Joint& pan1 = main.joint(n - 1);
  const Joint& pan2 = second.joint(n - 1);
  if (pan1.name == pan2.name) {
    throw ModelError(source + ": '" + camera_link + "' and '" + second_camera_link + "' hang on the same joint '" +
                     pan1.name + "', expected one pan joint per eye");
  }
  const EyeGeometry g1 = measure_eye(pan1, main.tip(), camera_link, source);
  const EyeGeometry g2 = measure_eye(pan2, second.tip(), second_camera_link, source);
  // Vergence = q_pan2 - q_pan1 needs parallel pan axes and parallel optical axes at q = 0.
  const Eigen::Vector3d a1 = pan1.origin.linear() * pan1.axis, a2 = pan2.origin.linear() * pan2.axis;
  const Eigen::Vector3d d1 = pan1.origin.linear() * g1.d, d2 = pan2.origin.linear() * g2.d;
  if (a1.dot(a2) < 1.0 - 1e-9 || d1.dot(d2) < 1.0 - 1e-9) {
    throw ModelError(source + ": joints '" + pan1.name + "' and '" + pan2.name +
                     "': expected parallel pan axes (same sign) and parallel optical axes at q = 0, got axis cosine " +
                     std::to_string(a1.dot(a2)) + " and optical-axis cosine " + std::to_string(d1.dot(d2)));
  }
  main.joints_.push_back(pan2);
  main.chain_dof_ = n;
  main.two_eyes_ = true;
  main.second_.parent = n - 2;
  main.second_.pan = pan2;
  main.second_.tip = second.tip();
  main.second_.camera_link = second_camera_link;
  main.eye_geometry_[0] = g1;
  main.eye_geometry_[1] = g2;
  if (main.dof() > kMaxJoints) {
    throw ModelError(source + ": the two-eye head has " + std::to_string(main.dof()) + " joints, at most " +
                     std::to_string(kMaxJoints) + " are supported");
  }
  return main;
}

HeadModel HeadModel::from_urdf_file(const std::string& path, const std::string& base_link,
                                    const std::string& camera_link) {
  std::ifstream in(path);
  if (!in) throw ModelError(path + ": cannot open the URDF file");
  std::stringstream ss;
  ss << in.rdbuf();
  return from_urdf_string(ss.str(), base_link, camera_link, path);
}

HeadModel HeadModel::from_urdf_string(const std::string& xml, const std::string& base_link,
                                      const std::string& camera_link, const std::string& source) {
  const urdf::ModelInterfaceSharedPtr urdf_model = detail::parse_urdf(xml, source);
  const auto base = urdf_model->getLink(base_link);
  if (!base) throw ModelError(source + ": base link '" + base_link + "' not found");
  auto link = urdf_model->getLink(camera_link);
  if (!link) throw ModelError(source + ": camera link '" + camera_link + "' not found");

  // Walk from the camera up to the base, collecting joints (tip first).
  std::vector<urdf::JointConstSharedPtr> path;
  while (link->name != base_link) {
    const auto joint = link->parent_joint;
    if (!joint) {
      throw ModelError(source + ": link '" + camera_link + "' is not below base link '" + base_link +
                       "' (the chain ends at root link '" + link->name + "')");
    }
    path.push_back(joint);
    link = urdf_model->getLink(joint->parent_link_name);
    if (!link) throw ModelError(source + ": joint '" + joint->name + "': parent link '" + joint->parent_link_name + "' not found");
  }
  std::reverse(path.begin(), path.end());

  std::vector<Joint> joints;
  Eigen::Isometry3d pending = Eigen::Isometry3d::Identity();  // fixed transforms not yet attached
  for (const auto& uj : path) {
    pending = pending * to_isometry(uj->parent_to_joint_origin_transform);
    if (uj->type == urdf::Joint::FIXED) continue;
    if (uj->type != urdf::Joint::REVOLUTE) {
      throw ModelError(source + ": joint '" + uj->name + "' is " + joint_type_name(uj->type) +
                       "; only revolute (with limits) and fixed joints are allowed in the chain '" + base_link +
                       "' -> '" + camera_link + "'");
    }
    if (!uj->limits) throw ModelError(source + ": joint '" + uj->name + "' has no <limit> element");
    Joint j;
    j.name = uj->name;
    j.origin = pending;
    const Eigen::Vector3d axis(uj->axis.x, uj->axis.y, uj->axis.z);
    if (!(axis.allFinite() && axis.norm() > 1e-9)) throw ModelError(source + ": joint '" + uj->name + "' has a zero axis");
    j.axis = axis.normalized();
    j.q_min_rad = uj->limits->lower;
    j.q_max_rad = uj->limits->upper;
    j.qd_max_radps = uj->limits->velocity;
    joints.push_back(j);
    pending = Eigen::Isometry3d::Identity();
  }
  HeadModel model(std::move(joints), pending, source);
  model.base_link_ = base_link;
  model.camera_link_ = camera_link;
  return model;
}

VecJ HeadModel::q_min() const {
  VecJ v(dof());
  for (int i = 0; i < dof(); ++i) v[i] = joint(i).q_min_rad;
  return v;
}
VecJ HeadModel::q_max() const {
  VecJ v(dof());
  for (int i = 0; i < dof(); ++i) v[i] = joint(i).q_max_rad;
  return v;
}
VecJ HeadModel::qd_max() const {
  VecJ v(dof());
  for (int i = 0; i < dof(); ++i) v[i] = joint(i).qd_max_radps;
  return v;
}
VecJ HeadModel::centre() const {
  VecJ v(dof());
  for (int i = 0; i < dof(); ++i) v[i] = joint(i).centre_rad();
  return v;
}

Eigen::Isometry3d dh_forward(const std::vector<DhRow>& table, const Eigen::Isometry3d& base,
                             const Eigen::Isometry3d& tip, const VecJ& q) {
  Eigen::Isometry3d t = base;
  for (size_t i = 0; i < table.size(); ++i) {
    const DhRow& r = table[i];
    t = t * Eigen::AngleAxisd(q[static_cast<Eigen::Index>(i)] + r.theta_offset_rad, Eigen::Vector3d::UnitZ()) *
        Eigen::Translation3d(r.a_m, 0.0, r.d_m) * Eigen::AngleAxisd(r.alpha_rad, Eigen::Vector3d::UnitX());
  }
  return t * tip;
}

}  // namespace gaze
