#pragma once
/// Inverse differential kinematics of Sect. III-D: the damped SVD
/// pseudoinverse (eq. 15), the weighted pseudoinverse J_W^+ = W^-1/2 (J W^-1/2)^+
/// (eqs. 16-17) with the joint-limit, velocity-limit and priority weights of
/// eqs. (18)-(22), the null-space self-motion toward the range centres
/// (eqs. 23-25), and a final limiter that keeps every command within the
/// joint velocity limits (scaling the whole vector) and position limits.
#include "gaze/head_model.hpp"

namespace gaze {

struct IkParams {
  double period_s = 0.030;        ///< T [s]
  double damping = 0.1;           ///< lambda: largest damping of the SVD [-] (paper: 0.1)
  double singular_region = 0.1;   ///< singular values below this get damped [-]
  bool weighted = true;           ///< W from eqs. (18)-(22); false: W = I (eq. 15)
  VecJ priority;                  ///< f_i^W >= 1 (paper: 4 4 4 3 1 1); empty = all 1
  double limit_margin_rad = 0.01; ///< position margin kept from each limit [rad]
  double velocity_margin = 0.98;  ///< |qd| used in U(qd) is clamped below this fraction of qd_max
  /// Beyond the paper: eq. (21) reacts to the previous command, so a joint
  /// that reached its velocity limit is nearly stopped by its weight in the
  /// next cycle, released in the one after, and so on (a two-cycle chatter of
  /// the joint velocities during fast motions). The velocity weight is
  /// low-pass filtered: W_vel(k) = W_vel(k-1) + s (eq. 21 - W_vel(k-1)) [-],
  /// s in (0, 1]; 1 = eq. (21) as printed.
  double velocity_weight_smoothing = 1.0;
  bool self_motion = true;        ///< eq. (24) on
  /// Beyond the paper: project W^-1 grad H0 instead of grad H0. With the
  /// W-weighted projector, eq. (24) as printed pushes the compensating motion
  /// into the cheap joints (the eyes), which cancels the eyes' own recentring;
  /// with W^-1 the term is a descent direction of H0 in the metric W
  /// (grad^T N W^-1 grad >= 0), so the posture really improves.
  bool self_motion_metric_w = true;
  // Eq. (25) as k0 = a v^3 + b v^2 + c v + d for v = ||qd_W|| < k0_zero_speed, 0 above,
  // with a = 2 d / v0^3, b = -3 d / v0^2, c = 0: k0(0) = d, k0(v0) = 0, flat at both ends.
  double k0_at_rest = 30.0;           ///< d: k0 when the head is still [rad^2/s]
  double k0_zero_speed_radps = 1.0;   ///< v0: ||qd_W|| above which there is no self-motion [rad/s]
  VecJ accel_max;                 ///< per-joint deceleration used for the stopping distance [rad/s^2]; empty = none
  /// Lag of the servos' velocity response, added to the period in the
  /// stopping-distance check (a joint keeps its speed that much longer) [s].
  double stop_lag_s = 0.010;
};

/// Everything one step computed (published in the controller status).
struct IkOutput {
  VecJ qd_radps;     ///< final, limited joint velocity command
  VecJ qd_w_radps;   ///< J_W^+ theta_dot (eq. 16)
  VecJ qd_0_radps;   ///< -k0 (I - J_W^+ J) grad H0 (the self-motion term of eq. 24)
  VecJ w;            ///< diagonal of W (eq. 22)
  VecJ w_pos;        ///< eq. (19)
  VecJ w_vel;        ///< eq. (21)
  double k0 = 0.0;   ///< eq. (25)
  double h0 = 0.0;   ///< eq. (23) at q
  double limit_scale = 1.0;  ///< factor applied by the velocity limiter (1 = not limiting)
  int position_clamped = 0;  ///< joints whose command was cut by a position limit
  double sigma_min = 0.0;    ///< smallest singular value of J W^-1/2
};

/// Eq. (18) term and its derivative for one joint.
double joint_limit_cost(const Joint& j, double q_rad);
double joint_limit_cost_gradient(const Joint& j, double q_rad);
/// Eq. (20) term derivative dU_i/dqd_i for one joint.
double velocity_cost_gradient(double qd_radps, double qd_max_radps);
/// Eq. (23) and its gradient.
double posture_cost(const HeadModel& model, const VecJ& q_rad);
void posture_cost_gradient(const HeadModel& model, const VecJ& q_rad, VecJ& grad);
/// Eq. (25).
double self_motion_gain(const IkParams& p, double qd_w_norm_radps);

/// Damped SVD pseudoinverse of a 2 x n matrix (one 2 x 2 symmetric eigen
/// decomposition of A A^T, i.e. the SVD of A): singular values below
/// `singular_region` get damping lambda^2 (1 - (sigma/region)^2), so the result
/// is the exact pseudoinverse away from singularities and bounded at them.
/// Returns the smallest singular value.
double damped_pinv(const TaskJacobian& a, double damping, double singular_region, TaskJacobianPinv& a_pinv);
/// The same for the 3 x n fixation Jacobian of a two-eye head (one 3 x 3 eigen decomposition).
double damped_pinv(const FixationJacobian& a, double damping, double singular_region, FixationJacobianPinv& a_pinv);

class InverseKinematics {
 public:
  InverseKinematics(const HeadModel& model, const IkParams& params);
  /// One step: joint positions q [rad], task Jacobian at q, desired task
  /// velocity theta_dot [rad/s]. Uses and updates the two previous commands
  /// (eqs. 19, 21). No allocation.
  const IkOutput& step(const VecJ& q_rad, const TaskJacobian& J, const Eigen::Vector2d& theta_dot_radps);
  /// The same with the 3-row fixation task of a two-eye head (pan, tilt of
  /// the main camera and the vergence, docs/CORE.md "Two eyes"): the same
  /// weights, limits, locks and self-motion. No allocation.
  const IkOutput& step(const VecJ& q_rad, const FixationJacobian& J, const Eigen::Vector3d& task_dot_radps);
  /// Weights of eq. (22) for the given state (exposed for tests).
  void weights(const VecJ& q_rad, const VecJ& qd_prev1, const VecJ& qd_prev2, IkOutput& out) const;
  /// Forget the previous commands (after a stop).
  void reset();
  /// Joints held where they are (bit i: joint i): their Jacobian columns and
  /// posture gradient are zeroed, so the others resolve the task (and the
  /// self-motion) alone, and their command is exactly 0. 0: none locked.
  void set_lock_mask(uint32_t mask) { lock_mask_ = mask; }
  uint32_t lock_mask() const { return lock_mask_; }
  /// Priority weights f_i used instead of params().priority (a saccade makes
  /// the neck expensive so that the eyes lead); nullptr: the normal ones. The
  /// vector must outlive its use and have dof() entries >= 1.
  void set_priority_override(const VecJ* priority) { priority_override_ = priority; }
  const IkParams& params() const { return params_; }
  const IkOutput& last() const { return out_; }
  /// Null-space projector of the last step, I - J_W^+ J.
  const MatJ& null_projector() const { return N_; }
  const TaskJacobianPinv& last_pinv() const { return Jw_pinv_; }
  /// J_W^+ of the last 3-row step.
  const FixationJacobianPinv& last_pinv3() const { return Jw_pinv3_; }

 private:
  template <class Jac, class Pinv, class Vec>
  const IkOutput& step_task(const VecJ& q_rad, const Jac& J, const Vec& task_dot, Jac& J_locked, Jac& Jw, Pinv& pinv,
                            Pinv& Jw_pinv);
  void limit(const VecJ& q_rad, IkOutput& out) const;

  const HeadModel& model_;
  IkParams params_;
  uint32_t lock_mask_ = 0;
  const VecJ* priority_override_ = nullptr;
  TaskJacobian J_locked_;
  VecJ qd_prev1_, qd_prev2_;
  VecJ w_vel_smooth_;  ///< low-passed eq. (21) weights
  VecJ grad_h0_;
  TaskJacobian Jw_;
  TaskJacobianPinv Jw_pinv_, pinv_;
  FixationJacobian J_locked3_, Jw3_;
  FixationJacobianPinv Jw_pinv3_, pinv3_;
  MatJ N_;
  IkOutput out_;
};

}  // namespace gaze
