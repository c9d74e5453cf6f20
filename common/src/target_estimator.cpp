#include "gaze/target_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace gaze {
namespace {

using State = TargetEstimator::State;
using Cov = TargetEstimator::Cov;

// Moment matching of the mixture sum_i w_i (x_i, P_i), sum w_i = 1, per axis
// block: the cross-axis terms of the spread are dropped, as the rest of the
// filter keeps P block diagonal. A component of weight 0 takes no part.
template <size_t N>
void mix_n(const std::array<double, N>& w, const std::array<State, N>& xs, const std::array<Cov, N>& Ps, State& x,
           Cov& P) {
  x.setZero();
  for (size_t i = 0; i < N; ++i) {
    if (w[i] != 0.0) x += w[i] * xs[i];
  }
  P.setZero();
  for (int a = 0; a < 3; ++a) {
    const int o = 3 * a;
    for (size_t i = 0; i < N; ++i) {
      if (w[i] == 0.0) continue;
      const Eigen::Vector3d d = xs[i].template segment<3>(o) - x.template segment<3>(o);
      P.block<3, 3>(o, o) += w[i] * (Ps[i].template block<3, 3>(o, o) + d * d.transpose());
    }
  }
}

std::array<double, 5> weights(const Eigen::Matrix<double, 5, 1>& mu) { return {mu[0], mu[1], mu[2], mu[3], mu[4]}; }

}  // namespace

const char* to_string(MeasurementVerdict v) {
  switch (v) {
    case MeasurementVerdict::kFused: return "fused";
    case MeasurementVerdict::kRejectedNotFinite: return "rejected: not finite";
    case MeasurementVerdict::kRejectedDuplicate: return "rejected: duplicate";
    case MeasurementVerdict::kRejectedOutOfOrder: return "rejected: out of order";
    case MeasurementVerdict::kRejectedTooOld: return "rejected: too old";
    case MeasurementVerdict::kRejectedFuture: return "rejected: capture time in the future";
    case MeasurementVerdict::kRejectedNoTargetSlot: return "rejected: a new target id and every estimator serves a recently seen target";
  }
  return "unknown";
}

TargetEstimator::TargetEstimator(const EstimatorParams& params) : params_(params) {
  active_[static_cast<size_t>(n_active_++)] = kSteady;
  for (int k = 0; k < kMaxSmooth; ++k) {
    if (params_.imm_smooth_sigma_q[static_cast<size_t>(k)] > 0.0) active_[static_cast<size_t>(n_active_++)] = kSmooth0 + k;
  }
  active_[static_cast<size_t>(n_active_++)] = kManoeuvre;
  reset();
}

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
  x_m_.fill(State::Zero());
  P_m_.fill(Cov::Zero());
  mu_ = initial_mu();
}

void TargetEstimator::add_velocity(const Eigen::Vector3d& dv) {
  if (!initialised_ || !dv.allFinite()) return;
  for (int i = 0; i < 3; ++i) {
    x_f_[3 * i + 1] += dv[i];
    x_k_[3 * i + 1] += dv[i];
    for (int j = kSmooth0; j < kModels; ++j) x_m_[static_cast<size_t>(j)][3 * i + 1] += dv[i];
  }
  // A target at rest in the old frame is not at rest in the new one: from
  // 0.05 m/s (2.6 deg/s at 1.1 m) the steady model's share goes to the
  // manoeuvring model (at the mixture's position), which carries dv
  // (EgomotionClosedLoop.StreamOutageFallsBackSafely: the peak at the
  // fallback 5.30 -> 4.03 deg).
  if (params_.imm && dv.squaredNorm() >= 0.05 * 0.05 && mu_[kSteady] > 1e-6) {
    for (int i = 0; i < 3; ++i) x_m_[kManoeuvre][3 * i] = x_f_[3 * i];
    mu_[kManoeuvre] += mu_[kSteady] - 1e-6;
    mu_[kSteady] = 1e-6;
  }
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
  predict_with(x, P, dt, sigma_q_, x_out, P_out);
}

void TargetEstimator::predict_static(const State& x, const Cov& P, double dt, State& x_out, Cov& P_out) const {
  // The target at rest: the position random-walks with density
  // imm_steady_sigma_q [m/sqrt(s)], velocity and acceleration are zero.
  P_out.setZero();
  x_out.setZero();
  const double walk = params_.imm_steady_sigma_q * params_.imm_steady_sigma_q * std::max(dt, 0.0);
  for (int i = 0; i < 3; ++i) {
    const int o = 3 * i;
    x_out[o] = x[o];
    P_out(o, o) = P(o, o) + walk;
    P_out(o + 1, o + 1) = 1e-8;
    P_out(o + 2, o + 2) = 1e-8;
  }
}

void TargetEstimator::predict_with(const State& x, const Cov& P, double dt, const Eigen::Vector3d& sigma_q,
                                   State& x_out, Cov& P_out) const {
  const Eigen::Matrix3d a = transition(dt);
  P_out.setZero();
  for (int i = 0; i < 3; ++i) {
    const int o = 3 * i;
    x_out.segment<3>(o) = a * x.segment<3>(o);
    if (dt > 0.0) {
      P_out.block<3, 3>(o, o) = a * P.block<3, 3>(o, o) * a.transpose() + process_noise(dt, sigma_q[i]);
    } else {
      P_out.block<3, 3>(o, o) = P.block<3, 3>(o, o);
    }
  }
}

Eigen::Vector3d TargetEstimator::update(const Measurement& m, State& x, Cov& P, double& nis,
                                        double& log_likelihood) const {
  Eigen::Vector3d correction;
  for (int i = 0; i < 3; ++i) {
    const int o = 3 * i;
    const double r = measurement_variance(m, i);
    const Eigen::Matrix3d Pi = P.block<3, 3>(o, o);
    const double s = Pi(0, 0) + r;  // H P H^T + R
    const double y = m.p_m[i] - x[o];
    const Eigen::Vector3d k = Pi.col(0) / s;
    x.segment<3>(o) += k * y;
    // Joseph form keeps P symmetric positive definite.
    Eigen::Matrix3d ikh = Eigen::Matrix3d::Identity();
    ikh.col(0) -= k;
    P.block<3, 3>(o, o) = ikh * Pi * ikh.transpose() + r * k * k.transpose();
    correction[i] = k[0] * y;
    nis += y * y / s;
    log_likelihood += -0.5 * (y * y / s + std::log(2.0 * std::numbers::pi * s));
  }
  return correction;
}

void TargetEstimator::fuse(const Measurement& m, double t_fuse) {
  if (params_.imm) {
    fuse_imm(m, t_fuse);
    return;
  }
  State x_pred;
  Cov P_pred;
  predict(x_f_, P_f_, t_fuse - t_f_, x_pred, P_pred);
  double nis = 0.0, log_l = 0.0;
  const Eigen::Vector3d correction = update(m, x_pred, P_pred, nis, log_l);
  x_f_ = x_pred;
  P_f_ = P_pred;
  // Eq. (10): the new estimate minus the previous prediction of it.
  sigma_q_ = adapt_sigma_q(correction);
  last_nis_ = nis;
  t_f_ = t_fuse;
}

// IMM (Blom and Bar-Shalom): mix the models' states with the switching
// probabilities, predict and update each with its own dynamics, reweight by
// the likelihoods, and combine. The covariances are kept block diagonal per
// axis (the cross-axis terms of the mixing spread are dropped), as the rest of
// the filter assumes. The models are the steady one, the smooth ones (each
// imm_smooth_sigma_q > 0, up to kMaxSmooth) and the manoeuvring one; an
// unused slot keeps probability 0 and takes no part.
void TargetEstimator::predict_model(int j, const State& x, const Cov& P, double dt_s, State& x_out, Cov& P_out) const {
  if (j == kSteady) {
    predict_static(x, P, dt_s, x_out, P_out);
  } else if (j == kManoeuvre) {
    predict_with(x, P, dt_s, sigma_q_, x_out, P_out);
  } else {
    predict_with(x, P, dt_s, Eigen::Vector3d::Constant(params_.imm_smooth_sigma_q[static_cast<size_t>(j - kSmooth0)]),
                 x_out, P_out);
  }
}

void TargetEstimator::fuse_imm(const Measurement& m, double t_fuse) {
  const double dt = t_fuse - t_f_;
  const int n_smooth = n_active_ - 2;
  auto stay = [&](int j) {
    return j == kSteady ? params_.imm_stay_steady : j == kManoeuvre ? params_.imm_stay_manoeuvre : params_.imm_stay_smooth;
  };
  // p_switch(i, j) = P(i -> j) per fusion: stay_i, the rest shared evenly;
  // but a smooth model is entered from the steady and the manoeuvring model
  // with imm_enter_smooth only (0: only when its likelihood lifts it from the
  // floor of 1e-6, so that a fast target passing through a slow phase is not
  // handed to it on the prior alone).
  Matrix5 p_switch = Matrix5::Zero();
  for (int a = 0; a < n_active_; ++a) {
    const int i = active_[a];
    for (int b = 0; b < n_active_; ++b) {
      const int j = active_[b];
      if (i == j) {
        p_switch(i, j) = stay(i);
      } else if ((i == kSteady || i == kManoeuvre) && n_smooth > 0) {
        const bool to_smooth = j != kSteady && j != kManoeuvre;
        // (the configuration keeps n_smooth * enter below 1 - stay; clamped for direct callers)
        p_switch(i, j) = to_smooth ? params_.imm_enter_smooth : std::max(0.0, 1.0 - stay(i) - n_smooth * params_.imm_enter_smooth);
      } else {
        p_switch(i, j) = (1.0 - stay(i)) / (n_active_ - 1);
      }
    }
  }
  const Vector5 c = p_switch.transpose() * mu_;  // predicted model probabilities
  // The static model says nothing about velocity and acceleration: seen from
  // a moving model it is the moving models' state with the static model's
  // position (covariance rows scaled to keep the correlations), so that
  // mixing a resting target into a moving model does not pin its velocity to
  // zero with a vanishing variance (which would delay the start of a motion).
  std::array<State, kModels> x_src = x_m_;
  std::array<Cov, kModels> P_src = P_m_;
  if (n_smooth > 0) {
    std::array<double, kModels> w{};
    const double moving = 1.0 - mu_[kSteady];
    for (int b = 1; b < n_active_; ++b) w[static_cast<size_t>(active_[b])] = mu_[active_[b]] / moving;
    mix_n(w, x_m_, P_m_, x_src[kSteady], P_src[kSteady]);
  } else {
    x_src[kSteady] = x_m_[kManoeuvre];
    P_src[kSteady] = P_m_[kManoeuvre];
  }
  const Cov moving_P = P_src[kSteady];
  for (int a = 0; a < 3; ++a) {
    const int o = 3 * a;
    x_src[kSteady][o] = x_m_[kSteady][o];
    const double scale = std::sqrt(P_m_[kSteady](o, o) / std::max(moving_P(o, o), 1e-30));
    P_src[kSteady].block<1, 3>(o, o) *= scale;
    P_src[kSteady].block<3, 1>(o, o) *= scale;
  }
  Vector5 log_l = Vector5::Zero(), nis = Vector5::Zero();
  Eigen::Vector3d correction_manoeuvre = Eigen::Vector3d::Zero();
  for (int b = 0; b < n_active_; ++b) {
    const int j = active_[b];
    std::array<double, kModels> w{};
    for (int a = 0; a < n_active_; ++a) w[static_cast<size_t>(active_[a])] = p_switch(active_[a], j) * mu_[active_[a]] / c[j];
    State x_mixed;
    Cov P_mixed;
    mix_n(w, x_src, P_src, x_mixed, P_mixed);
    predict_model(j, x_mixed, P_mixed, dt, x_m_[j], P_m_[j]);
    const Eigen::Vector3d corr = update(m, x_m_[j], P_m_[j], nis[j], log_l[j]);
    if (j == kManoeuvre) correction_manoeuvre = corr;
  }
  // mu_j = c_j L_j / sum, computed in logs (likelihoods of far-off
  // measurements underflow).
  double top = -std::numeric_limits<double>::infinity();
  for (int b = 0; b < n_active_; ++b) top = std::max(top, log_l[active_[b]]);
  Vector5 w = Vector5::Zero();
  for (int b = 0; b < n_active_; ++b) w[active_[b]] = c[active_[b]] * std::exp(log_l[active_[b]] - top);
  const double sum = w.sum();
  if (sum > 0.0 && std::isfinite(sum)) {
    mu_ = w / sum;
  } else {
    mu_.setZero();
    mu_[kManoeuvre] = 1.0;
  }
  // Keep every active_ model alive: a model at probability 0 could never come back.
  for (int b = 0; b < n_active_; ++b) mu_[active_[b]] = std::max(mu_[active_[b]], 1e-6);
  mu_ /= mu_.sum();
  mix_n(weights(mu_), x_m_, P_m_, x_f_, P_f_);
  // Eq. (10) drives the manoeuvring model, from its own correction.
  sigma_q_ = adapt_sigma_q(correction_manoeuvre);
  last_nis_ = mu_.dot(nis);
  t_f_ = t_fuse;
}

TargetEstimator::Vector5 TargetEstimator::initial_mu() const {
  Vector5 mu = Vector5::Zero();
  for (int b = 0; b < n_active_; ++b) mu[active_[b]] = 1.0 / n_active_;
  return mu;
}

double TargetEstimator::smooth_probability() const {
  if (!params_.imm) return 0.0;
  double p = 0.0;
  for (int k = 0; k < kMaxSmooth; ++k) {
    if (params_.imm_smooth_sigma_q[static_cast<size_t>(k)] > 0.0) p += mu_[kSmooth0 + k];
  }
  return p;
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
    start_at(m, t_fuse);
  } else {
    t_fuse = std::max(t_fuse, t_f_);  // arrival mode: never fuse before the previous fusion
    double jump_m = 0.0;
    if (params_.jump_reset_nis > 0.0 && innovation_nis(m, t_fuse, jump_m) > params_.jump_reset_nis &&
        jump_m >= params_.jump_reset_min_m) {
      // A jump (a target re-detected elsewhere, a switch of target): no
      // motion model explains it, and fusing it would turn it into a huge
      // velocity that the prediction then overshoots with. Start afresh there.
      start_at(m, t_fuse);
      ++counters_.jump_resets;
    } else {
      fuse(m, t_fuse);
    }
  }
  last_seq_ = m.seq;
  last_capture_s_ = m.capture_time_s;
  ++counters_.fused;
  return MeasurementVerdict::kFused;
}

void TargetEstimator::start_at(const Measurement& m, double t_fuse) {
  x_f_.setZero();
  P_f_.setZero();
  for (int i = 0; i < 3; ++i) {
    const int o = 3 * i;
    x_f_[o] = m.p_m[i];
    P_f_(o, o) = measurement_variance(m, i);
    P_f_(o + 1, o + 1) = params_.init_sigma_v_mps * params_.init_sigma_v_mps;
    P_f_(o + 2, o + 2) = params_.init_sigma_a_mps2 * params_.init_sigma_a_mps2;
  }
  t_f_ = t_fuse;
  sigma_q_.setConstant(params_.b_sigma_q);
  x_m_.fill(x_f_);
  P_m_.fill(P_f_);
  mu_ = initial_mu();
  initialised_ = true;
}

double TargetEstimator::innovation_nis(const Measurement& m, double t_fuse, double& distance_m) const {
  // Against the combined estimate predicted to t_fuse (the manoeuvring model's
  // dynamics: the wider of the two), per axis.
  State x;
  Cov P;
  predict(params_.imm ? x_m_[kManoeuvre] : x_f_, params_.imm ? P_m_[kManoeuvre] : P_f_, t_fuse - t_f_, x, P);
  if (params_.imm) {
    // The position: the models' mixture (each predicted with its dynamics).
    Eigen::Vector3d pos_mix = Eigen::Vector3d::Zero();
    for (int b = 0; b < n_active_; ++b) {
      const int j = active_[b];
      State xj;
      Cov Pj;
      if (j == kManoeuvre) {
        xj = x;
      } else {
        predict_model(j, x_m_[j], P_m_[j], t_fuse - t_f_, xj, Pj);
      }
      pos_mix += mu_[j] * pos(xj);
    }
    for (int i = 0; i < 3; ++i) x[3 * i] = pos_mix[i];
  }
  double nis = 0.0, d2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double y = m.p_m[i] - x[3 * i];
    nis += y * y / (P(3 * i, 3 * i) + measurement_variance(m, i));
    d2 += y * y;
  }
  distance_m = std::sqrt(d2);
  return nis;
}

void TargetEstimator::set_truth(double t_s, const Eigen::Vector3d& p_m, const Eigen::Vector3d& v_mps,
                                const Eigen::Vector3d& a_mps2) {
  x_f_.setZero();
  P_f_.setZero();
  for (int i = 0; i < 3; ++i) {
    x_f_[3 * i] = p_m[i];
    x_f_[3 * i + 1] = v_mps[i];
    x_f_[3 * i + 2] = a_mps2[i];
    for (int j = 0; j < 3; ++j) P_f_(3 * i + j, 3 * i + j) = 1e-12;
  }
  x_m_.fill(x_f_);
  P_m_.fill(P_f_);
  // The manoeuvring model: it carries velocity and acceleration.
  mu_.setZero();
  for (int b = 0; b < n_active_; ++b) mu_[active_[b]] = 1e-6;
  mu_[kManoeuvre] = 1.0 - (n_active_ - 1) * 1e-6;
  t_f_ = t_s;
  last_capture_s_ = t_s;
  ++last_seq_;
  initialised_ = true;
  ++counters_.fused;
}

void TargetEstimator::predict_to(double t_k_s) {
  if (!initialised_) return;
  // Beyond the paper: the state handed to the control law is extrapolated
  // over only a fraction of the time since the last fusion (the vision
  // latency plus the time since the frame, 40-90 ms here); the feedback
  // closes the rest. The constant-acceleration extrapolation of a noisy
  // velocity and acceleration over that horizon costs more than the lag it
  // removes (docs/QUALITY.md). 1 = the paper's full prediction.
  if (t_k_s > t_f_) t_k_s = t_f_ + params_.extrapolation_fraction * (t_k_s - t_f_);
  if (params_.imm) {
    // Each model predicts to t_k with its own dynamics; the estimate is their
    // mixture with the probabilities of the last fusion.
    std::array<State, kModels> xp{};
    std::array<Cov, kModels> Pp{};
    for (int b = 0; b < n_active_; ++b) predict_model(active_[b], x_m_[active_[b]], P_m_[active_[b]], t_k_s - t_f_, xp[active_[b]], Pp[active_[b]]);
    mix_n(weights(mu_), xp, Pp, x_k_, P_k_);
  } else {
    predict(x_f_, P_f_, t_k_s - t_f_, x_k_, P_k_);
  }
  const Eigen::Matrix3d a = transition(params_.period_s);
  for (int i = 0; i < 3; ++i) x_k1_.segment<3>(3 * i) = a * x_k_.segment<3>(3 * i);
}

}  // namespace gaze
