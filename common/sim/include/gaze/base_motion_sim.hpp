#pragma once
/// The simulator's moving base (docs/CORE.md "Egomotion compensation"): the
/// base's true motion as a function of time (torso-yaw, walk, a CSV of
/// poses) and the simulated IMU that samples it. The frames and BaseMotion
/// are those of gaze/egomotion.hpp (the product's side: BaseMotionGate).
#include "gaze/delay_line.hpp"
#include "gaze/egomotion.hpp"
#include "gaze/sim_params.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>

namespace gaze {

/// The base's true motion as a function of time (the simulator's ground truth).
class BaseMotionSource {
 public:
  virtual ~BaseMotionSource() = default;
  /// The base at t_s (seconds since the start of the run).
  virtual BaseMotion at(double t_s) const = 0;
  /// "torso-yaw", "walk", "csv:FILE".
  virtual std::string name() const = 0;
};

/// A torso yawing about a vertical axis: yaw(t) = amplitude sin(2 pi f t),
/// the axis through axis_w_m (in W; B's origin is at 0 when yaw = 0, so the
/// default puts the torso's axis 0.1 m behind the neck: the base also moves).
struct TorsoYawParams {
  double amplitude_rad = 20.0 * 3.14159265358979323846 / 180.0;  ///< [rad]
  double frequency_hz = 0.5;                                      ///< [Hz]
  Eigen::Vector3d axis_w_m{-0.10, 0.0, 0.0};                      ///< a point of the vertical axis [m, W]
};
/// A walking-like motion: vertical bobbing at the step frequency, a roll at
/// half of it (one sway per stride), a forward surge at the step frequency
/// with zero mean (the targets stay in front of a walker on a treadmill).
struct WalkParams {
  double step_frequency_hz = 2.0;  ///< [Hz]
  double bob_m = 0.02;             ///< vertical amplitude [m] (4 cm peak to peak)
  double roll_rad = 3.0 * 3.14159265358979323846 / 180.0;  ///< roll amplitude at f/2 [rad]
  double surge_m = 0.01;           ///< forward amplitude at f [m]
};
std::unique_ptr<BaseMotionSource> make_torso_yaw_motion(const TorsoYawParams& p = {});
std::unique_ptr<BaseMotionSource> make_walk_motion(const WalkParams& p = {});

/// Raised for a malformed base-motion file: "FILE:LINE: what (column NAME)".
class BaseMotionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// CSV of base poses with the header `t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad`
/// (time ascending; position of B's origin in W; orientation R_wb = Rz(yaw)
/// Ry(pitch) Rx(roll)). Between rows: position linear, rotation slerp;
/// velocities from central differences at the rows, interpolated linearly;
/// before the first row and after the last the pose is held (zero velocity).
/// Throws BaseMotionError naming the file, line and column: a missing file,
/// a bad header, a wrong column count, a value that is not a number or not
/// finite, a time that does not increase, an angle beyond +-2 pi, a position
/// farther than 100 m (millimetres?), fewer than two rows.
std::unique_ptr<BaseMotionSource> load_base_motion_csv(const std::string& path);
/// "torso-yaw" | "walk" | a CSV path (load_base_motion_csv). Throws
/// BaseMotionError for anything else.
std::unique_ptr<BaseMotionSource> make_base_motion(const std::string& spec);

/// The simulated IMU on the base (gaze_sim --base-motion; SimImuParams: gaze/sim_params.hpp,
/// section sim_imu): samples the true base motion every period_s, adds noise,
/// delivers each sample delay_s later.
class SimImu {
 public:
  SimImu(const BaseMotionSource& truth, const SimImuParams& params);
  void capture_until(double t_s);
  /// Pops the next sample delivered by t_s; false if none.
  bool deliver(double t_s, BaseMotion& out);
  const SimImuParams& params() const { return params_; }

 private:
  const BaseMotionSource& truth_;
  SimImuParams params_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  DelayLine<BaseMotion, 256> queue_;
  double next_s_ = 0.0;
  uint64_t seq_ = 0;
};

}  // namespace gaze
