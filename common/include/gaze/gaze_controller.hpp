#pragma once
/// The whole estimation-and-control step of the paper (Fig. 3), as one stage:
/// target estimator -> control law -> (weighted) inverse kinematics with
/// self-motion -> limited joint velocity command, plus the supervision that a
/// real head needs (no joint state: no motion; no observations: coast on the
/// prediction, then hold the gaze). No threads, no middleware, no allocation
/// in step().
#include "gaze/control_law.hpp"
#include "gaze/egomotion.hpp"
#include "gaze/goals.hpp"
#include "gaze/inverse_kinematics.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/target_estimator.hpp"
#include "gaze/vergence.hpp"

namespace gaze {

/// Why the controller commands what it commands. Mirrored in the IDL.
enum class GazeStatus : uint8_t {
  kWaitingForTarget = 0,  ///< no observation yet: no motion
  kTracking = 1,          ///< fresh observations, tracking
  kCoasting = 2,          ///< observations missing: following the prediction
  kTargetLost = 3,        ///< observations missing for longer than coast_s: gaze held still
  kNoJointState = 4,      ///< joint state missing or invalid: no motion
  kFixating = 5,          ///< an application goal (point, pixel, angles, hold, home): moving to it or holding it
  kRelaxed = 6,           ///< an application asked for RELAX: zero command
};
inline constexpr int kGazeStatusCount = 7;
const char* to_string(GazeStatus s);
/// A sentence for operators.
const char* describe(GazeStatus s);

struct SupervisorParams {
  double stale_after_s = 0.12;  ///< observation age beyond which the status is COASTING [s]
  double coast_s = 0.30;        ///< observation age beyond which the target is lost and the gaze held [s]
};

/// Beyond the paper, the full controller only (docs/QUALITY.md): a shorter
/// extrapolation of the estimate, and for tracking a target stronger eq. (13)
/// gains with a cap by the measured loop delay (goals to points and angles
/// keep control.*, so that saccades and movement times mean what docs/GOALS.md says). The variants feedback ... weighted, and the
/// full controller with beyond_paper false, are the paper's.
struct FullControllerParams {
  bool beyond_paper = false;  ///< the switch (config full_controller.beyond_paper; off until docs/QUALITY.md "What ships")
  bool enabled = false;       ///< in force (set by apply_variant / the loader: full variant and beyond_paper)
  double extrapolation_fraction = 0.6;  ///< EstimatorParams::extrapolation_fraction [-]
  double a_kp = 30.0, b_kp = 20.0, c_kp = 5.0;  ///< eq. (13) [1/(s rad^2)], [1/(s rad)], [1/s]
  double kp_max = 12.0;             ///< [1/s]
  double kp_delay_margin_rad = 0.54;  ///< ControlParams::kp_delay_margin_rad [rad]
  /// K_ff stays on for slow targets on target (Fig. 8's "slow and small
  /// error: off" dropped): a slow drift is followed without the lag of the
  /// feedback alone.
  bool feedforward_at_low_speed = true;
  double jump_reset_nis = 100.0;  ///< EstimatorParams::jump_reset_nis [-]
  std::array<double, 3> imm_smooth_sigma_q{};  ///< EstimatorParams::imm_smooth_sigma_q [m/s^2.5]; all 0 = two models
  double imm_stay_smooth = 0.99;    ///< EstimatorParams::imm_stay_smooth [-]
  double imm_enter_smooth = 0.0;    ///< EstimatorParams::imm_enter_smooth [-]
};

struct GazeControllerParams {
  EstimatorParams estimator;
  ControlParams control;
  IkParams ik;
  SupervisorParams supervisor;
  GoalParams goals;
  FullControllerParams full;
  /// Egomotion compensation (docs/CORE.md "Egomotion compensation"): used
  /// only once base-motion samples arrive (add_base_motion).
  EgomotionParams egomotion;
};
/// The parameters in force: params with params.full applied when it is enabled.
GazeControllerParams effective_params(const GazeControllerParams& params);

/// One control cycle's inputs (joint state as read at t_s).
struct CycleInput {
  double t_s = 0.0;  ///< control instant t_k on the controller's clock [s]
  VecJ q_rad;        ///< joint positions
  bool joint_state_valid = true;
  /// Measured delay of the loop beyond the in-process loop: the network's
  /// delay above its fastest, both ways (LoopDelayMeter) [s]; 0 in process.
  double loop_delay_s = 0.0;
};

struct CycleOutput {
  GazeStatus status = GazeStatus::kWaitingForTarget;
  VecJ qd_cmd_radps;  ///< command to the servos
  Eigen::Vector3d estimate_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d prediction_m = Eigen::Vector3d::Zero();
  double observation_age_s = 0.0;  ///< t_k minus the capture time of the newest fused observation
  ControlOutput control;
  IkOutput ik;
  // The goal in force (docs/GOALS.md)
  uint32_t goal_client_id = 0;  ///< 0: the default goal (track target 0)
  uint64_t goal_seq = 0;
  GoalMode goal_mode = GoalMode::kTrackTarget;
  GoalState goal_state = GoalState::kWaiting;
  uint32_t tracked_target_id = 0;
  bool saccade_active = false;
  /// Where the camera axis meets the goal depth, from the joint state [m, B].
  Eigen::Vector3d fixation_point_m = Eigen::Vector3d::Zero();
  double goal_error_rad = 0.0;  ///< camera axis vs the goal direction [rad]
  /// Two-eye heads: the vergence row of the fixation task (gamma = q_pan2 -
  /// q_pan1 toward the gamma* of the estimated target or the goal point);
  /// zero for one eye.
  RowControl vergence;
  /// Egomotion compensation in force this cycle (OFF: no base motion, the
  /// paper's controller; STALE: the stream stopped, no compensation).
  EgomotionState egomotion = EgomotionState::kOff;
  double base_motion_age_s = 0.0;  ///< since the last accepted base-motion sample arrived [s] (inf: none)
};

/// The estimation-and-control step with its application goals. With no goal
/// ever submitted it tracks target 0 exactly as the paper's controller does.
/// Goals (submit_goal) are validated at once against the last joint state and
/// take effect in the next step; the newest accepted goal preempts the one in
/// force. Events (acceptance, rejection, motion onset and done, saccades,
/// targets acquired and lost, suspension) are queued for the caller to publish.
class GazeController {
 public:
  /// Throws std::invalid_argument for parameters that do not fit the model
  /// (goals.max_targets outside [1, 8], a saccade priority of the wrong size).
  /// Computes the HOME posture (allocates: start-up only).
  GazeController(const HeadModel& model, const GazeControllerParams& params);
  /// Offers an observation of target m.target_id that arrived at now_s.
  /// Returns the filter's verdict. No allocation.
  MeasurementVerdict add_measurement(const Measurement& m, double now_s);
  /// The ideal-sensing reference: target target_id is known exactly at t_s
  /// (position, velocity, acceleration in frame B), no latency, no noise.
  /// The rest of the cycle is unchanged. No allocation.
  MeasurementVerdict set_target_truth(uint32_t target_id, double t_s, const Eigen::Vector3d& p_m,
                                      const Eigen::Vector3d& v_mps, const Eigen::Vector3d& a_mps2);
  /// Offers a base-motion sample (IMU or torso state) that arrived at now_s:
  /// validated (BaseMotionGate) and kept. From the first accepted one, the
  /// targets are tracked in W and the base's motion is fed forward; when no
  /// sample is accepted for egomotion.max_age_s, the controller falls back to
  /// no compensation (EGOMOTION_LOST), and back (EGOMOTION_RESUMED, the
  /// filters restart) when fresh samples come. No allocation, never throws.
  BaseMotionVerdict add_base_motion(const BaseMotion& b, double now_s);
  const BaseMotionCounters& base_motion_counters() const { return base_gate_.counters(); }
  EgomotionState egomotion_state() const { return ego_state_; }
  /// Fallbacks to no compensation since start (the stream went stale).
  uint64_t egomotion_fallbacks() const { return ego_fallbacks_; }
  /// Validates and, when valid, accepts a goal received at now_s: it is in
  /// force from the next step. Pushes GOAL_ACCEPTED (and GOAL_PREEMPTED for
  /// the goal it replaces) or GOAL_REJECTED. No allocation, never throws.
  GoalRejectReason submit_goal(const GazeGoal& goal, double now_s);
  /// Runs one cycle. No allocation.
  const CycleOutput& step(const CycleInput& in);

  const HeadModel& model() const { return model_; }
  /// The estimator of the tracked target (of target 0 before any goal).
  const TargetEstimator& estimator() const;
  /// Counts over every target's estimator since start.
  EstimatorCounters counters() const;
  const KinematicsData& kinematics_data() const { return kin_; }
  const GazeControllerParams& params() const { return params_; }
  const CycleOutput& last() const { return out_; }
  /// The cap on K_p in force (kp_max, or lower for the measured loop delay) [1/s].
  double kp_cap() const { return control_.kp_cap(); }
  EventQueue& events() { return events_; }
  const GazeGoal& goal() const { return goal_; }
  /// The HOME posture: lowest H0 looking straight ahead [rad].
  const VecJ& home_posture() const { return q_home_; }
  uint64_t goals_accepted() const { return goals_accepted_; }
  uint64_t goals_rejected() const { return goals_rejected_; }
  /// True if target_id was observed within goals.target_memory_s before now_s.
  bool target_known(uint32_t target_id, double now_s) const;

 private:
  struct TargetSlot {
    bool used = false;
    uint32_t id = 0;
    TargetEstimator estimator;
    double last_capture_s = -1e300;
    double last_arrival_s = -1e300;
    bool lost = false;
    explicit TargetSlot(const EstimatorParams& p) : estimator(p) {}
  };
  TargetSlot* slot_of(uint32_t id);
  /// The slot of id, or a free or forgotten one taken for it; nullptr (counted) if none.
  TargetSlot* claim_slot(uint32_t id, double now_s);
  const TargetSlot* slot_of(uint32_t id) const;
  void no_motion(GazeStatus s);
  void event(GazeEventType type, double t_s, const GazeGoal& goal, GoalRejectReason reason = GoalRejectReason::kNone,
             const char* detail = nullptr);
  GoalRejectReason validate(const GazeGoal& g, double now_s, Eigen::Vector3d& point_m, Eigen::Vector2d& angles_rad,
                            char* detail, size_t detail_size);
  /// Can the unlocked joints point the camera at the point (use_point) or the angles, within their limits?
  bool reachable(bool use_point, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad, uint32_t lock_mask,
                 double tolerance_rad);
  /// The search from q_start; q gets the posture it ended at.
  bool reachable_from(const VecJ& q_start, bool use_point, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad,
                      uint32_t lock_mask, double tolerance_rad, VecJ& q);
  /// Joint-space move toward q_target (HOME, routes): fills the command; returns the largest free joint's distance.
  double joint_move(const VecJ& q_rad, const VecJ& q_target_rad);
  void update_progress(double t_s, double error_rad, bool tracking);
  const CycleOutput& step_home(const CycleInput& in);
  double goal_tolerance() const;
  /// The egomotion state at now_s (events on a change; restarts the filters
  /// when compensation starts, since their frame changes).
  void update_egomotion(double now_s);
  /// The base pose used for an instant: the gate's (COMPENSATING) or the one held (STALE).
  const BaseMotion& base_at(double t_s);
  double goal_dwell() const;
  bool saccades_enabled() const;

  const HeadModel& model_;
  GazeControllerParams params_;
  std::vector<TargetSlot> slots_;  ///< sized once (goals.max_targets); never resized
  ControlLaw control_;       ///< tracking a target (full_controller.* applied when enabled)
  ControlLaw control_goal_;  ///< points, angles, pixels, hold: the control.* gains (docs/GOALS.md)
  InverseKinematics ik_;
  KinematicsData kin_, kin_scratch_;
  TaskJacobian J_scratch_;
  FixationJacobian J3_;  ///< two-eye heads: the 3-row fixation Jacobian
  TaskJacobianPinv pinv_scratch_;
  FixationJacobian J3_scratch_;  ///< goal validation of a two-eye head (both eyes must see the point)
  FixationJacobianPinv pinv3_scratch_;
  CycleOutput out_;
  EventQueue events_;
  EstimatorCounters evicted_counts_;  ///< counts of estimators whose slot went to a new target
  uint64_t rejected_no_slot_ = 0;
  // The goal in force and its resolved aim.
  GazeGoal goal_;
  bool goal_started_ = false;  ///< the first step of the goal ran (onset checked)
  Eigen::Vector3d aim_point_m_ = Eigen::Vector3d::Zero();  ///< point, pixel, hold
  Eigen::Vector2d aim_angles_rad_ = Eigen::Vector2d::Zero();  ///< angles
  VecJ q_home_;
  // A goal only reachable from another posture: joint space to q_route_ first.
  bool route_active_ = false;
  bool route_candidate_needed_ = false;
  VecJ q_route_, route_candidate_;
  Eigen::Vector3d n_home_ = Eigen::Vector3d::UnitX();  ///< camera axis in the HOME posture
  VecJ q_last_;          ///< joint state of the last step with a valid one
  bool have_q_ = false;
  bool suspended_ = false;
  double within_since_s_ = -1.0;  ///< start of the current stretch within tolerance (-1: outside)
  bool done_sent_ = false;
  bool tracking_seen_ = false;  ///< TRACK_TARGET: the target was acquired (TARGET_ACQUIRED sent)
  // Planned movement (saccade or movement time): theta_ref = theta0 + (theta_goal - theta0) s(tau).
  bool profile_active_ = false;
  bool profile_is_saccade_ = false;
  double profile_t0_s_ = 0.0, profile_duration_s_ = 0.0;
  Eigen::Vector2d profile_theta0_rad_ = Eigen::Vector2d::Zero();
  double profile_gamma0_rad_ = 0.0;  ///< two-eye heads: the vergence at the profile's start [rad]
  double saccade_end_s_ = -1e300;
  uint64_t goals_accepted_ = 0, goals_rejected_ = 0;
  struct ClientBook {
    uint32_t client_id = 0;
    uint64_t last_seq = 0;
    double last_s = -1e300;
  };
  std::array<ClientBook, 32> clients_{};
  BaseMotionGate base_gate_;
  EgomotionState ego_state_ = EgomotionState::kOff;
  BaseMotion base_held_;     ///< STALE: the base as last seen, at rest
  BaseMotion base_scratch_, base_lead_;
  uint64_t ego_fallbacks_ = 0;
};

}  // namespace gaze
