#pragma once
/// The controller's side of egomotion compensation (docs/CORE.md "Egomotion
/// compensation"): the base-motion samples it accepted (BaseMotionGate) and
/// what it does with them, a small state machine:
///
///     OFF ---------- first accepted sample, fresh ----------> COMPENSATING   (kStarted)
///     COMPENSATING -- none accepted for max_age_s ----------> STALE          (kLost)
///     STALE -------- an accepted sample, fresh again -------> COMPENSATING   (kResumed)
///
/// COMPENSATING: the targets are tracked in W, the base's pose at an instant
/// is the gate's; STALE: the base is held where it was last seen, at rest
/// (never extrapolated), and its motion from then on is seen as target
/// motion. With compensation off (egomotion.compensation false) or no sample
/// ever accepted the state stays OFF: the paper's controller. What changes
/// with the state (the filters restart on kStarted / kResumed, their velocity
/// is handed over on kLost, the events) is the caller's (GazeController).
/// Pure, no allocation, never throws.
#include "gaze/egomotion.hpp"

#include <Eigen/Core>

#include <cstdint>

namespace gaze {

/// A change of the egomotion state found by Egomotion::update.
enum class EgomotionChange : uint8_t {
  kNone = 0,
  kStarted,  ///< OFF -> COMPENSATING: base motion received
  kResumed,  ///< STALE -> COMPENSATING: fresh again
  kLost,     ///< COMPENSATING -> STALE: the stream stopped
};

class Egomotion {
 public:
  explicit Egomotion(const EgomotionParams& params) : params_(params), gate_(params) {}
  /// A base-motion sample that arrived at now_s: kDisabled when compensation
  /// is off, else the gate's verdict (kept when accepted).
  BaseMotionVerdict offer(const BaseMotion& b, double now_s);
  /// The state at now_s; returns the change (kNone: none).
  EgomotionChange update(double now_s);
  EgomotionState state() const { return state_; }
  /// Fallbacks to no compensation (kLost) since start.
  uint64_t fallbacks() const { return fallbacks_; }
  const BaseMotionGate& gate() const { return gate_; }
  /// Since the last accepted sample arrived [s] (infinite if none).
  double age_s(double now_s) const { return gate_.age_s(now_s); }
  /// The base pose used for an instant: the gate's (COMPENSATING) or the one
  /// held (STALE). Precondition: state() != kOff. Valid until the next call.
  const BaseMotion& base_at(double t_s);
  /// The base held in STALE: the newest sample with zero velocities.
  const BaseMotion& held() const { return held_; }
  /// The fallback's hand-over for a filter whose estimate is at p_w [m, W]:
  /// the velocity change that makes its velocity in W the target's velocity
  /// seen from the held frame, -(v_b + omega_b x (p_w - p_b)) with the
  /// newest sample [m/s, W]. For the update that returned kLost.
  Eigen::Vector3d fallback_velocity_change_w(const Eigen::Vector3d& p_w) const;
  /// A target tracked in W (estimate_m now, prediction_m one period_s ahead)
  /// into B with the base at t_s: the estimate by the base now; the
  /// prediction moves by the target's velocity relative to the moving base,
  /// v_rel_B = R^T (v_W - v_base - omega x (p_W - p_base)) (the
  /// vestibulo-ocular reflex in the feedforward), the base carried ahead by
  /// half a period plus stop_lag_s and the finite loop_delay_s when
  /// compensating with egomotion.lead_loop_delay. Precondition: state() != kOff.
  void into_base(double t_s, double period_s, double stop_lag_s, double loop_delay_s, Eigen::Vector3d& estimate_m,
                 Eigen::Vector3d& prediction_m);

 private:
  EgomotionParams params_;
  BaseMotionGate gate_;
  EgomotionState state_ = EgomotionState::kOff;
  BaseMotion held_;  ///< STALE: the base as last seen, at rest
  BaseMotion scratch_, lead_;
  uint64_t fallbacks_ = 0;
};

}  // namespace gaze
