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
/// Also here: the controller's intake of base-motion samples (BaseMotionGate).
/// Pure, no middleware; everything per cycle is allocation free.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>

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

// The simulator's base motions (torso-yaw, walk, a CSV of poses) and its
// IMU: gaze/base_motion_sim.hpp (gaze_sim); SimImuParams: gaze/sim_params.hpp.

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
