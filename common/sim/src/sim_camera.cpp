#include "gaze/sim_camera.hpp"

namespace gaze {

SimCamera::SimCamera(const Trajectory& trajectory, const SimCameraParams& params)
    : trajectory_(trajectory), params_(params), rng_(params.seed), next_capture_s_(params.phase_s) {}

void SimCamera::capture_until(double t_s) {
  while (next_capture_s_ <= t_s + 1e-12) {
    const double tc = next_capture_s_;
    next_capture_s_ += params_.period_s;
    ++seq_;
    if (params_.dropout_probability > 0.0 && uniform_(rng_) < params_.dropout_probability) {
      ++dropped_;
      continue;
    }
    Measurement m;
    m.capture_time_s = tc;
    m.seq = seq_;
    const Eigen::Vector3d p = trajectory_.position_m(tc);
    for (int i = 0; i < 3; ++i) m.p_m[i] = p[i] + params_.sigma_m[i] * normal_(rng_);
    queue_.push(m);
  }
}

bool SimCamera::deliver(double t_s, Measurement& out) {
  return queue_.pop_due(t_s, [this](const Measurement& m) { return m.capture_time_s + params_.latency_s; }, out);
}

}  // namespace gaze
