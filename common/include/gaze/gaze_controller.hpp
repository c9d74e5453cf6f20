#pragma once
/// The whole estimation-and-control step of the paper (Fig. 3), as one stage:
/// target estimator -> control law -> (weighted) inverse kinematics with
/// self-motion -> limited joint velocity command, plus the supervision that a
/// real head needs (no joint state: no motion; no observations: coast on the
/// prediction, then hold the gaze). No threads, no middleware, no allocation
/// in step().
///
/// It composes parts with one job each: the targets' estimators
/// (target_bank.hpp), the validation of goals (goal_checker.hpp), the goal's
/// lifecycle (goal_manager.hpp: the GoalPhase state machine), the planned
/// movements (motion_profile.hpp) and the egomotion state
/// (egomotion_state.hpp); step() aims at the goal, plans the movement and
/// commands it.
#include "gaze/control_law.hpp"
#include "gaze/egomotion.hpp"
#include "gaze/egomotion_state.hpp"
#include "gaze/goal_checker.hpp"
#include "gaze/goal_manager.hpp"
#include "gaze/goals.hpp"
#include "gaze/inverse_kinematics.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/motion_profile.hpp"
#include "gaze/target_bank.hpp"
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
  const BaseMotionCounters& base_motion_counters() const { return ego_.gate().counters(); }
  EgomotionState egomotion_state() const { return ego_.state(); }
  /// Fallbacks to no compensation since start (the stream went stale).
  uint64_t egomotion_fallbacks() const { return ego_.fallbacks(); }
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
  const GazeGoal& goal() const { return goals_.goal(); }
  /// The HOME posture: lowest H0 looking straight ahead [rad].
  const VecJ& home_posture() const { return q_home_; }
  uint64_t goals_accepted() const { return goals_.accepted(); }
  uint64_t goals_rejected() const { return goals_.rejected(); }
  /// Where the goal in force is in its life (docs/GOALS.md "Goal lifecycle").
  GoalPhase goal_phase() const { return goals_.phase(); }
  /// True if target_id was observed within goals.target_memory_s before now_s.
  bool target_known(uint32_t target_id, double now_s) const;

 private:
  struct Aim;  ///< what one cycle aims at (gaze_controller.cpp)
  void no_motion(GazeStatus s);
  void event(GazeEventType type, double t_s, const GazeGoal& goal, GoalRejectReason reason = GoalRejectReason::kNone,
             const char* detail = nullptr);
  /// Joint-space move toward q_target (HOME, routes): fills the command; returns the largest free joint's distance.
  double joint_move(const VecJ& q_rad, const VecJ& q_target_rad);
  const CycleOutput& step_home(const CycleInput& in);
  /// The goal's direction now and one period ahead, its depth, error and
  /// vergence demand; false (no motion commanded) when a tracked target is
  /// not seen or lost.
  bool aim_at_goal(const CycleInput& in, TargetSlot* slot, Aim& a);
  bool aim_at_target(const CycleInput& in, TargetSlot* slot, Aim& a);
  /// The goal's onset, its route leg, target acquisition and the planned
  /// movements; false when the route leg commanded this cycle.
  bool plan_movement(const CycleInput& in, const Aim& a);
  /// The command: the profile's reference or the control law, the speed
  /// limit, the vergence row and the inverse kinematics.
  void command(const CycleInput& in, const Aim& a);
  /// The egomotion state at now_s (events on a change; restarts the filters
  /// when compensation starts, since their frame changes; hands their
  /// velocity over when it stops).
  void update_egomotion(double now_s);

  const HeadModel& model_;
  GazeControllerParams params_;
  ControlLaw control_;       ///< tracking a target (full_controller.* applied when enabled)
  ControlLaw control_goal_;  ///< points, angles, pixels, hold: the control.* gains (docs/GOALS.md)
  InverseKinematics ik_;
  Egomotion ego_;
  TargetBank bank_;          ///< sized once (goals.max_targets); never resized
  GoalChecker checker_;
  GoalManager goals_;
  MotionProfile profile_;    ///< planned movement (saccade or movement time)
  KinematicsData kin_;
  FixationJacobian J3_;  ///< two-eye heads: the 3-row fixation Jacobian
  CycleOutput out_;
  EventQueue events_;
  VecJ q_home_;
  Eigen::Vector3d n_home_ = Eigen::Vector3d::UnitX();  ///< camera axis in the HOME posture
  VecJ q_last_;          ///< joint state of the last step with a valid one
};

}  // namespace gaze
