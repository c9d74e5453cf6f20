#pragma once
/// Simulated stereo camera: samples the true target every period_s (with its
/// own phase, not locked to the control period), adds Gaussian noise sigma_R
/// per axis (seeded), stamps the capture time and delivers each observation
/// after latency_s, optionally dropping some.
#include "gaze/delay_line.hpp"
#include "gaze/sim_params.hpp"
#include "gaze/target_estimator.hpp"
#include "gaze/trajectory.hpp"

#include <random>

namespace gaze {

/// SimCameraParams: gaze/sim_params.hpp (section camera).
class SimCamera {
 public:
  SimCamera(const Trajectory& trajectory, const SimCameraParams& params);
  /// Captures every frame due up to t_s (queued for delivery).
  void capture_until(double t_s);
  /// Pops the next observation delivered by t_s; false if none.
  bool deliver(double t_s, Measurement& out);
  const SimCameraParams& params() const { return params_; }
  uint64_t captured() const { return seq_; }
  uint64_t dropped() const { return dropped_; }

 private:
  const Trajectory& trajectory_;
  SimCameraParams params_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  DelayLine<Measurement, 64> queue_;
  double next_capture_s_;
  uint64_t seq_ = 0;
  uint64_t dropped_ = 0;
};

}  // namespace gaze
