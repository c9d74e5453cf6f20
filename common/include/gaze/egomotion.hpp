#pragma once
/// Egomotion of the head base (docs/CORE.md "Egomotion compensation").
///
/// Frames: W is a world frame (inertial, z up); B is the head base frame of
/// the paper. The base's motion is the pose of B in W, (R_wb, p_wb_m): a point
/// p_B of B is p_W = R_wb p_B + p_wb_m in W, and its velocity: the angular
/// velocity of B against W, **expressed in W** (omega_w_radps), and the
/// velocity of B's origin in W (v_w_mps). With these, a target at p_W moving
/// at v_W is seen in B moving at
///
///     v_rel_B = R_wb^T (v_W - v_w - omega_w x (p_W - p_wb))   (relative_velocity_b)
///
/// which is what the controller feeds forward: the vestibulo-ocular reflex.
/// Also here: the simulator's base motions (torso-yaw, walk, a CSV of poses)
/// and its IMU. Pure, no middleware; everything per cycle is allocation free.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze {

/// One sample of the base's motion, stamped on the controller's clock.
struct BaseMotion {
  double t_s = 0.0;  ///< sampling instant [s]
  uint64_t seq = 0;  ///< the source's sequence number (informational)
  Eigen::Matrix3d R_wb = Eigen::Matrix3d::Identity();  ///< orientation of B in W (columns: B's axes in W)
  Eigen::Vector3d p_wb_m = Eigen::Vector3d::Zero();    ///< origin of B in W [m]
  Eigen::Vector3d omega_w_radps = Eigen::Vector3d::Zero();  ///< angular velocity of B, in W [rad/s]
  Eigen::Vector3d v_w_mps = Eigen::Vector3d::Zero();        ///< velocity of B's origin, in W [m/s]
};

/// p_W = R_wb p_B + p_wb.
inline Eigen::Vector3d to_world(const BaseMotion& b, const Eigen::Vector3d& p_b_m) { return b.R_wb * p_b_m + b.p_wb_m; }
/// p_B = R_wb^T (p_W - p_wb).
inline Eigen::Vector3d to_base(const BaseMotion& b, const Eigen::Vector3d& p_w_m) {
  return b.R_wb.transpose() * (p_w_m - b.p_wb_m);
}
/// Velocity in B of a point at p_W moving at v_W (both in W), seen from the
/// moving base: R^T (v_W - v_b - omega x (p_W - p_b)) [m/s, frame B].
inline Eigen::Vector3d relative_velocity_b(const BaseMotion& b, const Eigen::Vector3d& p_w_m, const Eigen::Vector3d& v_w_mps) {
  return b.R_wb.transpose() * (v_w_mps - b.v_w_mps - b.omega_w_radps.cross(p_w_m - b.p_wb_m));
}
/// The inverse: the velocity in W of a point at p_B moving at v_B in B.
inline Eigen::Vector3d world_velocity(const BaseMotion& b, const Eigen::Vector3d& p_b_m, const Eigen::Vector3d& v_b_mps) {
  return b.R_wb * v_b_mps + b.v_w_mps + b.omega_w_radps.cross(b.R_wb * p_b_m);
}
/// b carried to t_s at constant angular and linear velocity (stamp set to t_s).
BaseMotion extrapolate(const BaseMotion& b, double t_s);
/// Between a (earlier) and b at t_s in [a.t_s, b.t_s]: rotation by slerp,
/// position and velocities linearly.
BaseMotion interpolate(const BaseMotion& a, const BaseMotion& b, double t_s);

// --- Base motions of the simulator -----------------------------------------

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

/// The simulated IMU on the base (gaze_sim --base-motion): samples the true
/// base motion every period_s, adds noise, delivers each sample delay_s later.
struct SimImuParams {
  double period_s = 0.005;            ///< [s] (200 Hz)
  double delay_s = 0.005;             ///< sampling -> delivery [s]
  double gyro_noise_radps = 0.0;      ///< white noise on omega, per axis [rad/s]
  double orientation_noise_rad = 0.0; ///< white noise on the orientation, per axis (small rotation) [rad]
  double velocity_noise_mps = 0.0;    ///< white noise on v, per axis [m/s]
  double position_noise_m = 0.0;      ///< white noise on p, per axis [m]
  uint64_t seed = 7;
  /// Fault injector (tests): samples taken in [outage_from_s, outage_to_s)
  /// are never delivered (a stream that stops, and comes back). Off: from >= to.
  double outage_from_s = 0.0, outage_to_s = 0.0;
};

class SimImu {
 public:
  SimImu(const BaseMotionSource& truth, const SimImuParams& params);
  void capture_until(double t_s);
  /// Pops the next sample delivered by t_s; false if none.
  bool deliver(double t_s, BaseMotion& out);
  const SimImuParams& params() const { return params_; }

 private:
  static constexpr size_t kQueue = 256;
  const BaseMotionSource& truth_;
  SimImuParams params_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::array<BaseMotion, kQueue> queue_{};
  size_t head_ = 0, tail_ = 0;
  double next_s_ = 0.0;
  uint64_t seq_ = 0;
};

// --- Intake of base-motion samples (the controller's side) -----------------

struct EgomotionParams {
  bool compensation = true;        ///< egomotion.compensation: use base motion when it comes
  double max_age_s = 0.05;         ///< no sample accepted for this long (since its arrival): fall back [s]
  double max_rate_rad_s = 10.0;    ///< |omega| above this is absurd: rejected [rad/s]
  double max_speed_mps = 5.0;      ///< |v| above this is absurd: rejected [m/s]
  double max_future_s = 0.005;     ///< a stamp later than its arrival plus this: rejected [s]
  double orthonormal_tolerance = 1e-6;  ///< max |R^T R - I| of an accepted rotation [-]
  /// The base's part of the feedforward is taken with the base carried ahead
  /// by half a period plus the loop's delay (ik.stop_lag_s + the measured
  /// network delay): the command holds for one period and the servos answer
  /// it that much late, so its mean over [t + lag, t + T + lag] is what keeps
  /// the gaze still. false: the base's velocity at t_k.
  bool lead_loop_delay = true;
};

enum class BaseMotionVerdict : uint8_t {
  kAccepted = 0,
  kDisabled,         ///< egomotion.compensation is off: ignored
  kNotFinite,
  kNotOrthonormal,   ///< R^T R != I within the tolerance, or det R < 0
  kRateTooHigh,      ///< |omega| > max_rate_rad_s
  kSpeedTooHigh,     ///< |v| > max_speed_mps
  kStampBack,        ///< stamped before the last accepted sample
  kDuplicate,        ///< the same stamp as the last accepted sample
  kFuture,           ///< stamped after its arrival + max_future_s
};
inline constexpr int kBaseMotionVerdictCount = 9;
const char* to_string(BaseMotionVerdict v);

struct BaseMotionCounters {
  std::array<uint64_t, kBaseMotionVerdictCount> by_verdict{};
  uint64_t accepted() const { return by_verdict[0]; }
  uint64_t rejected() const {
    uint64_t n = 0;
    for (int i = 2; i < kBaseMotionVerdictCount; ++i) n += by_verdict[static_cast<size_t>(i)];
    return n;
  }
  uint64_t count(BaseMotionVerdict v) const { return by_verdict[static_cast<size_t>(v)]; }
};

/// What the controller does with the base's motion (CycleOutput::egomotion).
enum class EgomotionState : uint8_t {
  kOff = 0,           ///< no base motion (none ever accepted, or compensation off): the paper's controller
  kCompensating = 1,  ///< fresh base motion: target tracked in W, base motion fed forward
  kStale = 2,         ///< the stream stopped (max_age_s): base held where last seen, no compensation
};
const char* to_string(EgomotionState s);

/// Validates base-motion samples, keeps the recent accepted ones (a fixed
/// ring) and answers the base's pose at a past or present instant.
/// No allocation.
class BaseMotionGate {
 public:
  static constexpr size_t kHistory = 256;  ///< 1.28 s at 200 Hz: covers the estimator's max_age_s
  explicit BaseMotionGate(const EgomotionParams& params) : params_(params) {}
  /// One sample, arrived at now_s (controller clock). Counted.
  BaseMotionVerdict offer(const BaseMotion& s, double now_s);
  bool have() const { return count_ > 0; }
  /// A sample was accepted within max_age_s before now_s.
  bool fresh(double now_s) const { return have() && now_s - last_arrival_s_ <= params_.max_age_s; }
  /// Time since the last accepted sample arrived [s] (infinite if none).
  double age_s(double now_s) const;
  /// The base at t_s: interpolated between the accepted samples around it;
  /// before the oldest kept, the oldest; after the newest, the newest carried
  /// at constant velocity for at most max_age_s. Precondition: have().
  void pose_at(double t_s, BaseMotion& out) const;
  /// The base ahead at t_s: pose_at the newest sample's time, with omega and
  /// v carried at the accelerations seen over the last accel_span_s (or the
  /// longest span kept). For the feedforward's lead; precondition: have().
  void predict(double t_s, BaseMotion& out) const;
  static constexpr double kAccelSpanS = 0.02;  ///< span of the finite difference of omega and v [s]
  const BaseMotion& newest() const { return ring_[(head_ + count_ - 1) % kHistory]; }
  const BaseMotionCounters& counters() const { return counters_; }
  const EgomotionParams& params() const { return params_; }

 private:
  const BaseMotion& at(size_t i) const { return ring_[(head_ + i) % kHistory]; }  ///< i = 0: oldest
  EgomotionParams params_;
  std::array<BaseMotion, kHistory> ring_{};
  size_t head_ = 0, count_ = 0;
  double last_arrival_s_ = -1e300;
  BaseMotionCounters counters_;
};

}  // namespace gaze
