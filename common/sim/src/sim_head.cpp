#include "gaze/sim_head.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gaze {

SimHead::SimHead(const HeadModel& model, const SimHeadParams& params) : model_(model), params_(params) {
  const int n = model.dof();
  if (params_.accel_max_radps2.size() != n) {
    throw std::invalid_argument("sim head: expected " + std::to_string(n) + " acceleration limits, got " +
                                std::to_string(params_.accel_max_radps2.size()));
  }
  if (params_.q_initial_rad.size() == 0) params_.q_initial_rad = model.centre();
  if (params_.q_initial_rad.size() != n) {
    throw std::invalid_argument("sim head: expected " + std::to_string(n) + " initial positions, got " +
                                std::to_string(params_.q_initial_rad.size()));
  }
  reset(params_.q_initial_rad);
}

void SimHead::reset(const VecJ& q_rad) {
  q_ = q_rad.cwiseMax(model_.q_min()).cwiseMin(model_.q_max());
  qd_ = VecJ::Zero(model_.dof());
  cmd_ = VecJ::Zero(model_.dof());
}

bool SimHead::command(const VecJ& qd_cmd) {
  if (qd_cmd.size() != model_.dof() || !qd_cmd.allFinite()) {
    ++refused_;
    cmd_.setZero();
    return false;
  }
  cmd_ = qd_cmd;
  return true;
}

void SimHead::restore(const State& s) {
  q_ = s.q_rad;
  qd_ = s.qd_radps;
  cmd_ = s.cmd_radps;
}

void SimHead::step() { step(params_.servo_period_s); }

void SimHead::step(double dt) {
  if (!(dt > 0.0)) return;
  const double alpha = dt / (params_.time_constant_s + dt);  // exact-ish discrete first-order lag
  for (int i = 0; i < model_.dof(); ++i) {
    const Joint& j = model_.joint(i);
    const double target = std::clamp(cmd_[i], -j.qd_max_radps, j.qd_max_radps);
    const double max_dv = params_.accel_max_radps2[i] * dt;
    qd_[i] += std::clamp(alpha * (target - qd_[i]), -max_dv, max_dv);
    q_[i] += qd_[i] * dt;
    if (q_[i] > j.q_max_rad || q_[i] < j.q_min_rad) {
      q_[i] = std::clamp(q_[i], j.q_min_rad, j.q_max_rad);
      qd_[i] = 0.0;
      ++limit_hits_;
    }
  }
}

}  // namespace gaze
