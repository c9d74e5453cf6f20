#include "gaze/egomotion_state.hpp"

#include <cmath>

namespace gaze {

BaseMotionVerdict Egomotion::offer(const BaseMotion& b, double now_s) {
  if (!params_.compensation) return BaseMotionVerdict::kDisabled;
  return gate_.offer(b, now_s);
}

const BaseMotion& Egomotion::base_at(double t_s) {
  if (state_ != EgomotionState::kCompensating) return held_;
  gate_.pose_at(t_s, scratch_);
  return scratch_;
}

EgomotionChange Egomotion::update(double now_s) {
  if (!params_.compensation || !gate_.have()) return EgomotionChange::kNone;  // OFF: the paper's controller
  const bool fresh = gate_.fresh(now_s);
  if (fresh && state_ != EgomotionState::kCompensating) {
    const EgomotionChange c = state_ == EgomotionState::kOff ? EgomotionChange::kStarted : EgomotionChange::kResumed;
    state_ = EgomotionState::kCompensating;
    return c;
  }
  if (!fresh && state_ == EgomotionState::kCompensating) {
    // Stale: the base is held where it was last seen, at rest. The filter's
    // frame stays continuous, and the base's motion from now on is seen as
    // target motion: the paper's controller, never an extrapolated base.
    held_ = gate_.newest();
    held_.omega_w_radps.setZero();
    held_.v_w_mps.setZero();
    state_ = EgomotionState::kStale;
    ++fallbacks_;
    return EgomotionChange::kLost;
  }
  return EgomotionChange::kNone;
}

Eigen::Vector3d Egomotion::fallback_velocity_change_w(const Eigen::Vector3d& p_w) const {
  const BaseMotion& b = gate_.newest();
  return -(b.v_w_mps + b.omega_w_radps.cross(p_w - b.p_wb_m));
}

void Egomotion::into_base(double t_s, double period_s, double stop_lag_s, double loop_delay_s, Eigen::Vector3d& estimate_m,
                          Eigen::Vector3d& prediction_m) {
  // The filter tracks the target in W. Into B with the base now; the
  // prediction one period ahead moves by the target's velocity relative
  // to the moving base (the vestibulo-ocular reflex in the feedforward):
  // v_rel_B = R^T (v_W - v_base - omega x (p_W - p_base)).
  const BaseMotion& b = base_at(t_s);
  const double T_e = period_s;
  const Eigen::Vector3d p_w = estimate_m;
  const Eigen::Vector3d v_w = (prediction_m - p_w) / T_e;
  estimate_m = to_base(b, p_w);
  // The base's part at t + lead (EgomotionParams::lead_loop_delay).
  lead_ = b;
  if (state_ == EgomotionState::kCompensating && params_.lead_loop_delay) {
    const double lead_s = 0.5 * T_e + stop_lag_s + (std::isfinite(loop_delay_s) ? loop_delay_s : 0.0);
    gate_.predict(t_s + lead_s, lead_);
  }
  prediction_m = estimate_m + T_e * relative_velocity_b(lead_, p_w, v_w);
}

}  // namespace gaze
