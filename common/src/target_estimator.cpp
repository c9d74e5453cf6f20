#include "gaze/target_estimator.hpp"

#include <algorithm>
#include <cmath>

namespace gaze {

const char* to_string(MeasurementVerdict v) {
  switch (v) {
    case MeasurementVerdict::kFused: return "fused";
    case MeasurementVerdict::kRejectedNotFinite: return "rejected: not finite";
    case MeasurementVerdict::kRejectedDuplicate: return "rejected: duplicate";
    case MeasurementVerdict::kRejectedOutOfOrder: return "rejected: out of order";
    case MeasurementVerdict::kRejectedTooOld: return "rejected: too old";
    case MeasurementVerdict::kRejectedFuture: return "rejected: capture time in the future";
  }
  return "unknown";
}

TargetEstimator::TargetEstimator(const EstimatorParams& params) : params_(params) { reset(); }

void TargetEstimator::reset() {
  initialised_ = false;
  x_f_.setZero();
  P_f_.setZero();
  x_k_.setZero();
  x_k1_.setZero();
  P_k_.setZero();
  t_f_ = 0.0;
  last_seq_ = 0;
  last_capture_s_ = 0.0;
  sigma_q_.setConstant(params_.b_sigma_q);
  last_nis_ = 0.0;
}

Eigen::Matrix3d TargetEstimator::transition(double dt) {
  Eigen::Matrix3d a;
  a << 1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0;
  return a;
}

Eigen::Matrix3d TargetEstimator::process_noise(double dt, double sigma_q) {
  const double t2 = dt * dt, t3 = t2 * dt, t4 = t3 * dt, t5 = t4 * dt;
  Eigen::Matrix3d q;
  q << t5 / 20.0, t4 / 8.0, t3 / 6.0, t4 / 8.0, t3 / 3.0, t2 / 2.0, t3 / 6.0, t2 / 2.0, dt;
  return sigma_q * sigma_q * q;
}

Eigen::Vector3d TargetEstimator::adapt_sigma_q(const Eigen::Vector3d& dp_m) const {
  Eigen::Vector3d s;
  // Beyond the paper: a target at rest (estimated speed below rest_speed_mps)
  // gets the lower floor rest_b_sigma_q, so that the filter stops amplifying
  // the camera noise into the prediction; a correction of a moving-off target
  // raises sigma_Q again through the a |dp| term at once.
  double speed2 = 0.0;
  for (int i = 0; i < 3; ++i) speed2 += x_f_[3 * i + 1] * x_f_[3 * i + 1];
  const bool rest = params_.rest_b_sigma_q > 0.0 && speed2 < params_.rest_speed_mps * params_.rest_speed_mps;
  const double floor = rest ? std::min(params_.rest_b_sigma_q, params_.b_sigma_q) : params_.b_sigma_q;
  for (int i = 0; i < 3; ++i) {
    const double raw = params_.adaptive ? params_.a_sigma_q * std::max(0.0, std::abs(dp_m[i]) - params_.deadband_m) + floor : floor;
    s[i] = std::clamp(raw, floor, std::max(floor, params_.sigma_q_max));
  }
  return s;
}

// The model is block diagonal per axis and R is diagonal, so with a block
// diagonal P (which initialisation gives and predict/update keep) the 9-state
// filter is exactly three independent 3-state filters; compute it that way.
void TargetEstimator::predict(const State& x, const Cov& P, double dt, State& x_out, Cov& P_out) const {
  const Eigen::Matrix3d a = transition(dt);
  P_out.setZero();
  for (int i = 0; i < 3; ++i) {
    const int o = 3 * i;
    x_out.segment<3>(o) = a * x.segment<3>(o);
    if (dt > 0.0) {
      P_out.block<3, 3>(o, o) = a * P.block<3, 3>(o, o) * a.transpose() + process_noise(dt, sigma_q_[i]);
    } else {
      P_out.block<3, 3>(o, o) = P.block<3, 3>(o, o);
    }
  }
}

void TargetEstimator::fuse(const Measurement& m, double t_fuse) {
  State x_pred;
  Cov P_pred;
  predict(x_f_, P_f_, t_fuse - t_f_, x_pred, P_pred);
  Eigen::Vector3d correction;
  double nis = 0.0;
  for (int i = 0; i < 3; ++i) {
    const int o = 3 * i;
    const double r = params_.sigma_r_m[i] * params_.sigma_r_m[i];
    const Eigen::Matrix3d& Pi = P_pred.block<3, 3>(o, o);
    const double s = Pi(0, 0) + r;  // H P H^T + R
    const double y = m.p_m[i] - x_pred[o];
    const Eigen::Vector3d k = Pi.col(0) / s;
    x_f_.segment<3>(o) = x_pred.segment<3>(o) + k * y;
    // Joseph form keeps P symmetric positive definite.
    Eigen::Matrix3d ikh = Eigen::Matrix3d::Identity();
    ikh.col(0) -= k;
    P_f_.block<3, 3>(o, o) = ikh * Pi * ikh.transpose() + r * k * k.transpose();
    correction[i] = k[0] * y;
    nis += y * y / s;
  }
  // Eq. (10): the new estimate minus the previous prediction of it.
  sigma_q_ = adapt_sigma_q(correction);
  last_nis_ = nis;
  t_f_ = t_fuse;
}

MeasurementVerdict TargetEstimator::add_measurement(const Measurement& m, double now_s) {
  auto reject = [](uint64_t& counter, MeasurementVerdict v) {
    ++counter;
    return v;
  };
  if (!(std::isfinite(m.capture_time_s) && m.p_m.allFinite() && std::isfinite(now_s))) {
    return reject(counters_.rejected_not_finite, MeasurementVerdict::kRejectedNotFinite);
  }
  if (m.capture_time_s > now_s + params_.max_future_s) {
    return reject(counters_.rejected_future, MeasurementVerdict::kRejectedFuture);
  }
  if (now_s - m.capture_time_s > params_.max_age_s) {
    return reject(counters_.rejected_too_old, MeasurementVerdict::kRejectedTooOld);
  }
  if (initialised_) {
    if (m.seq == last_seq_ || m.capture_time_s == last_capture_s_) {
      return reject(counters_.rejected_duplicate, MeasurementVerdict::kRejectedDuplicate);
    }
    if (m.capture_time_s < last_capture_s_ || m.seq < last_seq_) {
      return reject(counters_.rejected_out_of_order, MeasurementVerdict::kRejectedOutOfOrder);
    }
  }
  double t_fuse = params_.fuse_at_capture ? m.capture_time_s : now_s;
  if (!initialised_) {
    x_f_.setZero();
    P_f_.setZero();
    for (int i = 0; i < 3; ++i) {
      const int o = 3 * i;
      x_f_[o] = m.p_m[i];
      P_f_(o, o) = params_.sigma_r_m[i] * params_.sigma_r_m[i];
      P_f_(o + 1, o + 1) = params_.init_sigma_v_mps * params_.init_sigma_v_mps;
      P_f_(o + 2, o + 2) = params_.init_sigma_a_mps2 * params_.init_sigma_a_mps2;
    }
    t_f_ = t_fuse;
    sigma_q_.setConstant(params_.b_sigma_q);
    initialised_ = true;
  } else {
    t_fuse = std::max(t_fuse, t_f_);  // arrival mode: never fuse before the previous fusion
    fuse(m, t_fuse);
  }
  last_seq_ = m.seq;
  last_capture_s_ = m.capture_time_s;
  ++counters_.fused;
  return MeasurementVerdict::kFused;
}

void TargetEstimator::predict_to(double t_k_s) {
  if (!initialised_) return;
  predict(x_f_, P_f_, t_k_s - t_f_, x_k_, P_k_);
  const Eigen::Matrix3d a = transition(params_.period_s);
  for (int i = 0; i < 3; ++i) x_k1_.segment<3>(3 * i) = a * x_k_.segment<3>(3 * i);
}

}  // namespace gaze
