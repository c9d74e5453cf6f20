#include "gaze/egomotion.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace gaze {
namespace {

/// exp([w]x dt) for a rotation vector w dt.
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& rv) {
  const double a = rv.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, rv / a).toRotationMatrix();
}

}  // namespace

BaseMotion extrapolate(const BaseMotion& b, double t_s) {
  BaseMotion o = b;
  const double dt = t_s - b.t_s;
  o.t_s = t_s;
  o.R_wb = exp_so3(b.omega_w_radps * dt) * b.R_wb;
  o.p_wb_m = b.p_wb_m + b.v_w_mps * dt;
  return o;
}

BaseMotion interpolate(const BaseMotion& a, const BaseMotion& b, double t_s) {
  const double span = b.t_s - a.t_s;
  const double w = span > 0.0 ? std::clamp((t_s - a.t_s) / span, 0.0, 1.0) : 1.0;
  BaseMotion o = b;
  o.t_s = t_s;
  const Eigen::Quaterniond qa(a.R_wb), qb(b.R_wb);
  o.R_wb = qa.slerp(w, qb).toRotationMatrix();
  o.p_wb_m = a.p_wb_m + w * (b.p_wb_m - a.p_wb_m);
  o.omega_w_radps = a.omega_w_radps + w * (b.omega_w_radps - a.omega_w_radps);
  o.v_w_mps = a.v_w_mps + w * (b.v_w_mps - a.v_w_mps);
  return o;
}

// --- BaseMotionGate ---------------------------------------------------------

const char* to_string(BaseMotionVerdict v) {
  switch (v) {
    case BaseMotionVerdict::kAccepted: return "accepted";
    case BaseMotionVerdict::kDisabled: return "ignored: egomotion compensation off";
    case BaseMotionVerdict::kNotFinite: return "rejected: not finite";
    case BaseMotionVerdict::kNotOrthonormal: return "rejected: rotation not orthonormal";
    case BaseMotionVerdict::kRateTooHigh: return "rejected: angular rate above egomotion.max_rate_rad_s";
    case BaseMotionVerdict::kSpeedTooHigh: return "rejected: speed above egomotion.max_speed_mps";
    case BaseMotionVerdict::kStampBack: return "rejected: stamp before the last accepted one";
    case BaseMotionVerdict::kDuplicate: return "rejected: duplicate stamp";
    case BaseMotionVerdict::kFuture: return "rejected: stamp in the future";
  }
  return "unknown";
}

const char* to_string(EgomotionState s) {
  switch (s) {
    case EgomotionState::kOff: return "OFF";
    case EgomotionState::kCompensating: return "COMPENSATING";
    case EgomotionState::kStale: return "STALE";
  }
  return "UNKNOWN";
}

BaseMotionVerdict BaseMotionGate::offer(const BaseMotion& s, double now_s) {
  auto verdict = [&](BaseMotionVerdict v) {
    ++counters_.by_verdict[static_cast<size_t>(v)];
    return v;
  };
  if (!(std::isfinite(s.t_s) && std::isfinite(now_s) && s.R_wb.allFinite() && s.p_wb_m.allFinite() &&
        s.omega_w_radps.allFinite() && s.v_w_mps.allFinite())) {
    return verdict(BaseMotionVerdict::kNotFinite);
  }
  const double ortho = (s.R_wb.transpose() * s.R_wb - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(ortho <= params_.orthonormal_tolerance) || !(s.R_wb.determinant() > 0.0)) return verdict(BaseMotionVerdict::kNotOrthonormal);
  if (!(s.omega_w_radps.norm() <= params_.max_rate_rad_s)) return verdict(BaseMotionVerdict::kRateTooHigh);
  if (!(s.v_w_mps.norm() <= params_.max_speed_mps)) return verdict(BaseMotionVerdict::kSpeedTooHigh);
  if (s.t_s > now_s + params_.max_future_s) return verdict(BaseMotionVerdict::kFuture);
  if (have()) {
    if (s.t_s < newest().t_s) return verdict(BaseMotionVerdict::kStampBack);
    if (s.t_s == newest().t_s) return verdict(BaseMotionVerdict::kDuplicate);
  }
  if (count_ == kHistory) {
    head_ = (head_ + 1) % kHistory;
    --count_;
  }
  ring_[(head_ + count_) % kHistory] = s;
  ++count_;
  last_arrival_s_ = now_s;
  return verdict(BaseMotionVerdict::kAccepted);
}

void BaseMotionGate::predict(double t_s, BaseMotion& out) const {
  const BaseMotion& last = newest();
  pose_at(t_s, out);
  // The oldest sample at least kAccelSpanS before the newest (or the oldest kept).
  size_t j = count_ - 1;
  while (j > 0 && last.t_s - at(j).t_s < kAccelSpanS) --j;
  const BaseMotion& old = at(j);
  const double span = last.t_s - old.t_s;
  if (!(span > 0.0)) return;
  const double ahead = std::min(t_s, last.t_s + params_.max_age_s) - last.t_s;
  out.omega_w_radps = last.omega_w_radps + (last.omega_w_radps - old.omega_w_radps) * (ahead / span);
  out.v_w_mps = last.v_w_mps + (last.v_w_mps - old.v_w_mps) * (ahead / span);
}

double BaseMotionGate::age_s(double now_s) const { return have() ? now_s - last_arrival_s_ : INFINITY; }

void BaseMotionGate::pose_at(double t_s, BaseMotion& out) const {
  const BaseMotion& last = newest();
  if (!(t_s < last.t_s)) {
    out = extrapolate(last, std::min(t_s, last.t_s + params_.max_age_s));
    out.t_s = t_s;
    return;
  }
  if (t_s <= at(0).t_s) {
    out = at(0);
    return;
  }
  // Newest first: the instants asked for are recent (capture times, t_k).
  for (size_t i = count_ - 1; i > 0; --i) {
    if (at(i - 1).t_s <= t_s) {
      out = interpolate(at(i - 1), at(i), t_s);
      return;
    }
  }
  out = at(0);
}

}  // namespace gaze
