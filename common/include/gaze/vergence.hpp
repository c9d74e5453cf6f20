#pragma once
/// The fixation task of a two-eye head (docs/CORE.md "Two eyes"): the main
/// (left) camera's pointing angles of eqs. (1)-(6) plus the vergence angle
/// gamma = q_pan2 - q_pan1 (second pan minus main pan) [rad]. With the main
/// axis on the target, the target lies in the plane both optical axes sweep
/// (the common tilt), so the second eye reaches it by its pan alone: gamma*
/// below is then exact. Functions of (model, data, inputs); no allocation.
#include "gaze/kinematics.hpp"

namespace gaze {

/// The pan angle of eye 0 (main) or 1 (second) that puts its optical axis
/// through target_m (B) [rad], from the kinematics at the current q (only the
/// joints before the pan matter). The target is projected on the plane the
/// optical axis sweeps. Two-eye heads only.
double fixation_pan(const HeadModel& model, const KinematicsData& data, int eye, const Eigen::Vector3d& target_m);
/// gamma(q) = q_pan2 - q_pan1 [rad] (ARMAR-III, main = left: positive converges).
inline double vergence_angle(const HeadModel& model, const VecJ& q_rad) {
  return q_rad[model.second_pan_index()] - q_rad[model.main_pan_index()];
}
/// gamma* = fixation_pan(1) - fixation_pan(0): the vergence that fixates
/// target_m with both eyes [rad].
inline double vergence_demand(const HeadModel& model, const KinematicsData& data, const Eigen::Vector3d& target_m) {
  return fixation_pan(model, data, 1, target_m) - fixation_pan(model, data, 0, target_m);
}
/// The 3 x n fixation Jacobian d(pan, tilt, gamma)/dq: data.J (task_jacobian
/// must have run) and the constant vergence row (-1 at the main pan, +1 at
/// the second).
void fixation_jacobian(const HeadModel& model, const KinematicsData& data, FixationJacobian& J3);

/// Pointing errors of both eyes toward target_m and the vergence error
/// against the vergence that fixates it, from forward_kinematics at q [rad].
struct EyeErrors {
  double main_rad = 0.0, second_rad = 0.0;
  double vergence_rad = 0.0;  ///< gamma*(q, target) - gamma(q), signed
};
EyeErrors eye_errors(const HeadModel& model, const KinematicsData& data, const VecJ& q_rad, const Eigen::Vector3d& target_m);

}  // namespace gaze
