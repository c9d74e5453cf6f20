#pragma once
/// Adaptive Kalman filter of Sect. III-B: a 9-state constant-acceleration
/// model of the target (eqs. 7-9, state (x, vx, ax, y, vy, ay, z, vz, az) in
/// frame B), the continuous white-jerk process noise Q(dt) of the paper, and
/// the adaptive sigma_Q law of eq. (10).
///
/// Beyond the paper: measurements carry their capture time and are fused at
/// that time. The filter keeps the state at the last fusion; an arriving
/// measurement is predicted to from there, fused, and the state at the control
/// instant t_k is predicted forward from it. Because A(dt) and Q(dt) of the
/// constant-acceleration / white-jerk model compose exactly, this equals
/// running the filter on a fine time grid. `fuse_at_capture = false` fuses at
/// the arrival (control) instant instead, as the paper does.
#include <Eigen/Core>

#include <array>
#include <cstdint>

namespace gaze {

struct EstimatorParams {
  double period_s = 0.030;  ///< control period T [s] (prediction horizon p(k+1))
  Eigen::Vector3d sigma_r_m{0.0156, 0.0088, 0.0050};  ///< measurement noise std-dev per axis [m]
  bool adaptive = true;         ///< eq. (10) on; off: sigma_Q = b_sigma_q
  double a_sigma_q = 400.0;     ///< eq. (10) slope [1/s^2.5]
  double b_sigma_q = 8.0;       ///< eq. (10) offset [m/s^2.5]
  /// Corrections smaller than this do not raise sigma_Q [m] (beyond the paper:
  /// measurement noise alone must not open the filter up; 0 = the paper's law).
  double deadband_m = 0.0;
  /// Beyond the paper: sigma_Q floor while the estimated target speed is below
  /// rest_speed_mps [m/s^2.5]; 0 = off (the paper's law).
  double rest_b_sigma_q = 0.0;
  double rest_speed_mps = 0.05;  ///< [m/s]
  double sigma_q_max = 40.0;    ///< upper bound on sigma_Q [m/s^2.5] (beyond the paper: one outlier cannot blow Q up)
  /// Beyond the paper: an interacting multiple model (IMM) filter of a
  /// static model (the target at rest: the position random-walks with density
  /// imm_steady_sigma_q, velocity and acceleration are zero) and the paper's
  /// adaptive constant-acceleration model, mixed at each fusion with Markov
  /// switching probabilities and weighted by their likelihoods: a resting
  /// target is smoothed as a resting target, a moving one is followed as the
  /// paper's filter does. false: the paper's single adaptive filter.
  bool imm = false;
  double imm_steady_sigma_q = 0.005;  ///< random walk of the resting target [m/sqrt(s)]
  double imm_stay_steady = 0.95;    ///< P(steady -> steady) per fusion [-]
  double imm_stay_manoeuvre = 0.95; ///< P(manoeuvring -> manoeuvring) per fusion [-]
  /// Beyond the paper: up to three more IMM models between the two, for
  /// smooth motion: the constant-acceleration model at these fixed, low
  /// white-jerk densities [m/s^2.5] (no eq. 10 adaptation), in any order; 0 =
  /// unused. A slow, steady motion (a drift of 0.1 m/s) is then neither held
  /// back by the static model (whose position is pinned to the last one) nor
  /// followed with the manoeuvring model's noise. All 0 = off (two models).
  /// Set by the full controller (full_controller.*).
  std::array<double, 3> imm_smooth_sigma_q{};
  double imm_stay_smooth = 0.99;  ///< P(a smooth model -> itself) per fusion [-]
  /// P(steady -> a smooth model) = P(manoeuvring -> a smooth model) per
  /// fusion [-], each; 0: a smooth model is entered only when its likelihood
  /// lifts it from the floor of 1e-6 (a fast target passing through a slow
  /// phase is not handed to it on the prior). Times the number of smooth
  /// models, below 1 - imm_stay_steady and 1 - imm_stay_manoeuvre.
  double imm_enter_smooth = 0.0;
  /// Beyond the paper: the estimate at t_k is the state extrapolated from the
  /// last fusion over this fraction of (t_k - t_fusion) [-], (0, 1]; 1 = the
  /// paper's prediction to t_k. Set by the full controller (full_controller.*).
  double extrapolation_fraction = 1.0;
  /// Beyond the paper: a measurement whose normalised innovation squared
  /// against the prediction exceeds this is a jump (a target re-detected
  /// elsewhere): the filter starts afresh at it instead of fusing it (counted
  /// in jump_resets). Smooth motion stays below ~30 (docs/QUALITY.md); 0 = off.
  double jump_reset_nis = 0.0;
  /// ... and that is at least this far from the prediction [m]: a timing
  /// glitch of a fast target (2 m/s x 50 ms = 10 cm) is no jump.
  double jump_reset_min_m = 0.15;
  bool fuse_at_capture = true;  ///< fuse at the capture time (true) or arrival time (false, paper)
  double max_age_s = 0.5;       ///< measurements older than this at arrival are rejected [s]
  double max_future_s = 0.005;  ///< capture times later than now + this are rejected [s]
  double init_sigma_v_mps = 1.0;    ///< initial velocity std-dev [m/s]
  double init_sigma_a_mps2 = 5.0;   ///< initial acceleration std-dev [m/s^2]
};

/// One target observation: where the stereo camera saw the target and when.
struct Measurement {
  double capture_time_s = 0.0;  ///< capture instant, on the controller's clock [s]
  uint64_t seq = 0;             ///< sequence number from the source
  Eigen::Vector3d p_m = Eigen::Vector3d::Zero();  ///< position in frame B [m]
  uint32_t target_id = 0;  ///< which target (the controller keeps one estimator per recently seen id)
  /// Covariance of p_m [m^2] (the stereo front end's, propagated from pixel
  /// noise); zero: not given, the estimator uses sigma_r_m. The per-axis
  /// filters use its diagonal.
  Eigen::Matrix3d cov_m2 = Eigen::Matrix3d::Zero();
};

/// The symmetric 3x3 covariance of its upper triangle (xx, xy, xz, yy, yz, zz), as the IDL carries it.
inline Eigen::Matrix3d covariance_from_upper(const std::array<double, 6>& u) {
  Eigen::Matrix3d c;
  c << u[0], u[1], u[2],  //
      u[1], u[3], u[4],   //
      u[2], u[4], u[5];
  return c;
}
inline std::array<double, 6> covariance_to_upper(const Eigen::Matrix3d& c) {
  return {c(0, 0), c(0, 1), c(0, 2), c(1, 1), c(1, 2), c(2, 2)};
}
/// A covariance a measurement may carry: finite, diagonal >= 0, and |c_ij| <= sqrt(c_ii c_jj) (up to rounding).
inline bool plausible_covariance(const Eigen::Matrix3d& c) {
  if (!c.allFinite()) return false;
  for (int i = 0; i < 3; ++i) {
    if (c(i, i) < 0.0) return false;
    for (int j = 0; j < i; ++j) {
      if (c(i, j) * c(i, j) > c(i, i) * c(j, j) * (1.0 + 1e-9) + 1e-30) return false;
    }
  }
  return true;
}

enum class MeasurementVerdict : uint8_t {
  kFused = 0,
  kRejectedNotFinite,
  kRejectedDuplicate,   ///< same sequence number or capture time as the last fused one
  kRejectedOutOfOrder,  ///< captured before the last fused measurement
  kRejectedTooOld,      ///< older than max_age_s at arrival
  kRejectedFuture,      ///< captured after now + max_future_s
  kRejectedNoTargetSlot,  ///< a new target id while every estimator serves a target seen recently
};
const char* to_string(MeasurementVerdict v);

/// Counters of everything the filter saw (for status and monitoring).
struct EstimatorCounters {
  uint64_t fused = 0;
  uint64_t rejected_not_finite = 0;
  uint64_t rejected_duplicate = 0;
  uint64_t rejected_out_of_order = 0;
  uint64_t rejected_too_old = 0;
  uint64_t rejected_future = 0;
  uint64_t rejected_no_target_slot = 0;
  uint64_t jump_resets = 0;  ///< fused by starting afresh (jump_reset_nis): not a rejection
  uint64_t rejected() const {
    return rejected_not_finite + rejected_duplicate + rejected_out_of_order + rejected_too_old + rejected_future +
           rejected_no_target_slot;
  }
  /// Adds another estimator's counts (the controller's total over its targets).
  EstimatorCounters& operator+=(const EstimatorCounters& o) {
    fused += o.fused;
    rejected_not_finite += o.rejected_not_finite;
    rejected_duplicate += o.rejected_duplicate;
    rejected_out_of_order += o.rejected_out_of_order;
    rejected_too_old += o.rejected_too_old;
    rejected_future += o.rejected_future;
    rejected_no_target_slot += o.rejected_no_target_slot;
    jump_resets += o.jump_resets;
    return *this;
  }
};

class TargetEstimator {
 public:
  using State = Eigen::Matrix<double, 9, 1>;
  using Cov = Eigen::Matrix<double, 9, 9>;

  explicit TargetEstimator(const EstimatorParams& params);

  /// Offers a measurement that arrived at now_s (controller clock). Fuses it or
  /// rejects it (counted). Never throws, never allocates.
  MeasurementVerdict add_measurement(const Measurement& m, double now_s);
  /// The ideal-sensing reference (gaze_sim --sensing ideal): the state is set
  /// to the true position, velocity and acceleration at t_s with a vanishing
  /// covariance, as if perfectly observed then; counted as fused. No allocation.
  void set_truth(double t_s, const Eigen::Vector3d& p_m, const Eigen::Vector3d& v_mps, const Eigen::Vector3d& a_mps2);
  /// Advances to the control instant t_k_s: estimate p(k) at t_k and prediction p(k+1) at t_k + T.
  void predict_to(double t_k_s);

  bool initialised() const { return initialised_; }
  /// p_t^f(k) [m, frame B], valid after predict_to.
  Eigen::Vector3d estimate_m() const { return pos(x_k_); }
  Eigen::Vector3d velocity_mps() const { return {x_k_[1], x_k_[4], x_k_[7]}; }
  /// p_t^f(k+1) [m, frame B], valid after predict_to.
  Eigen::Vector3d prediction_m() const { return pos(x_k1_); }
  const State& state() const { return x_k_; }
  const Cov& covariance() const { return P_k_; }
  Eigen::Vector3d sigma_q() const { return sigma_q_; }
  /// Time of the last fused measurement (at its capture or arrival time) [s].
  double last_fusion_time_s() const { return t_f_; }
  /// IMM: probability of the steady model after the last fusion (0 without IMM).
  double steady_probability() const { return params_.imm ? mu_[0] : 0.0; }
  /// IMM: probability of the smooth models together after the last fusion (0 without them).
  double smooth_probability() const;
  /// Normalised innovation squared of the last fused measurement (consistency check).
  double last_nis() const { return last_nis_; }
  const EstimatorCounters& counters() const { return counters_; }
  const EstimatorParams& params() const { return params_; }
  void reset();
  /// Adds dv_mps [m/s, the filter's frame] to the estimated velocity (every
  /// moving model's; the steady model has none): the filter's frame starts to
  /// move at -dv relative to the old one (the egomotion fallback). From
  /// |dv| = 0.05 m/s the steady model's probability goes to the manoeuvring
  /// model (a target at rest in the old frame moves in the new one). No-op
  /// before initialisation or for a non-finite dv. No allocation.
  void add_velocity(const Eigen::Vector3d& dv_mps);

  /// Transition A(dt) (block diagonal, eq. 8) and process noise Q(dt) (paper's Q_i) for one axis.
  static Eigen::Matrix3d transition(double dt_s);
  static Eigen::Matrix3d process_noise(double dt_s, double sigma_q);
  /// Eq. (10): sigma_Q,i = a max(0, |dp_i| - deadband) + b, clamped to [b, sigma_q_max].
  Eigen::Vector3d adapt_sigma_q(const Eigen::Vector3d& dp_m) const;

 private:
  static Eigen::Vector3d pos(const State& x) { return {x[0], x[3], x[6]}; }
  void predict(const State& x, const Cov& P, double dt_s, State& x_out, Cov& P_out) const;
  void fuse(const Measurement& m, double t_fuse_s);
  /// (Re)starts the filter at m: position measured, velocity and acceleration unknown.
  void start_at(const Measurement& m, double t_fuse_s);
  /// NIS of m against the prediction to t_fuse_s (before fusing it), and the distance [m].
  double innovation_nis(const Measurement& m, double t_fuse_s, double& distance_m) const;
  void fuse_imm(const Measurement& m, double t_fuse_s);
  /// One Kalman update of (x, P) with m, per axis; returns the correction
  /// (new estimate minus prediction) and adds the log-likelihood of m.
  Eigen::Vector3d update(const Measurement& m, State& x, Cov& P, double& nis, double& log_likelihood) const;
  /// R_ii of axis i: the measurement's own variance when it has one, else sigma_r_m[i]^2 [m^2].
  double measurement_variance(const Measurement& m, int i) const {
    const double own = m.cov_m2(i, i);
    return own > 0.0 ? own : params_.sigma_r_m[i] * params_.sigma_r_m[i];
  }
  void predict_static(const State& x, const Cov& P, double dt_s, State& x_out, Cov& P_out) const;
  void predict_with(const State& x, const Cov& P, double dt_s, const Eigen::Vector3d& sigma_q, State& x_out,
                    Cov& P_out) const;

  EstimatorParams params_;
  bool initialised_ = false;
  // State at the last fusion (t_f_) and at the current control instant.
  State x_f_ = State::Zero();
  Cov P_f_ = Cov::Zero();
  double t_f_ = 0.0;
  uint64_t last_seq_ = 0;
  double last_capture_s_ = 0.0;
  State x_k_ = State::Zero(), x_k1_ = State::Zero();
  Cov P_k_ = Cov::Zero();
  Eigen::Vector3d sigma_q_;
  double last_nis_ = 0.0;
  // IMM model slots: the steady one, up to kMaxSmooth smooth ones, the
  // manoeuvring one; an unused slot keeps probability 0 and takes no part.
  static constexpr int kMaxSmooth = 3, kSteady = 0, kSmooth0 = 1, kManoeuvre = kSmooth0 + kMaxSmooth,
                       kModels = kManoeuvre + 1;
  using Vector5 = Eigen::Matrix<double, kModels, 1>;
  using Matrix5 = Eigen::Matrix<double, kModels, kModels>;
  /// The slots in use, in order (steady first, manoeuvring last), and how
  /// many: fixed by the parameters at construction.
  std::array<int, kModels> active_{};
  int n_active_ = 0;
  /// Predicts model slot j over dt_s with its own dynamics.
  void predict_model(int j, const State& x, const Cov& P, double dt_s, State& x_out, Cov& P_out) const;
  /// The initial model probabilities: equal over the slots in use.
  Vector5 initial_mu() const;
  // IMM: per-model state at the last fusion and probabilities.
  std::array<State, kModels> x_m_{};
  std::array<Cov, kModels> P_m_{};
  Vector5 mu_ = Vector5::Zero();
  EstimatorCounters counters_;
};

}  // namespace gaze
