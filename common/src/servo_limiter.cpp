#include "gaze/servo_limiter.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gaze {

ServoLimiter::ServoLimiter(const HeadModel& model, const VecJ& accel_max_radps2, double period_s, double margin_rad,
                           double lag_s)
    : model_(model), accel_(accel_max_radps2), dt_(period_s), margin_(margin_rad), lag_(lag_s) {
  const int n = model.dof();
  if (accel_.size() != n) throw std::invalid_argument("ServoLimiter: one acceleration limit per joint is needed");
  for (int i = 0; i < n; ++i) {
    if (!(accel_[i] > 0.0)) throw std::invalid_argument("ServoLimiter: acceleration limits must be positive");
  }
  if (!(period_s > 0.0)) throw std::invalid_argument("ServoLimiter: period must be positive");
  out_ = VecJ::Zero(n);
  zero_ = VecJ::Zero(n);
}

void ServoLimiter::reset() { out_.setZero(); }

void ServoLimiter::resume_from(const VecJ& qd_radps) {
  for (int i = 0; i < out_.size(); ++i) {
    const double m = model_.joint(i).qd_max_radps;
    const double v = i < qd_radps.size() && std::isfinite(qd_radps[i]) ? qd_radps[i] : 0.0;
    out_[i] = std::clamp(v, -m, m);
  }
}

bool ServoLimiter::stopped() const {
  for (int i = 0; i < out_.size(); ++i) {
    if (out_[i] != 0.0) return false;
  }
  return true;
}

const VecJ& ServoLimiter::stop(const VecJ& q_rad, double ramp_fraction) { return step(zero_, q_rad, ramp_fraction); }

const VecJ& ServoLimiter::step(const VecJ& request_radps, const VecJ& q_rad, double ramp_fraction) {
  const int n = model_.dof();
  // Clamped to [0, 1]: never more than one period's change per step (a NaN: one period).
  const double ramp = std::isnan(ramp_fraction) ? 1.0 : std::clamp(ramp_fraction, 0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    const Joint& j = model_.joint(i);
    const double a = accel_[i];
    double v = request_radps[i];
    if (!std::isfinite(v)) v = 0.0;
    if (std::abs(v) > j.qd_max_radps) {
      v = std::copysign(j.qd_max_radps, v);
      ++counters_.velocity_clamped;
    }
    // Stopping-distance guard: the speed toward a limit must let the ramp stop
    // before it (one tick of travel and one tick of reaction accounted for).
    const double q = std::isfinite(q_rad[i]) ? q_rad[i] : j.centre_rad();
    // (The servos' lag carries the head about |v| * lag further than the command.)
    const double lag_travel = std::abs(out_[i]) * lag_;
    const double d_up = std::max(0.0, j.q_max_rad - margin_ - q - (out_[i] > 0.0 ? lag_travel : 0.0));
    const double d_dn = std::max(0.0, q - (j.q_min_rad + margin_) - (out_[i] < 0.0 ? lag_travel : 0.0));
    const double v_up = std::max(0.0, std::sqrt(2.0 * a * d_up) - a * dt_);
    const double v_dn = std::max(0.0, std::sqrt(2.0 * a * d_dn) - a * dt_);
    if (v > v_up) {
      v = v_up;
      ++counters_.position_guarded;
    } else if (v < -v_dn) {
      v = -v_dn;
      ++counters_.position_guarded;
    }
    // Acceleration ramp.
    const double dv_max = a * dt_ * ramp;
    const double dv = v - out_[i];
    if (std::abs(dv) > dv_max) {
      v = out_[i] + std::copysign(dv_max, dv);
      ++counters_.accel_limited;
    }
    out_[i] = v;
  }
  return out_;
}

}  // namespace gaze
