#pragma once
/// Value types shared by the whole core. Frames: B is the head base frame
/// (x forward, y left, z up); E is the camera frame, whose x axis is the
/// pointing direction n. Angles in radians, lengths in metres, time in seconds.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace gaze {

/// Largest number of joints in a head chain. Joint vectors have this fixed
/// capacity, so resizing them never touches the heap (no allocation in loops).
inline constexpr int kMaxJoints = 8;

/// Joint-space vector (positions [rad], velocities [rad/s], weights [-]).
using VecJ = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxJoints, 1>;
/// 2 x n task Jacobian d(theta_pan, theta_tilt)/dq [rad/rad].
using TaskJacobian = Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::ColMajor, 2, kMaxJoints>;
/// n x 2 (weighted, damped) pseudoinverse of the task Jacobian.
using TaskJacobianPinv = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::ColMajor, kMaxJoints, 2>;
/// n x n joint-space matrix (null-space projector).
/// 3 x n task Jacobian of the two-eye fixation task d(pan, tilt, vergence)/dq
/// (docs/CORE.md "Two eyes") [rad/rad].
using FixationJacobian = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, kMaxJoints>;
/// n x 3 (weighted, damped) pseudoinverse of the fixation Jacobian.
using FixationJacobianPinv = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::ColMajor, kMaxJoints, 3>;
static_assert(kMaxJoints >= 7, "the two-eye ARMAR-III head has 7 joints");
using MatJ = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxJoints, kMaxJoints>;

}  // namespace gaze
