#include "gaze/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace gaze {

Eigen::Vector2d pointing_angles(const Eigen::Vector3d& g) {
  const double horizontal = std::hypot(g.x(), g.y());
  return {std::atan2(g.y(), g.x()), std::atan2(g.z(), horizontal)};
}

Eigen::Vector3d direction_from_angles(const Eigen::Vector2d& theta_rad) {
  const double cp = std::cos(theta_rad[0]), sp = std::sin(theta_rad[0]);
  const double ct = std::cos(theta_rad[1]), st = std::sin(theta_rad[1]);
  return {cp * ct, sp * ct, st};
}

double wrap_angle(double a_rad) {
  constexpr double two_pi = 2.0 * std::numbers::pi;
  double r = std::remainder(a_rad, two_pi);  // in [-pi, pi]
  if (r <= -std::numbers::pi) r += two_pi;
  return r;
}

void forward_kinematics(const HeadModel& model, const VecJ& q_rad, KinematicsData& data) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  const int n = model.chain_dof();
  const bool two = model.two_eyes();
  const int parent = two ? model.second_eye().parent : -1;
  Eigen::Isometry3d t_parent = Eigen::Isometry3d::Identity();
  for (int i = 0; i < n; ++i) {
    const Joint& j = model.joint(i);
    t = t * j.origin;
    data.axis_base[static_cast<size_t>(i)] = t.linear() * j.axis;
    data.origin_base_m[static_cast<size_t>(i)] = t.translation();
    if (two && i == n - 1) data.T_base_pan[0] = t;
    t.linear() = t.linear() * Eigen::AngleAxisd(q_rad[i], j.axis).toRotationMatrix();
    if (i == parent) t_parent = t;
  }
  data.T_base_cam = t * model.tip();
  data.n = data.T_base_cam.linear().col(0);
  data.p_m = data.T_base_cam.translation();
  data.theta_rad = pointing_angles(data.n);
  if (two) {
    // The second eye's pan branches off the chain at the common tilt.
    const SecondEye& e = model.second_eye();
    Eigen::Isometry3d u = t_parent * e.pan.origin;
    data.T_base_pan[1] = u;
    data.axis_base[static_cast<size_t>(n)] = u.linear() * e.pan.axis;
    data.origin_base_m[static_cast<size_t>(n)] = u.translation();
    u.linear() = u.linear() * Eigen::AngleAxisd(q_rad[n], e.pan.axis).toRotationMatrix();
    data.T_base_cam2 = u * e.tip;
    data.n2 = data.T_base_cam2.linear().col(0);
    data.p2_m = data.T_base_cam2.translation();
  }
}

void task_jacobian(const HeadModel& model, KinematicsData& data, double min_horizontal_norm) {
  const Eigen::Vector3d& n = data.n;
  const double rho2 = std::max(n.x() * n.x() + n.y() * n.y(), min_horizontal_norm * min_horizontal_norm);
  const double rho = std::sqrt(rho2);
  const double norm2 = rho2 + n.z() * n.z();
  // Gradients of eq. (2) with respect to the direction (n is unit, but keep
  // the general form so that a non-unit n stays exact).
  const Eigen::Vector3d dpan(-n.y() / rho2, n.x() / rho2, 0.0);
  const Eigen::Vector3d dtilt(-n.x() * n.z() / (rho * norm2), -n.y() * n.z() / (rho * norm2), rho / norm2);
  const int dof = model.dof();
  data.J.resize(2, dof);
  for (int j = 0; j < dof; ++j) {
    if (j >= model.chain_dof()) {  // the second eye's pan does not move the main camera
      data.J.col(j).setZero();
      continue;
    }
    const Eigen::Vector3d dn = data.axis_base[static_cast<size_t>(j)].cross(n);  // dn/dq_j
    data.J(0, j) = dpan.dot(dn);
    data.J(1, j) = dtilt.dot(dn);
  }
}

Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, kMaxJoints> geometric_jacobian(
    const HeadModel& model, const KinematicsData& data) {
  Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, kMaxJoints> jg(6, model.dof());
  for (int j = 0; j < model.dof(); ++j) {
    if (j >= model.chain_dof()) {  // outside the chain to the main camera
      jg.col(j).setZero();
      continue;
    }
    const Eigen::Vector3d& w = data.axis_base[static_cast<size_t>(j)];
    jg.col(j).head<3>() = w.cross(data.p_m - data.origin_base_m[static_cast<size_t>(j)]);
    jg.col(j).tail<3>() = w;
  }
  return jg;
}

}  // namespace gaze
