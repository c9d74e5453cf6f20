// Tests of the inverse differential kinematics of Sect. III-D: damped SVD
// pseudoinverse (eq. 15), weighted pseudoinverse (eqs. 16-17), the weights of
// eqs. (18)-(22), the self-motion of eqs. (23)-(25) and the final limiter.
#include "gaze/inverse_kinematics.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/sim_head.hpp"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <Eigen/SVD>

#include <cmath>
#include <numbers>
#include <random>
#include <string>

namespace {

using gaze::HeadModel;
using gaze::IkOutput;
using gaze::IkParams;
using gaze::InverseKinematics;
using gaze::KinematicsData;
using gaze::TaskJacobian;
using gaze::TaskJacobianPinv;
using gaze::VecJ;

constexpr double kPi = std::numbers::pi;

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

const HeadModel& head() {
  static const HeadModel m =
      HeadModel::from_urdf_file(config_path("armar3_head_6dof.urdf"), "head_base", "camera");
  return m;
}

VecJ random_q(const HeadModel& model, std::mt19937_64& rng, double fraction = 1.0) {
  VecJ q(model.dof());
  for (int i = 0; i < model.dof(); ++i) {
    const auto& j = model.joint(i);
    const double half = 0.5 * fraction * j.range_rad();
    std::uniform_real_distribution<double> u(j.centre_rad() - half, j.centre_rad() + half);
    q[i] = u(rng);
  }
  return q;
}

TaskJacobian jacobian_at(const HeadModel& model, const VecJ& q) {
  KinematicsData d;
  gaze::kinematics(model, q, d);
  return d.J;
}

VecJ paper_priority() {
  VecJ f(6);
  f << 4, 4, 4, 3, 1, 1;  // Sect. IV with the f4 erratum
  return f;
}

double spectral_norm(const Eigen::MatrixXd& m) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m);
  return svd.singularValues()(0);
}

/// Largest singular value the damped pseudoinverse can have: sigma / (sigma^2
/// + lambda^2 (1 - (sigma/r)^2)) for sigma < r, 1/sigma above, maximised over
/// sigma > 0. With c = 1 - lambda^2 / r^2 the inner maximum is 1 / (2 lambda
/// sqrt(c)) at sigma = lambda / sqrt(c) when that is below r
/// (lambda < r / sqrt 2), else 1 / r at sigma = r.
double damped_pinv_bound(double lambda, double r) {
  if (lambda < r / std::sqrt(2.0)) {
    const double c = 1.0 - lambda * lambda / (r * r);
    return 1.0 / (2.0 * lambda * std::sqrt(c));
  }
  return 1.0 / r;
}

// ---------------------------------------------------------------------------
// Damped SVD pseudoinverse (eq. 15; Sect. IV: lambda = 0.1)
// ---------------------------------------------------------------------------

TEST(DampedPinv, RightInverseAwayFromSingularities) {
  std::mt19937_64 rng(100);
  int used = 0;
  for (int k = 0; k < 1000; ++k) {
    const TaskJacobian J = jacobian_at(head(), random_q(head(), rng));
    TaskJacobianPinv P;
    const double smin = gaze::damped_pinv(J, 0.1, 0.1, P);
    ASSERT_EQ(P.rows(), 6);
    ASSERT_EQ(P.cols(), 2);
    if (smin <= 0.1) continue;
    ++used;
    ASSERT_LT((J * P - Eigen::Matrix2d::Identity()).cwiseAbs().maxCoeff(), 1e-9) << "sample " << k;
  }
  EXPECT_GT(used, 900);
}

TEST(DampedPinv, EqualsMoorePenroseAboveTheSingularRegion) {
  std::mt19937_64 rng(101);
  int used = 0;
  for (int k = 0; k < 1000; ++k) {
    const TaskJacobian J = jacobian_at(head(), random_q(head(), rng));
    TaskJacobianPinv P;
    const double smin = gaze::damped_pinv(J, 0.1, 0.1, P);
    const Eigen::MatrixXd Jd = J;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(Jd);
    ASSERT_NEAR(smin, svd.singularValues()(1), 1e-9);  // returns sigma_min
    if (smin <= 0.1) continue;
    ++used;
    const Eigen::MatrixXd mp = Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>(Jd).pseudoInverse();
    ASSERT_LT((Eigen::MatrixXd(P) - mp).cwiseAbs().maxCoeff(), 1e-9) << "sample " << k;
  }
  EXPECT_GT(used, 900);
  // Random 2 x n matrices of every supported width.
  std::normal_distribution<double> g(0.0, 1.0);
  for (int n = 2; n <= gaze::kMaxJoints; ++n) {
    for (int k = 0; k < 100; ++k) {
      TaskJacobian J(2, n);
      for (int c = 0; c < n; ++c) J.col(c) = Eigen::Vector2d(g(rng), g(rng));
      TaskJacobianPinv P;
      if (gaze::damped_pinv(J, 0.1, 0.1, P) <= 0.1) continue;
      const Eigen::MatrixXd mp = Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>(Eigen::MatrixXd(J)).pseudoInverse();
      ASSERT_LT((Eigen::MatrixXd(P) - mp).cwiseAbs().maxCoeff(), 1e-9) << "n = " << n;
    }
  }
}

TEST(DampedPinv, BoundedAtRankLoss) {
  for (const auto& [lambda, region] : {std::pair{0.1, 0.1}, std::pair{0.05, 0.1}, std::pair{0.02, 0.1},
                                      std::pair{0.1, 0.2}, std::pair{0.1, 0.05}}) {
    const double bound = damped_pinv_bound(lambda, region);
    SCOPED_TRACE("lambda = " + std::to_string(lambda) + ", region = " + std::to_string(region));
    // A zero row.
    TaskJacobian J(2, 6);
    J << 0.3, -0.2, 0.9, 0.1, 0.4, 1.0, 0, 0, 0, 0, 0, 0;
    TaskJacobianPinv P;
    double smin = gaze::damped_pinv(J, lambda, region, P);
    EXPECT_NEAR(smin, 0.0, 1e-9);
    EXPECT_TRUE(P.allFinite());
    EXPECT_LE(spectral_norm(P), bound + 1e-9);
    EXPECT_LT(P.col(1).norm(), 1e-9);  // nothing for the missing task direction
    EXPECT_LT((J * P - Eigen::Vector2d(1, 0).asDiagonal().toDenseMatrix()).norm(), 1e-9);
    // J = 0.
    J.setZero();
    smin = gaze::damped_pinv(J, lambda, region, P);
    EXPECT_EQ(smin, 0.0);
    EXPECT_TRUE(P.allFinite());
    EXPECT_LT(P.norm(), 1e-12);
    // Two parallel rows.
    J.row(0) << 0.3, -0.2, 0.9, 0.1, 0.4, 1.0;
    J.row(1) = -2.0 * J.row(0);
    smin = gaze::damped_pinv(J, lambda, region, P);
    EXPECT_NEAR(smin, 0.0, 1e-7);
    EXPECT_TRUE(P.allFinite());
    EXPECT_LE(spectral_norm(P), bound + 1e-9);
    // Rows that become parallel: sweep sigma_min through the damped region.
    // sigma_min of [r0; r0 + eps u] with r0 _|_ u is ~ |eps| / sqrt 2.
    Eigen::Matrix<double, 1, 6> r0, u;
    r0 << 1, 0, 0, 0, 0, 0;
    u << 0, 1, 0, 0, 0, 0;
    double worst = 0.0;
    for (double eps = 0.0; eps < 6.0 * region; eps += region / 500.0) {
      J.row(0) = r0;
      J.row(1) = r0 + eps * u;
      gaze::damped_pinv(J, lambda, region, P);
      ASSERT_TRUE(P.allFinite());
      worst = std::max(worst, spectral_norm(P));
    }
    EXPECT_LE(worst, bound + 1e-9);
    EXPECT_GT(worst, 0.9 * bound);  // the bound is reached (it is tight)
  }
}

TEST(DampedPinv, ContinuousAcrossTheSingularRegionBoundary) {
  // Damping lambda^2 (1 - (sigma/r)^2) vanishes at sigma = r: no jump there.
  TaskJacobian J(2, 2);
  TaskJacobianPinv P1, P2;
  const double r = 0.1;
  J << 1.0, 0.0, 0.0, r - 1e-9;
  gaze::damped_pinv(J, 0.1, r, P1);
  J(1, 1) = r + 1e-9;
  gaze::damped_pinv(J, 0.1, r, P2);
  EXPECT_LT((P1 - P2).cwiseAbs().maxCoeff(), 1e-6);
}

// ---------------------------------------------------------------------------
// Weighted pseudoinverse (eqs. 16-17)
// ---------------------------------------------------------------------------

IkParams weighted_params() {
  IkParams p;
  p.priority = paper_priority();
  p.self_motion = false;
  return p;
}

TEST(WeightedPinv, ReproducesTheTaskVelocityAwayFromSingularities) {
  InverseKinematics ik(head(), weighted_params());
  std::mt19937_64 rng(200);
  std::uniform_real_distribution<double> td(-0.02, 0.02);
  int used = 0, unlimited = 0;
  for (int k = 0; k < 1000; ++k) {
    const VecJ q = random_q(head(), rng, 0.8);
    const TaskJacobian J = jacobian_at(head(), q);
    const Eigen::Vector2d theta_dot(td(rng), td(rng));
    const IkOutput& out = ik.step(q, J, theta_dot);
    if (out.sigma_min <= ik.params().singular_region) continue;
    ++used;
    // Eq. (16): J qd_W = theta_dot.
    ASSERT_LT((J * out.qd_w_radps - theta_dot).norm(), 1e-9) << "sample " << k;
    // Eq. (17) literally: W^-1 J^T (J W^-1 J^T)^-1.
    const Eigen::MatrixXd Winv = out.w.cwiseInverse().asDiagonal();
    const Eigen::MatrixXd Jd = J;
    const Eigen::MatrixXd direct = Winv * Jd.transpose() * (Jd * Winv * Jd.transpose()).inverse();
    ASSERT_LT((Eigen::MatrixXd(ik.last_pinv()) - direct).cwiseAbs().maxCoeff(), 1e-9) << "sample " << k;
    // The final command too, while the limiter leaves it alone.
    if (out.limit_scale == 1.0 && out.position_clamped == 0) {
      ++unlimited;
      ASSERT_LT((J * out.qd_radps - theta_dot).norm(), 1e-9) << "sample " << k;
    }
  }
  EXPECT_GT(used, 900);
  EXPECT_GT(unlimited, 900);
}

TEST(WeightedPinv, NullProjectorAnnihilatesTheTask) {
  IkParams p = weighted_params();
  p.self_motion = true;
  InverseKinematics ik(head(), p);
  std::mt19937_64 rng(201);
  std::uniform_real_distribution<double> td(-1.0, 1.0);
  int used = 0;
  for (int k = 0; k < 1000; ++k) {
    const VecJ q = random_q(head(), rng, 0.9);
    const TaskJacobian J = jacobian_at(head(), q);
    const IkOutput& out = ik.step(q, J, Eigen::Vector2d(td(rng), td(rng)));
    if (out.sigma_min <= ik.params().singular_region) continue;
    ++used;
    ASSERT_EQ(ik.null_projector().rows(), 6);
    ASSERT_EQ(ik.null_projector().cols(), 6);
    // (Dynamic copies: GCC 12 warns spuriously on products of the fixed-capacity types.)
    const Eigen::MatrixXd N = ik.null_projector();
    const Eigen::MatrixXd Jd = J, Pw = ik.last_pinv();
    ASSERT_LT((Jd * N).cwiseAbs().maxCoeff(), 1e-9) << "sample " << k;      // J (I - J_W^+ J) = 0
    ASSERT_LT((N * N - N).cwiseAbs().maxCoeff(), 1e-9) << "sample " << k;   // a projector
    ASSERT_LT((N * Pw).cwiseAbs().maxCoeff(), 1e-9) << "sample " << k;      // N J_W^+ = 0
  }
  EXPECT_GT(used, 900);
}

// ---------------------------------------------------------------------------
// Eq. (18): joint-limit cost and gradient, by hand
// ---------------------------------------------------------------------------

gaze::Joint joint(double lo, double hi, double vmax = 1.0) {
  gaze::Joint j;
  j.name = "j";
  j.q_min_rad = lo;
  j.q_max_rad = hi;
  j.qd_max_radps = vmax;
  return j;
}

TEST(JointLimitCost, HandValues) {
  const gaze::Joint j = joint(-0.5, 1.0);  // range 1.5, centre 0.25
  // q = 0.7: H = 1.5^2 / (4 * 0.3 * 1.2) = 2.25 / 1.44.
  EXPECT_NEAR(gaze::joint_limit_cost(j, 0.7), 1.5625, 1e-12);
  // dH/dq = r^2 (2q - qmax - qmin) / (4 (qmax - q)^2 (q - qmin)^2) = 2.25 * 0.9 / (4 * 0.09 * 1.44).
  EXPECT_NEAR(gaze::joint_limit_cost_gradient(j, 0.7), 3.90625, 1e-12);
  // Mirror position about the centre: same cost, opposite gradient.
  EXPECT_NEAR(gaze::joint_limit_cost(j, -0.2), 1.5625, 1e-12);
  EXPECT_NEAR(gaze::joint_limit_cost_gradient(j, -0.2), -3.90625, 1e-12);
  // Minimum 1 at the range centre.
  EXPECT_NEAR(gaze::joint_limit_cost(j, 0.25), 1.0, 1e-12);
  EXPECT_NEAR(gaze::joint_limit_cost_gradient(j, 0.25), 0.0, 1e-12);
  // Finite (clamped inside the range) at and beyond the limits.
  for (const double q : {-0.5, 1.0, -2.0, 3.0}) {
    EXPECT_TRUE(std::isfinite(gaze::joint_limit_cost(j, q)));
    EXPECT_TRUE(std::isfinite(gaze::joint_limit_cost_gradient(j, q)));
  }
  EXPECT_GT(gaze::joint_limit_cost_gradient(j, 1.0), 0.0);
  EXPECT_LT(gaze::joint_limit_cost_gradient(j, -0.5), 0.0);
}

TEST(JointLimitCost, GradientMatchesFiniteDifferences) {
  std::mt19937_64 rng(300);
  const double h = 1e-6;
  for (const gaze::Joint& j : head().joints()) {
    std::uniform_real_distribution<double> u(j.q_min_rad + 0.02, j.q_max_rad - 0.02);
    for (int k = 0; k < 200; ++k) {
      const double q = u(rng);
      const double fd = (gaze::joint_limit_cost(j, q + h) - gaze::joint_limit_cost(j, q - h)) / (2 * h);
      const double an = gaze::joint_limit_cost_gradient(j, q);
      ASSERT_NEAR(an, fd, 1e-5 * std::max(1.0, std::abs(an))) << j.name << " q = " << q;
    }
  }
}

// ---------------------------------------------------------------------------
// Eq. (20): velocity cost gradient
// ---------------------------------------------------------------------------

double velocity_cost(double v, double vmax) { return vmax * vmax / (vmax * vmax - v * v); }  // U_i of eq. (20)

TEST(VelocityCost, GradientMatchesFiniteDifferencesAndHandValues) {
  // dU/dv = 2 vmax^2 v / (vmax^2 - v^2)^2: at vmax = 4, v = 2: 64 / 144.
  EXPECT_NEAR(gaze::velocity_cost_gradient(2.0, 4.0), 64.0 / 144.0, 1e-15);
  EXPECT_NEAR(gaze::velocity_cost_gradient(-2.0, 4.0), -64.0 / 144.0, 1e-15);
  EXPECT_EQ(gaze::velocity_cost_gradient(0.0, 4.0), 0.0);
  std::mt19937_64 rng(301);
  const double h = 1e-7;
  for (const double vmax : {1.0, 1.5, 4.0}) {
    std::uniform_real_distribution<double> u(-0.95 * vmax, 0.95 * vmax);
    for (int k = 0; k < 500; ++k) {
      const double v = u(rng);
      const double fd = (velocity_cost(v + h, vmax) - velocity_cost(v - h, vmax)) / (2 * h);
      const double an = gaze::velocity_cost_gradient(v, vmax);
      ASSERT_NEAR(an, fd, 1e-5 * std::max(1.0, std::abs(an))) << "v = " << v << " vmax = " << vmax;
    }
  }
}

// ---------------------------------------------------------------------------
// Eq. (23): posture cost and gradient
// ---------------------------------------------------------------------------

TEST(PostureCost, HandValueAndGradient) {
  const HeadModel& m = head();
  // q = 0 except eye tilt at its lower limit: only joint 5 (range -30..45 deg,
  // centre 7.5 deg) contributes: 1/12 ((-30 - 7.5) / 75)^2 = 1/12 * 0.25.
  VecJ q = VecJ::Zero(6);
  q[4] = -kPi / 6;
  EXPECT_NEAR(gaze::posture_cost(m, q), 0.25 / 12.0, 1e-12);
  EXPECT_NEAR(gaze::posture_cost(m, m.centre()), 0.0, 1e-15);
  // Neck pitch at +45 deg: ((45 - 0) / 90)^2 = 0.25 more.
  q[0] = kPi / 4;
  EXPECT_NEAR(gaze::posture_cost(m, q), 0.5 / 12.0, 1e-12);

  std::mt19937_64 rng(302);
  const double h = 1e-6;
  for (int k = 0; k < 500; ++k) {
    const VecJ qr = random_q(m, rng);
    VecJ grad;
    gaze::posture_cost_gradient(m, qr, grad);
    ASSERT_EQ(grad.size(), 6);
    for (int i = 0; i < 6; ++i) {
      VecJ qp = qr, qm = qr;
      qp[i] += h;
      qm[i] -= h;
      const double fd = (gaze::posture_cost(m, qp) - gaze::posture_cost(m, qm)) / (2 * h);
      ASSERT_NEAR(grad[i], fd, 1e-9) << "joint " << i;
    }
  }
}

// ---------------------------------------------------------------------------
// Eqs. (19), (21), (22): the weights
// ---------------------------------------------------------------------------

TEST(Weights, JointLimitWeightOnlyTowardTheNearerLimit) {
  IkParams p;
  p.self_motion = false;
  InverseKinematics ik(head(), p);
  IkOutput out;
  const VecJ zero = VecJ::Zero(6);
  VecJ q = VecJ::Zero(6);
  q[0] = 0.5;    // neck pitch, range +-pi/4, centre 0: above the centre
  q[4] = 0.05;   // eye tilt, range -pi/6 .. pi/4, centre pi/24 = 0.1309: below the centre although > 0
  // Hand values of |dH/dq| = r^2 |2q - qmax - qmin| / (4 (qmax - q)^2 (q - qmin)^2).
  const double r0 = kPi / 2, up0 = kPi / 4 - 0.5, lo0 = 0.5 + kPi / 4;
  const double g0 = r0 * r0 * (2 * 0.5) / (4 * up0 * up0 * lo0 * lo0);
  const double r4 = kPi / 4 + kPi / 6, up4 = kPi / 4 - 0.05, lo4 = 0.05 + kPi / 6;
  const double g4 = r4 * r4 * std::abs(2 * 0.05 - kPi / 4 + kPi / 6) / (4 * up4 * up4 * lo4 * lo4);

  VecJ qd1 = VecJ::Zero(6);
  qd1[0] = 0.2;    // joint 1 toward its upper limit
  qd1[4] = -0.2;   // eye tilt toward its lower limit
  ik.weights(q, qd1, zero, out);
  EXPECT_NEAR(out.w_pos[0], 1.0 + g0, 1e-9);  // eq. (19), first case
  EXPECT_NEAR(out.w_pos[4], 1.0 + g4, 1e-9);
  EXPECT_GT(g0, 0.5);  // the hand value is not trivially zero

  qd1[0] = -0.2;   // away from the upper limit
  qd1[4] = 0.2;    // away from the lower limit (q * qd > 0, but (q - centre) qd < 0)
  ik.weights(q, qd1, zero, out);
  EXPECT_DOUBLE_EQ(out.w_pos[0], 1.0);  // eq. (19), "else"
  EXPECT_DOUBLE_EQ(out.w_pos[4], 1.0);

  // Below the centre moving down is toward the lower limit as well.
  q[0] = -0.5;
  qd1[0] = -0.2;
  ik.weights(q, qd1, zero, out);
  EXPECT_NEAR(out.w_pos[0], 1.0 + g0, 1e-9);
  // At rest (qd = 0) the product is 0 >= 0: the first case applies.
  qd1.setZero();
  ik.weights(q, qd1, zero, out);
  EXPECT_NEAR(out.w_pos[0], 1.0 + g0, 1e-9);
  // At the centre the gradient vanishes: weight 1 whatever the motion.
  q.setZero();
  qd1.setConstant(0.3);
  ik.weights(q, qd1, zero, out);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(out.w_pos[i], 1.0, 1e-12);
}

TEST(Weights, VelocityWeightOnlyWhileKeepingDirection) {
  IkParams p;
  p.self_motion = false;
  InverseKinematics ik(head(), p);
  IkOutput out;
  const VecJ q = VecJ::Zero(6);
  VecJ qd1 = VecJ::Zero(6), qd2 = VecJ::Zero(6);
  // Eye pan (qd_max 4 rad/s) at 2 rad/s: |dU/dv| = 2 * 16 * 2 / (16 - 4)^2 = 64 / 144.
  qd1[5] = 2.0;
  qd2[5] = 1.0;
  ik.weights(q, qd1, qd2, out);
  EXPECT_NEAR(out.w_vel[5], 64.0 / 144.0, 1e-12);  // eq. (21): qd(k-1) qd(k-2) >= 0
  qd2[5] = 0.0;
  ik.weights(q, qd1, qd2, out);
  EXPECT_NEAR(out.w_vel[5], 64.0 / 144.0, 1e-12);  // product 0 counts as >= 0
  qd2[5] = -1.0;
  ik.weights(q, qd1, qd2, out);
  EXPECT_EQ(out.w_vel[5], 0.0);  // eq. (21): reversal -> 0
  // Negative velocity, same direction: the magnitude is used.
  qd1[5] = -2.0;
  qd2[5] = -3.0;
  ik.weights(q, qd1, qd2, out);
  EXPECT_NEAR(out.w_vel[5], 64.0 / 144.0, 1e-12);
  // Neck pitch (qd_max 1) at 0.5: 2 * 1 * 0.5 / 0.75^2.
  qd1[0] = 0.5;
  qd2[0] = 0.4;
  ik.weights(q, qd1, qd2, out);
  EXPECT_NEAR(out.w_vel[0], 1.0 / 0.5625, 1e-12);
  // At (or past) the limit the velocity used in U is clamped at velocity_margin * qd_max:
  // 0.98 * 4 = 3.92: 2 * 16 * 3.92 / (16 - 3.92^2)^2.
  qd1[5] = 4.5;
  qd2[5] = 4.0;
  ik.weights(q, qd1, qd2, out);
  const double v = 3.92;
  EXPECT_NEAR(out.w_vel[5], 2 * 16 * v / ((16 - v * v) * (16 - v * v)), 1e-9);
  EXPECT_TRUE(std::isfinite(out.w_vel[5]));
}

TEST(Weights, SmoothedVelocityWeightIsAFirstOrderLowPassOfEq21) {
  // Beyond the paper: W_vel(k) = W_vel(k-1) + s (eq. 21 at k - W_vel(k-1)),
  // starting from 0 after reset; W = f (W_pos + W_vel) with the smoothed value.
  IkParams p;
  p.self_motion = false;
  p.velocity_weight_smoothing = 0.3;
  p.priority = VecJ::Ones(6);
  InverseKinematics ik(head(), p);
  InverseKinematics raw(head(), [&] {
    IkParams r = p;
    r.velocity_weight_smoothing = 1.0;
    return r;
  }());
  KinematicsData d;
  VecJ q = VecJ::Zero(6);
  gaze::kinematics(head(), q, d);
  VecJ smooth = VecJ::Zero(6), qd1 = VecJ::Zero(6), qd2 = VecJ::Zero(6);
  const Eigen::Vector2d fast(3.0, -1.5);  // saturates joints: large velocity weights
  for (int k = 0; k < 6; ++k) {
    IkOutput expected;
    raw.weights(q, qd1, qd2, expected);  // eq. (21) from the commands ik has sent
    const IkOutput& out = ik.step(q, d.J, fast);
    for (int i = 0; i < 6; ++i) {
      smooth[i] += 0.3 * (expected.w_vel[i] - smooth[i]);
      EXPECT_NEAR(out.w_vel[i], smooth[i], 1e-9 * (1.0 + smooth[i])) << "step " << k << " joint " << i;
      EXPECT_NEAR(out.w[i], out.w_pos[i] + out.w_vel[i], 1e-9 * (1.0 + out.w[i]));
    }
    qd2 = qd1;
    qd1 = out.qd_radps;
  }
  ik.reset();
  const IkOutput& after_reset = ik.step(q, d.J, fast);
  EXPECT_EQ(after_reset.w_vel, VecJ::Zero(6));
}

TEST(Weights, PriorityMultipliesTheSum) {
  IkParams p;
  p.priority = paper_priority();
  p.self_motion = false;
  InverseKinematics ik(head(), p);
  IkOutput out;
  std::mt19937_64 rng(400);
  std::uniform_real_distribution<double> v(-0.8, 0.8);
  for (int k = 0; k < 200; ++k) {
    const VecJ q = random_q(head(), rng, 0.9);
    VecJ qd1(6), qd2(6);
    for (int i = 0; i < 6; ++i) {
      qd1[i] = v(rng);
      qd2[i] = v(rng);
    }
    ik.weights(q, qd1, qd2, out);
    for (int i = 0; i < 6; ++i) {
      ASSERT_NEAR(out.w[i], p.priority[i] * (out.w_pos[i] + out.w_vel[i]), 1e-12);  // eq. (22)
      ASSERT_GE(out.w[i], 1.0);  // W_i in [1, inf)
    }
  }
  // Hand value: joint 4 (upper pitch, f = 3, qd_max 1.5) at q = 0 (centre: w_pos = 1)
  // with qd(k-1) = qd(k-2) = 0.75: w_vel = 2 * 2.25 * 0.75 / (2.25 - 0.5625)^2.
  VecJ q = VecJ::Zero(6), qd = VecJ::Zero(6);
  qd[3] = 0.75;
  ik.weights(q, qd, qd, out);
  const double w_vel = 2 * 2.25 * 0.75 / ((2.25 - 0.5625) * (2.25 - 0.5625));
  EXPECT_NEAR(out.w[3], 3.0 * (1.0 + w_vel), 1e-12);
  EXPECT_NEAR(out.w[5], 1.0, 1e-12);  // eye pan at rest at the centre: 1 * (1 + 0)
  EXPECT_NEAR(out.w[0], 4.0, 1e-12);  // neck at rest at the centre: 4 * (1 + 0)
}

TEST(Weights, UnweightedIsIdentity) {
  IkParams p;
  p.weighted = false;
  p.priority = paper_priority();
  InverseKinematics ik(head(), p);
  IkOutput out;
  VecJ q = VecJ::Zero(6), qd = VecJ::Constant(6, 0.5);
  q[0] = 0.7;
  ik.weights(q, qd, qd, out);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(out.w[i], 1.0);  // eq. (15): W = I
}

// ---------------------------------------------------------------------------
// Eq. (25): self-motion gain
// ---------------------------------------------------------------------------

TEST(SelfMotionGain, CubicProfile) {
  IkParams p;
  p.k0_at_rest = 10.0;
  p.k0_zero_speed_radps = 0.3;
  EXPECT_DOUBLE_EQ(gaze::self_motion_gain(p, 0.0), 10.0);               // k0(0) = d
  EXPECT_NEAR(gaze::self_motion_gain(p, 0.3), 0.0, 1e-12);              // k0(v0) = 0
  EXPECT_NEAR(gaze::self_motion_gain(p, 0.15), 5.0, 1e-12);             // a v0^3/8 + b v0^2/4 + d = d/2
  EXPECT_EQ(gaze::self_motion_gain(p, 0.31), 0.0);
  EXPECT_EQ(gaze::self_motion_gain(p, 5.0), 0.0);
  // Flat at both ends (c = 0 and k0'(v0) = 0).
  EXPECT_NEAR(gaze::self_motion_gain(p, 1e-4), 10.0, 1e-5);
  EXPECT_NEAR(gaze::self_motion_gain(p, 0.3 - 1e-4), 0.0, 1e-5);
  double prev = gaze::self_motion_gain(p, 0.0);
  for (double v = 1e-4; v < 0.6; v += 1e-4) {
    const double k = gaze::self_motion_gain(p, v);
    ASSERT_LE(k, prev + 1e-15) << "v = " << v;  // monotone non-increasing
    ASSERT_GE(k, 0.0);
    if (v < 0.3 - 1e-3) {
      ASSERT_LT(k, prev) << "v = " << v;  // strictly decreasing inside
    }
    prev = k;
  }
}

// ---------------------------------------------------------------------------
// Eq. (24): self-motion in the null space, lowering H0 of eq. (23)
// ---------------------------------------------------------------------------

struct SelfMotionStats {
  int used = 0;       // postures checked (non-centre, away from singularities)
  int descents = 0;   // grad H0 . qd_0 < 0
};

/// Steps from rest (theta_dot = 0, so qd_W = 0 and k0 = k0_at_rest) at random
/// non-centre postures; checks that qd_0 is in the null space of J and has the
/// form of eq. (24) (with W^-1 grad H0 when self_motion_metric_w).
SelfMotionStats check_self_motion(const IkParams& p, uint64_t seed, double fraction) {
  InverseKinematics ik(head(), p);
  std::mt19937_64 rng(seed);
  SelfMotionStats st;
  for (int k = 0; k < 2000; ++k) {
    ik.reset();
    const VecJ q = random_q(head(), rng, fraction);
    if ((q - head().centre()).norm() < 0.05) continue;  // a non-centre posture
    const TaskJacobian J = jacobian_at(head(), q);
    const IkOutput& out = ik.step(q, J, Eigen::Vector2d::Zero());
    if (out.sigma_min <= p.singular_region) continue;
    ++st.used;
    EXPECT_NEAR(out.k0, p.k0_at_rest, 1e-12);  // qd_W = 0: full self-motion gain (eq. 25)
    EXPECT_GT(out.qd_0_radps.norm(), 0.0);
    // Leaves theta unchanged to first order.
    EXPECT_LT((J * out.qd_0_radps).norm(), 1e-9) << "sample " << k;
    VecJ grad;
    gaze::posture_cost_gradient(head(), q, grad);
    // Eq. (24): qd_0 = -k0 (I - J_W^+ J) g, g = grad H0 or W^-1 grad H0.
    Eigen::VectorXd g = grad;
    if (p.self_motion_metric_w) g = g.cwiseQuotient(Eigen::VectorXd(out.w));
    const Eigen::VectorXd expected = -out.k0 * (Eigen::MatrixXd(ik.null_projector()) * g);
    EXPECT_LT((Eigen::VectorXd(out.qd_0_radps) - expected).norm(), 1e-9 * std::max(1.0, expected.norm()));
    if (grad.dot(out.qd_0_radps) < 0.0) ++st.descents;
  }
  return st;
}

TEST(SelfMotion, UnweightedStaysInTheNullSpaceAndLowersH0) {
  IkParams p;
  p.weighted = false;  // W = I: N is an orthogonal projector, descent for both forms
  for (const bool metric_w : {true, false}) {
    p.self_motion_metric_w = metric_w;
    const SelfMotionStats st = check_self_motion(p, 500, 1.0);
    EXPECT_GT(st.used, 1500);
    EXPECT_EQ(st.descents, st.used) << "metric_w = " << metric_w;  // grad H0 . qd_0 < 0 everywhere
  }
}

TEST(SelfMotion, WeightedStaysInTheNullSpaceAndLowersH0) {
  // Default (self_motion_metric_w = true): W^-1 grad H0 is projected, so
  // grad^T N W^-1 grad = |(I - P) W^-1/2 grad|^2 >= 0: a descent direction.
  IkParams p;
  p.priority = paper_priority();
  ASSERT_TRUE(p.self_motion_metric_w);
  const SelfMotionStats st = check_self_motion(p, 501, 1.0);
  EXPECT_GT(st.used, 1500);
  EXPECT_EQ(st.descents, st.used);  // grad H0 . qd_0 < 0 at every posture
}

TEST(SelfMotion, PaperLiteralWeightedFormIsNotAlwaysADescent) {
  // Why self_motion_metric_w exists: eq. (24) as printed projects grad H0 with
  // the oblique (W-orthogonal) projector I - J_W^+ J, and grad^T N grad can be
  // negative, i.e. the "self-motion" raises H0 at some postures. It still
  // stays in the null space (checked inside check_self_motion).
  IkParams p;
  p.priority = paper_priority();
  p.self_motion_metric_w = false;
  const SelfMotionStats st = check_self_motion(p, 502, 1.0);
  EXPECT_GT(st.used, 1500);
  EXPECT_LT(st.descents, st.used);          // counterexamples exist ...
  EXPECT_GT(st.descents, 0.9 * st.used);    // ... but are rare
}

TEST(SelfMotion, OffWhenMovingFastOrDisabled) {
  IkParams p;
  p.priority = paper_priority();
  InverseKinematics ik(head(), p);
  VecJ q = VecJ::Zero(6);
  q[0] = 0.4;
  q[5] = -0.3;
  const TaskJacobian J = jacobian_at(head(), q);
  const IkOutput& fast = ik.step(q, J, Eigen::Vector2d(4.0, 2.0));
  EXPECT_GT(fast.qd_w_radps.norm(), p.k0_zero_speed_radps);
  EXPECT_EQ(fast.k0, 0.0);
  EXPECT_EQ(fast.qd_0_radps.norm(), 0.0);
  p.self_motion = false;
  InverseKinematics off(head(), p);
  const IkOutput& still = off.step(q, J, Eigen::Vector2d::Zero());
  EXPECT_EQ(still.k0, 0.0);
  EXPECT_EQ(still.qd_radps.norm(), 0.0);
}

// ---------------------------------------------------------------------------
// The limiter: velocity limits (whole vector scaled) and position limits
// ---------------------------------------------------------------------------

TEST(Limiter, ScalesTheWholeVectorIntoTheVelocityLimits) {
  for (const bool weighted : {false, true}) {
    IkParams p;
    p.weighted = weighted;
    p.priority = paper_priority();
    InverseKinematics ik(head(), p);
    std::mt19937_64 rng(600);
    std::uniform_real_distribution<double> td(-60.0, 60.0);
    int scaled = 0;
    for (int k = 0; k < 300; ++k) {
      ik.reset();
      const VecJ q = random_q(head(), rng, 0.3);  // far from the position limits
      const TaskJacobian J = jacobian_at(head(), q);
      const Eigen::Vector2d theta_dot(td(rng), td(rng));
      const IkOutput& out = ik.step(q, J, theta_dot);
      const VecJ unlimited = out.qd_w_radps + out.qd_0_radps;
      for (int i = 0; i < 6; ++i) ASSERT_LE(std::abs(out.qd_radps[i]), head().joint(i).qd_max_radps * (1 + 1e-12));
      if (out.position_clamped != 0) continue;
      double worst_ratio = 0.0;
      for (int i = 0; i < 6; ++i) worst_ratio = std::max(worst_ratio, std::abs(unlimited[i]) / head().joint(i).qd_max_radps);
      if (worst_ratio <= 1.0) continue;
      ++scaled;
      ASSERT_LT(out.limit_scale, 1.0);
      ASSERT_NEAR(out.limit_scale, 1.0 / worst_ratio, 1e-12);
      // Parallel: qd = s * unlimited.
      ASSERT_LT((out.qd_radps - out.limit_scale * unlimited).norm(), 1e-12 * unlimited.norm());
      const double cosine = out.qd_radps.dot(unlimited) / (out.qd_radps.norm() * unlimited.norm());
      ASSERT_NEAR(cosine, 1.0, 1e-12);
      // The binding joint runs exactly at its limit.
      double max_ratio = 0.0;
      for (int i = 0; i < 6; ++i) max_ratio = std::max(max_ratio, std::abs(out.qd_radps[i]) / head().joint(i).qd_max_radps);
      ASSERT_NEAR(max_ratio, 1.0, 1e-12);
    }
    EXPECT_GT(scaled, 200) << "weighted = " << weighted;
  }
}

TEST(Limiter, JointAtItsUpperLimitIsNotDrivenFurther) {
  for (const bool weighted : {false, true}) {
    IkParams p;
    p.weighted = weighted;
    p.self_motion = false;
    InverseKinematics ik(head(), p);
    VecJ q = VecJ::Zero(6);
    for (const double extra : {0.0, 0.005, -0.005}) {  // at the limit, past it, inside the margin
      q[5] = head().joint(5).q_max_rad + extra;         // eye pan at its upper limit
      const TaskJacobian J = jacobian_at(head(), q);
      // Ask for the pan motion that the eye pan (positive = left) would make.
      const Eigen::Vector2d theta_dot = 0.5 * J.col(5);
      ik.reset();
      const IkOutput& out = ik.step(q, J, theta_dot);
      ASSERT_GT(out.qd_w_radps[5], 0.0) << "the unlimited command moves the eye up its range";
      EXPECT_LE(out.qd_radps[5], 0.0) << "weighted = " << weighted << " extra = " << extra;
      EXPECT_GE(out.position_clamped, 1);
      // Moving away from the limit is allowed.
      ik.reset();
      const IkOutput& back = ik.step(q, J, -theta_dot);
      EXPECT_LT(back.qd_radps[5], 0.0) << "weighted = " << weighted << " extra = " << extra;
    }
  }
}

TEST(Limiter, NeverCommandsPastAPositionLimit) {
  for (const bool with_accel : {false, true}) {
    IkParams p;
    p.priority = paper_priority();
    if (with_accel) p.accel_max = VecJ::Constant(6, 8.0);
    InverseKinematics ik(head(), p);
    std::mt19937_64 rng(with_accel ? 701 : 700);
    std::uniform_real_distribution<double> td(-8.0, 8.0);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const double T = p.period_s;
    for (int k = 0; k < 5000; ++k) {
      VecJ q(6);
      for (int i = 0; i < 6; ++i) {
        const auto& j = head().joint(i);
        const double near = 0.06 * unit(rng);  // within 0.06 rad of a limit (some inside the margin)
        q[i] = unit(rng) < 0.5 ? j.q_min_rad + near : j.q_max_rad - near;
        if (unit(rng) < 0.2) q[i] = j.q_min_rad + unit(rng) * j.range_rad();  // some anywhere
      }
      const TaskJacobian J = jacobian_at(head(), q);
      const IkOutput& out = ik.step(q, J, Eigen::Vector2d(td(rng), td(rng)));
      ASSERT_TRUE(out.qd_radps.allFinite());
      for (int i = 0; i < 6; ++i) {
        const auto& j = head().joint(i);
        const double next = q[i] + out.qd_radps[i] * T;
        ASSERT_LE(next, j.q_max_rad + 1e-12) << "sample " << k << " joint " << i;
        ASSERT_GE(next, j.q_min_rad - 1e-12) << "sample " << k << " joint " << i;
        ASSERT_LE(std::abs(out.qd_radps[i]), j.qd_max_radps * (1 + 1e-12));
        if (with_accel) {
          // Toward a limit no faster than lets it hold the speed for T + lag and
          // then stop at the margin: v (T + lag) + v^2 / (2 a) <= room.
          const double room = out.qd_radps[i] > 0 ? (j.q_max_rad - p.limit_margin_rad) - q[i]
                                                   : q[i] - (j.q_min_rad + p.limit_margin_rad);
          const double v = std::abs(out.qd_radps[i]);
          ASSERT_LE(v * (T + p.stop_lag_s) + v * v / (2.0 * 8.0), std::max(0.0, room) + 1e-12)
              << "sample " << k << " joint " << i;
        }
      }
    }
  }
}

TEST(Limiter, ALaggingAccelerationLimitedHeadNeverHitsAStop) {
  // Closed loop with the simulated servos (1 kHz, 10 ms first-order lag,
  // acceleration limits): the task asks again and again for the fastest pan
  // toward one side, so the eyes and the neck run into their limits at full
  // speed. The limiter must brake every joint in time.
  gaze::SimHeadParams hp;
  hp.accel_max_radps2 = VecJ(6);
  hp.accel_max_radps2 << 10, 10, 10, 15, 40, 40;
  hp.time_constant_s = 0.010;
  for (const bool weighted : {false, true}) {
    for (const double sign : {1.0, -1.0}) {
      IkParams p;
      p.priority = paper_priority();
      p.weighted = weighted;
      p.self_motion = false;
      p.accel_max = hp.accel_max_radps2;
      p.stop_lag_s = hp.time_constant_s;
      InverseKinematics ik(head(), p);
      gaze::SimHead sim(head(), hp);
      KinematicsData d;
      for (int k = 0; k < 100; ++k) {  // 3 s
        gaze::kinematics(head(), sim.q_rad(), d);
        // Pan as fast as possible toward one side, tilt held level.
        const IkOutput& out = ik.step(sim.q_rad(), d.J, Eigen::Vector2d(sign * 6.0, -5.0 * d.theta_rad[1]));
        sim.command(out.qd_radps);
        for (int s_ms = 0; s_ms < 30; ++s_ms) sim.step();
      }
      EXPECT_EQ(sim.limit_hits(), 0) << "weighted " << weighted << " sign " << sign;
      int near_limit = 0;  // the test must drive joints to their limits
      for (int i = 0; i < 6; ++i) {
        const auto& j = head().joint(i);
        near_limit += std::min(sim.q_rad()[i] - j.q_min_rad, j.q_max_rad - sim.q_rad()[i]) < 0.05 ? 1 : 0;
      }
      EXPECT_GE(near_limit, 2) << "weighted " << weighted << " sign " << sign << " q " << sim.q_rad().transpose();
    }
  }
}

TEST(Limiter, ALaggingHeadNeverHitsAStopWhateverTheTaskAsks) {
  // Closed loop with the simulated servos (10 ms lag, acceleration limits) and
  // a task that changes its mind: random fast pan/tilt velocities (up to 10
  // rad/s), each held for 1 to 8 cycles, with all joints free, with the neck
  // held (the eyes alone) and with only the eye pan free, which drives the
  // joints into their limits again and again. A joint arriving fast along
  // the stopping curve still moves at about its previous command: the limiter
  // must brake from that speed, not from the one it commands now. (Braking
  // from the commanded speed, as before: 116 hard-stop hits with the neck
  // held, 83 with the eye pan alone; multisine:2 at 80 ms with 10 % drops hit
  // one in gaze_sim.)
  gaze::SimHeadParams hp;
  hp.accel_max_radps2 = VecJ(6);
  hp.accel_max_radps2 << 10, 10, 10, 15, 40, 40;
  hp.time_constant_s = 0.010;
  for (const uint32_t lock : {0U, 0b001111U, 0b011111U}) {
    long hits = 0, near = 0;
    for (int seed = 0; seed < 20; ++seed) {
      IkParams p;
      p.priority = paper_priority();
      p.weighted = seed % 2 == 0;
      p.accel_max = hp.accel_max_radps2;
      p.stop_lag_s = hp.time_constant_s;
      InverseKinematics ik(head(), p);
      ik.set_lock_mask(lock);
      gaze::SimHead sim(head(), hp);
      KinematicsData d;
      std::mt19937_64 rng(900 + seed);
      std::uniform_real_distribution<double> td(-10.0, 10.0);
      std::uniform_int_distribution<int> hold(1, 8);
      Eigen::Vector2d task(0, 0);
      int left = 0;
      for (int k = 0; k < 400; ++k) {  // 12 s
        if (left-- <= 0) {
          task = Eigen::Vector2d(td(rng), td(rng));
          left = hold(rng);
        }
        gaze::kinematics(head(), sim.q_rad(), d);
        const IkOutput& out = ik.step(sim.q_rad(), d.J, task);
        sim.command(out.qd_radps);
        for (int s_ms = 0; s_ms < 30; ++s_ms) sim.step();
        for (int i = 0; i < 6; ++i) {
          const auto& j = head().joint(i);
          near += std::min(sim.q_rad()[i] - j.q_min_rad, j.q_max_rad - sim.q_rad()[i]) < 0.02 ? 1 : 0;
        }
      }
      hits += sim.limit_hits();
    }
    EXPECT_EQ(hits, 0) << "lock mask " << lock;
    EXPECT_GT(near, 500) << "lock mask " << lock << ": the task must drive joints close to their limits";
  }
}

TEST(Limiter, NonFiniteInputCommandsZero) {
  IkParams p;
  InverseKinematics ik(head(), p);
  const VecJ q = VecJ::Zero(6);
  const TaskJacobian J = jacobian_at(head(), q);
  const IkOutput& out = ik.step(q, J, Eigen::Vector2d(std::nan(""), 0.0));
  EXPECT_TRUE(out.qd_radps.allFinite());
  EXPECT_EQ(out.qd_radps.norm(), 0.0);
}

TEST(InverseKinematics, RejectsWrongSizedParameters) {
  IkParams p;
  p.priority = VecJ::Ones(5);
  EXPECT_THROW(InverseKinematics(head(), p), std::invalid_argument);
  p.priority = VecJ();
  p.accel_max = VecJ::Ones(3);
  EXPECT_THROW(InverseKinematics(head(), p), std::invalid_argument);
}

}  // namespace
