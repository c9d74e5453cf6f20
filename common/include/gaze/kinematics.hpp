#pragma once
/// Head kinematics of Sect. III-A: forward kinematics (eq. 3), pointing angles
/// (eqs. 1-2), the task function theta = f(q) (eq. 4) and the analytic 2 x n
/// task Jacobian (eqs. 5-6). Functions of (model, data, inputs); no allocation.
#include "gaze/head_model.hpp"

#include <array>
#include <cmath>

namespace gaze {

/// theta = (pan, tilt) [rad] of a direction g (eq. 2, with atan2; g need not
/// be unit). pan in (-pi, pi], tilt in [-pi/2, pi/2].
Eigen::Vector2d pointing_angles(const Eigen::Vector3d& g);
/// Unit direction of pointing angles (eq. 1).
Eigen::Vector3d direction_from_angles(const Eigen::Vector2d& theta_rad);
/// Wraps an angle to (-pi, pi] [rad].
double wrap_angle(double a_rad);
/// Angle between two directions (neither need be unit) [rad], in [0, pi]:
/// the pointing error of a camera axis n toward a target at offset g.
inline double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// Workspace of the kinematics, preallocated per loop.
struct KinematicsData {
  Eigen::Isometry3d T_base_cam = Eigen::Isometry3d::Identity();  ///< B T_E(q)
  Eigen::Vector3d n = Eigen::Vector3d::UnitX();  ///< pointing direction (x of E) in B
  Eigen::Vector3d p_m = Eigen::Vector3d::Zero();  ///< camera origin p(q) in B [m]
  std::array<Eigen::Vector3d, kMaxJoints> axis_base{};    ///< joint axes in B (unit)
  std::array<Eigen::Vector3d, kMaxJoints> origin_base_m{};  ///< points on the joint axes in B [m]
  Eigen::Vector2d theta_rad = Eigen::Vector2d::Zero();  ///< f(q) = pointing angles of n (eq. 4)
  TaskJacobian J;  ///< d theta / d q (eq. 6); zero column for the second eye's pan
  // Two-eye heads only (HeadModel::two_eyes()); untouched otherwise.
  Eigen::Isometry3d T_base_cam2 = Eigen::Isometry3d::Identity();  ///< B T_E2(q) of the second camera
  Eigen::Vector3d n2 = Eigen::Vector3d::UnitX();  ///< second camera's pointing direction in B
  Eigen::Vector3d p2_m = Eigen::Vector3d::Zero();  ///< second camera's origin in B [m]
  /// Frames of the main (0) and second (1) pan joints before their rotation, in B.
  std::array<Eigen::Isometry3d, 2> T_base_pan{Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity()};
};

/// Forward kinematics: fills T_base_cam, n, p_m, axis_base, origin_base_m and
/// theta_rad; for a two-eye head also T_base_cam2, n2, p2_m and T_base_pan
/// (and the second pan's axis at index chain_dof()).
void forward_kinematics(const HeadModel& model, const VecJ& q_rad, KinematicsData& data);
/// Analytic task Jacobian from the data of forward_kinematics (same q).
/// Column j is d theta/d n * (omega_j x n). Near the tilt singularity
/// (|n_xy| -> 0) the pan row is bounded by min_horizontal_norm.
void task_jacobian(const HeadModel& model, KinematicsData& data, double min_horizontal_norm = 1e-6);
/// Both of the above.
inline void kinematics(const HeadModel& model, const VecJ& q_rad, KinematicsData& data) {
  forward_kinematics(model, q_rad, data);
  task_jacobian(model, data);
}

/// 6 x n geometric Jacobian of the (main) camera frame, zero column for a
/// two-eye head's second pan (linear velocity of p on top,
/// angular velocity below), in B. Used to cross-check against other libraries.
Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, kMaxJoints> geometric_jacobian(
    const HeadModel& model, const KinematicsData& data);

}  // namespace gaze
