#pragma once
// Random joint positions for the property tests of the kinematics (fixed
// seeds: the caller's generator).
#include "gaze/head_model.hpp"

#include <random>

namespace gaze::testing {

/// Uniform in each joint's range, widened by widen_rad beyond both limits
/// (0: the range itself), one draw per joint in chain order.
inline VecJ random_q(const HeadModel& model, std::mt19937_64& rng, double widen_rad = 0.0) {
  VecJ q(model.dof());
  for (int i = 0; i < model.dof(); ++i) {
    std::uniform_real_distribution<double> u(model.joint(i).q_min_rad - widen_rad, model.joint(i).q_max_rad + widen_rad);
    q[i] = u(rng);
  }
  return q;
}

}  // namespace gaze::testing
