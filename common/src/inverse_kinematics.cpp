#include "gaze/inverse_kinematics.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace gaze {
namespace {

// Position strictly inside the range, so that eq. (18) stays finite.
double inside(const Joint& j, double q_rad) {
  const double eps = 1e-6 * j.range_rad();
  return std::clamp(q_rad, j.q_min_rad + eps, j.q_max_rad - eps);
}

}  // namespace

double joint_limit_cost(const Joint& j, double q_rad) {
  const double q = inside(j, q_rad);
  const double r = j.range_rad();
  return r * r / (4.0 * (j.q_max_rad - q) * (q - j.q_min_rad));
}

double joint_limit_cost_gradient(const Joint& j, double q_rad) {
  const double q = inside(j, q_rad);
  const double r = j.range_rad();
  const double up = j.q_max_rad - q, lo = q - j.q_min_rad;
  return r * r * (2.0 * q - j.q_max_rad - j.q_min_rad) / (4.0 * up * up * lo * lo);
}

double velocity_cost_gradient(double qd_radps, double qd_max_radps) {
  const double m2 = qd_max_radps * qd_max_radps;
  const double den = m2 - qd_radps * qd_radps;
  return 2.0 * m2 * qd_radps / (den * den);
}

double posture_cost(const HeadModel& model, const VecJ& q_rad) {
  double h = 0.0;
  for (int i = 0; i < model.dof(); ++i) {
    const double e = (q_rad[i] - model.joint(i).centre_rad()) / model.joint(i).range_rad();
    h += e * e;
  }
  return h / (2.0 * model.dof());  // 1/12 for the paper's six joints
}

void posture_cost_gradient(const HeadModel& model, const VecJ& q_rad, VecJ& grad) {
  grad.resize(model.dof());
  for (int i = 0; i < model.dof(); ++i) {
    const double r = model.joint(i).range_rad();
    grad[i] = (q_rad[i] - model.joint(i).centre_rad()) / (model.dof() * r * r);
  }
}

double self_motion_gain(const IkParams& p, double v) {
  const double v0 = p.k0_zero_speed_radps, d = p.k0_at_rest;
  if (v >= v0 || v0 <= 0.0) return 0.0;
  const double a = 2.0 * d / (v0 * v0 * v0), b = -3.0 * d / (v0 * v0);
  return std::max(0.0, a * v * v * v + b * v * v + d);
}

namespace {

// The damped SVD pseudoinverse of an R x n matrix through the R x R
// eigen-decomposition of A A^T (R = 2: the pointing task; 3: with vergence).
template <int R, class Jac, class Pinv>
double damped_pinv_rows(const Jac& a, double damping, double region, Pinv& a_pinv) {
  using Sq = Eigen::Matrix<double, R, R>;
  const Sq m = a * a.transpose();
  Eigen::SelfAdjointEigenSolver<Sq> eig;
  eig.computeDirect(m);
  const Eigen::Matrix<double, R, 1> s2 = eig.eigenvalues().cwiseMax(0.0);  // sigma^2, ascending
  const Sq& u = eig.eigenvectors();
  Sq inner = Sq::Zero();
  for (int i = 0; i < R; ++i) {
    const double sigma = std::sqrt(s2[i]);
    double lambda2 = 0.0;
    if (sigma < region) {
      const double r = sigma / region;
      lambda2 = damping * damping * (1.0 - r * r);
    }
    const double den = s2[i] + lambda2;
    if (sigma < 1e-12 || den <= 0.0) continue;  // rank loss without damping: drop the direction
    inner += u.col(i) * u.col(i).transpose() / den;
  }
  a_pinv.noalias() = a.transpose() * inner;
  return std::sqrt(s2[0]);
}

}  // namespace

double damped_pinv(const TaskJacobian& a, double damping, double region, TaskJacobianPinv& a_pinv) {
  return damped_pinv_rows<2>(a, damping, region, a_pinv);
}

double damped_pinv(const FixationJacobian& a, double damping, double region, FixationJacobianPinv& a_pinv) {
  return damped_pinv_rows<3>(a, damping, region, a_pinv);
}

InverseKinematics::InverseKinematics(const HeadModel& model, const IkParams& params) : model_(model), params_(params) {
  const int n = model.dof();
  if (params_.priority.size() == 0) params_.priority = VecJ::Ones(n);
  if (params_.priority.size() != n) {
    throw std::invalid_argument("ik priority: expected " + std::to_string(n) + " factors, got " +
                                std::to_string(params_.priority.size()));
  }
  if (params_.accel_max.size() != 0 && params_.accel_max.size() != n) {
    throw std::invalid_argument("ik accel_max: expected " + std::to_string(n) + " values, got " +
                                std::to_string(params_.accel_max.size()));
  }
  out_.qd_radps = VecJ::Zero(n);
  out_.qd_w_radps = VecJ::Zero(n);
  out_.qd_0_radps = VecJ::Zero(n);
  out_.w = VecJ::Ones(n);
  out_.w_pos = VecJ::Ones(n);
  out_.w_vel = VecJ::Zero(n);
  N_ = MatJ::Identity(n, n);
  reset();
}

void InverseKinematics::reset() {
  qd_prev1_ = VecJ::Zero(model_.dof());
  qd_prev2_ = VecJ::Zero(model_.dof());
  w_vel_smooth_ = VecJ::Zero(model_.dof());
}

void InverseKinematics::weights(const VecJ& q, const VecJ& qd1, const VecJ& qd2, IkOutput& out) const {
  const int n = model_.dof();
  out.w_pos.resize(n);
  out.w_vel.resize(n);
  out.w.resize(n);
  for (int i = 0; i < n; ++i) {
    const Joint& j = model_.joint(i);
    if (!params_.weighted) {
      out.w_pos[i] = 1.0;
      out.w_vel[i] = 0.0;
      out.w[i] = 1.0;
      continue;
    }
    // Eq. (19): penalise only motion toward the nearer limit.
    out.w_pos[i] = qd1[i] * (q[i] - j.centre_rad()) >= 0.0 ? 1.0 + std::abs(joint_limit_cost_gradient(j, q[i])) : 1.0;
    // Eq. (21): penalise speed only while the joint keeps its direction.
    const double vmax = j.qd_max_radps;
    const double v = std::clamp(qd1[i], -params_.velocity_margin * vmax, params_.velocity_margin * vmax);
    out.w_vel[i] = qd1[i] * qd2[i] >= 0.0 ? std::abs(velocity_cost_gradient(v, vmax)) : 0.0;
    const double f = priority_override_ != nullptr ? (*priority_override_)[i] : params_.priority[i];
    out.w[i] = f * (out.w_pos[i] + out.w_vel[i]);  // eq. (22)
  }
}

const IkOutput& InverseKinematics::step(const VecJ& q, const TaskJacobian& J_in, const Eigen::Vector2d& theta_dot) {
  return step_task(q, J_in, theta_dot, J_locked_, Jw_, pinv_, Jw_pinv_);
}

const IkOutput& InverseKinematics::step(const VecJ& q, const FixationJacobian& J_in, const Eigen::Vector3d& task_dot) {
  return step_task(q, J_in, task_dot, J_locked3_, Jw3_, pinv3_, Jw_pinv3_);
}

template <class Jac, class Pinv, class Vec>
const IkOutput& InverseKinematics::step_task(const VecJ& q, const Jac& J_in, const Vec& theta_dot, Jac& j_locked,
                                             Jac& jw, Pinv& pinv_s, Pinv& jw_pinv) {
  constexpr int rows = Jac::RowsAtCompileTime;
  const int n = model_.dof();
  // Locked joints take no part in the task: a zero column in J gives a zero
  // row in J_W^+, and N = I - J_W^+ J then moves them only through their own
  // posture gradient, which is zeroed below.
  const bool locks = lock_mask_ != 0;
  if (locks) {
    j_locked = J_in;
    for (int i = 0; i < n; ++i) {
      if ((lock_mask_ >> i) & 1U) j_locked.col(i).setZero();
    }
  }
  const Jac& J = locks ? j_locked : J_in;
  weights(q, qd_prev1_, qd_prev2_, out_);
  if (params_.weighted && params_.velocity_weight_smoothing < 1.0) {
    for (int i = 0; i < n; ++i) {
      w_vel_smooth_[i] += params_.velocity_weight_smoothing * (out_.w_vel[i] - w_vel_smooth_[i]);
      out_.w_vel[i] = w_vel_smooth_[i];
      const double f = priority_override_ != nullptr ? (*priority_override_)[i] : params_.priority[i];
      out_.w[i] = f * (out_.w_pos[i] + out_.w_vel[i]);
    }
  }
  // J_W^+ = W^-1/2 (J W^-1/2)^+ (eq. 17 via one small SVD).
  jw.resize(rows, n);
  for (int i = 0; i < n; ++i) jw.col(i) = J.col(i) / std::sqrt(out_.w[i]);
  out_.sigma_min = damped_pinv(jw, params_.damping, params_.singular_region, pinv_s);
  jw_pinv.resize(n, rows);
  for (int i = 0; i < n; ++i) jw_pinv.row(i) = pinv_s.row(i) / std::sqrt(out_.w[i]);
  out_.qd_w_radps.noalias() = jw_pinv * theta_dot;  // eq. (16)

  out_.h0 = posture_cost(model_, q);
  N_.setIdentity(n, n);
  N_.noalias() -= jw_pinv * J;
  if (params_.self_motion) {
    posture_cost_gradient(model_, q, grad_h0_);
    if (params_.self_motion_metric_w) grad_h0_.array() /= out_.w.array();
    for (int i = 0; i < n && locks; ++i) {
      if ((lock_mask_ >> i) & 1U) grad_h0_[i] = 0.0;
    }
    out_.k0 = self_motion_gain(params_, out_.qd_w_radps.norm());
    out_.qd_0_radps.noalias() = -out_.k0 * (N_ * grad_h0_);  // eq. (24)
  } else {
    out_.k0 = 0.0;
    out_.qd_0_radps.setZero(n);
  }
  out_.qd_radps = out_.qd_w_radps + out_.qd_0_radps;
  for (int i = 0; i < n && locks; ++i) {
    if ((lock_mask_ >> i) & 1U) out_.qd_radps[i] = 0.0;  // exactly held, whatever rounding left
  }
  limit(q, out_);
  qd_prev2_ = qd_prev1_;
  qd_prev1_ = out_.qd_radps;
  return out_;
}

void InverseKinematics::limit(const VecJ& q, IkOutput& out) const {
  const int n = model_.dof();
  // Velocity limits: scale the whole vector, which keeps the direction of the
  // gaze motion (a per-joint clip would turn it).
  double scale = 1.0;
  for (int i = 0; i < n; ++i) {
    const double v = std::abs(out.qd_radps[i]);
    if (!std::isfinite(v)) {
      out.qd_radps.setZero(n);  // never command a non-finite value
      scale = 0.0;
      break;
    }
    if (v > model_.joint(i).qd_max_radps) scale = std::min(scale, model_.joint(i).qd_max_radps / v);
  }
  out.qd_radps *= scale;
  out.limit_scale = scale;
  // Position limits: a joint may move toward a limit only as fast as lets it
  // stop at the margin: within one period, and, with a deceleration a, at a
  // speed v that it can hold for one period plus the servo's lag T' and then
  // still brake from: v T' + v^2 / (2 a) <= room, i.e.
  // v = a (sqrt(T'^2 + 2 room / a) - T'). Along that curve v - a T is always
  // allowed in the next cycle, so braking stays within the deceleration.
  out.position_clamped = 0;
  const double T = params_.period_s;
  for (int i = 0; i < n; ++i) {
    const Joint& j = model_.joint(i);
    double& v = out.qd_radps[i];
    const double room = v > 0.0 ? (j.q_max_rad - params_.limit_margin_rad) - q[i]
                                : q[i] - (j.q_min_rad + params_.limit_margin_rad);
    if (v == 0.0) continue;
    double allowed = std::max(0.0, room) / T;
    if (params_.accel_max.size() == n && params_.accel_max[i] > 0.0) {
      const double a = params_.accel_max[i], tau = params_.stop_lag_s, tl = T + tau;
      const double r = std::max(0.0, room);
      allowed = std::min(allowed, a * (std::sqrt(tl * tl + 2.0 * r / a) - tl));
      // The joint still moves at about its previous command u (the servos
      // follow it with their lag): slowing from u to v costs, over moving at
      // v, (u - v) tau for the lag and (u - v)^2 / (2 a) for the deceleration.
      // The whole stop, v T + u tau + (2 v^2 - 2 u v + u^2) / (2 a) <= room,
      // bounds v from a quadratic (continuous with the curve above at u = v).
      // Without it a joint that came fast along the curve overshot the margin
      // by its lag and hit the hard stop (multisine:2 at 80 ms, 10 % drops).
      const double u = std::max(0.0, std::copysign(1.0, v) * qd_prev1_[i]);
      if (u > allowed) {
        const double b = T - u / a, c = u * tau + u * u / (2.0 * a) - r;
        const double disc = b * b - 4.0 * c / a;
        const double v_max = c >= 0.0 || disc < 0.0 ? 0.0 : 0.5 * a * (-b + std::sqrt(disc));
        allowed = std::clamp(v_max, 0.0, allowed);
      }
    }
    if (std::abs(v) > allowed) {
      v = std::copysign(allowed, v);
      ++out.position_clamped;
    }
  }
}

}  // namespace gaze
