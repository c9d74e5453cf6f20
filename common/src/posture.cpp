#include "gaze/posture.hpp"

#include "gaze/kinematics.hpp"
#include "gaze/vergence.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gaze {
namespace {

// Gaze constraint c(q) = theta^f(q) - theta(q), wrapped [rad].
Eigen::Vector2d gaze_residual(const HeadModel& model, const Eigen::Vector3d& target_m, const VecJ& q,
                              KinematicsData& d) {
  forward_kinematics(model, q, d);
  const Eigen::Vector2d theta_f = pointing_angles(target_m - d.p_m);
  return {wrap_angle(theta_f[0] - d.theta_rad[0]), wrap_angle(theta_f[1] - d.theta_rad[1])};
}

double gaze_angle(const HeadModel& model, const Eigen::Vector3d& target_m, const VecJ& q, KinematicsData& d) {
  forward_kinematics(model, q, d);
  const Eigen::Vector3d g = (target_m - d.p_m).normalized();
  return angle_between(d.n, g);
}

}  // namespace

PostureSolution posture_on_target(const HeadModel& model, const Eigen::Vector3d& target_m, const VecJ& q_ref_rad,
                                  const VecJ& q_start_rad, int max_iterations) {
  const int n = model.dof();
  if (q_ref_rad.size() != n || q_start_rad.size() != n) {
    throw std::invalid_argument("posture_on_target: q_ref and q_start need " + std::to_string(n) + " joints");
  }
  // Cost (q - q_ref)^T D (q - q_ref) / (2 n), D = diag(1 / range^2).
  Eigen::VectorXd d_inv(n), lo(n), hi(n);
  for (int i = 0; i < n; ++i) {
    const Joint& j = model.joint(i);
    d_inv[i] = j.range_rad() * j.range_rad();
    lo[i] = j.q_min_rad;
    hi[i] = j.q_max_rad;
  }
  KinematicsData kd;
  PostureSolution out;
  Eigen::VectorXd q = q_start_rad.cwiseMax(lo).cwiseMin(hi);
  Eigen::MatrixXd A(2, n);
  for (out.iterations = 0; out.iterations < max_iterations; ++out.iterations) {
    VecJ qv = q;
    const Eigen::Vector2d c = gaze_residual(model, target_m, qv, kd);
    task_jacobian(model, kd);
    // A = d theta/dq - d theta^f/dq, with d theta^f/dq = d angles/dg * (-dp/dq):
    // the camera origin moves with q.
    const Eigen::Vector3d g = target_m - kd.p_m;
    const double rho2 = g.x() * g.x() + g.y() * g.y(), rho = std::sqrt(rho2), r2 = rho2 + g.z() * g.z();
    Eigen::Matrix<double, 2, 3> dangles_dg;
    dangles_dg << -g.y() / rho2, g.x() / rho2, 0.0,  //
        -g.z() * g.x() / (rho * r2), -g.z() * g.y() / (rho * r2), rho / r2;
    const auto jg = geometric_jacobian(model, kd);
    A = kd.J + dangles_dg * jg.topRows<3>();
    // min (q + dq - q_ref)^T D (q + dq - q_ref) s.t. A dq = c:
    // dq = -(q - q_ref) + D^-1 A^T (A D^-1 A^T)^-1 (c + A (q - q_ref)).
    const Eigen::VectorXd e = q - q_ref_rad;
    const Eigen::MatrixXd AD = A * d_inv.asDiagonal();
    const Eigen::Matrix2d M = AD * A.transpose();
    const Eigen::Vector2d lambda = M.ldlt().solve(c + A * e);
    Eigen::VectorXd dq = -e + AD.transpose() * lambda;
    // Keep the linearisation honest: at most 0.2 rad per joint per step.
    const double biggest = dq.cwiseAbs().maxCoeff();
    if (biggest > 0.2) dq *= 0.2 / biggest;
    const Eigen::VectorXd q_new = (q + dq).cwiseMax(lo).cwiseMin(hi);
    const double step = (q_new - q).cwiseAbs().maxCoeff();
    q = q_new;
    if (step < 1e-9 && c.norm() < 1e-10) {
      out.converged = true;
      break;
    }
  }
  out.q_rad = q;
  if (model.two_eyes()) {
    // The second eye's pan is outside the gaze constraint above (its column
    // is zero): put it on the target too (the vergence of the posture).
    forward_kinematics(model, out.q_rad, kd);
    const Joint& j = model.joint(model.second_pan_index());
    out.q_rad[model.second_pan_index()] = std::clamp(fixation_pan(model, kd, 1, target_m), j.q_min_rad, j.q_max_rad);
    q = out.q_rad;
  }
  double cost = 0.0;
  for (int i = 0; i < n; ++i) cost += (q[i] - q_ref_rad[i]) * (q[i] - q_ref_rad[i]) / d_inv[i];
  out.cost = cost / (2.0 * n);
  out.gaze_error_rad = gaze_angle(model, target_m, out.q_rad, kd);
  return out;
}

}  // namespace gaze
