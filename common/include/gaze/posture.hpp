#pragma once
/// The best posture for a gaze: the joint positions closest to a reference
/// posture (in the metric of eq. 23: each joint scaled by its range) among
/// those that point the camera at a given target. With the range centres as
/// reference this is the lowest posture cost H0 the self-motion of eq. (24)
/// can reach while the gaze holds the target: the floor against which the
/// self-motion is judged (docs/PAPER_RESULTS.md). Offline use (summaries,
/// tests): it allocates and iterates; never call it in a control loop.
#include "gaze/head_model.hpp"

namespace gaze {

struct PostureSolution {
  VecJ q_rad;                 ///< the posture found, within the joint limits
  double cost = 0.0;          ///< sum_i ((q_i - q_ref_i) / range_i)^2 / (2 n): H0 of eq. (23) for q_ref = centres
  double gaze_error_rad = 0.0;  ///< angle between the camera axis n(q) and the direction to the target
  int iterations = 0;
  bool converged = false;     ///< last step below 1e-9 rad and gaze residual below 1e-10 rad
};

/// argmin_q sum_i ((q_i - q_ref,i) / range_i)^2 / (2 n) subject to theta(q) =
/// theta^f(q) (the camera at p(q) looks at target_m, eqs. 1-4), within the
/// joint limits. Sequential quadratic programming from q_start_rad: each step
/// solves the quadratic cost with the gaze constraint linearised (the task
/// Jacobian of eq. 6 plus the motion of the camera origin, which moves the
/// direction to the target). Throws std::invalid_argument for sizes that do not match the model.
PostureSolution posture_on_target(const HeadModel& model, const Eigen::Vector3d& target_m, const VecJ& q_ref_rad,
                                  const VecJ& q_start_rad, int max_iterations = 200);

/// H0* : the lowest posture cost (eq. 23) with the gaze on target_m.
inline PostureSolution comfortable_posture_on_target(const HeadModel& model, const Eigen::Vector3d& target_m,
                                                     const VecJ& q_start_rad) {
  return posture_on_target(model, target_m, model.centre(), q_start_rad);
}

}  // namespace gaze
