#pragma once
/// Run metrics: what a run of the gaze controller did, from its per-cycle
/// records. One code for the in-process simulator (gaze_sim, ClosedLoopSim)
/// and for the monitor's report on a recording of the distributed system
/// (gaze_monitor report), so both report the same numbers. Pure, no
/// middleware; the library gaze_metrics (common/metrics/).
#include "gaze/gaze_controller.hpp"
#include "gaze/goals.hpp"
#include "gaze/head_model.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/sim_params.hpp"

#include <Eigen/Core>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace gaze {

/// One control cycle as recorded.
struct CycleRecord {
  double t_s;
  double traj_t_s;  ///< time on the trajectory (t_s - settle_s, >= 0)
  GazeStatus status;
  Eigen::Vector3d target_true_m, target_est_m, target_pred_m;  ///< frame B (the true one: as the head sees it now)
  /// The true target in W with a moving base (NaN without one: then
  /// target_true_m); the target's own motion (stops, reversals) is judged on it.
  Eigen::Vector3d target_world_m = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Vector2d theta_rad, theta_f_rad, dtheta_rad, kp, kff;
  VecJ q_rad, qd_radps, qd_cmd_radps, w;
  double k0, h0;
  /// The pointing error against the goal in force (judge_goal): the angle
  /// between n(q) and the direction to the true target while the default goal
  /// (track target 0) is in force; NaN when nothing is judged (RELAX).
  double pointing_error_rad;
  /// The angle between n(q) and the direction to the true target 0
  /// (target_true_m), whatever the goal (NaN: not known).
  double target0_pointing_error_rad = std::numeric_limits<double>::quiet_NaN();
  // Two-eye heads (0 for one eye): the true target seen by each eye, and the
  // vergence against the one that fixates the true target, |gamma* - gamma|.
  double left_eye_error_rad = 0.0;   ///< main (left) camera = pointing_error_rad
  double right_eye_error_rad = 0.0;  ///< second (right) camera
  double vergence_error_rad = 0.0;
  bool eyes_recorded = false;  ///< the three above were filled (ClosedLoopSim with a two-eye head)
};

/// What became of one scripted goal, judged on the simulated head.
struct GoalResult {
  double t_sent_s = 0.0;
  uint32_t client_id = 0;
  uint64_t goal_seq = 0;
  GoalMode mode = GoalMode::kTrackTarget;
  bool accepted = false;
  GoalRejectReason reason = GoalRejectReason::kNone;
  bool reached = false;           ///< MOTION_DONE before the goal ended (preempted or end of run)
  double time_to_reach_s = 0.0;   ///< MOTION_DONE - submission [s]
  /// Time until the independent error stayed below 1 deg until the goal ended [s] (-1: never).
  double time_within_1deg_s = -1.0;
  /// How far the gaze went past the goal along the movement (point and absolute angle goals) [deg].
  double overshoot_deg = 0.0;
  double final_error_deg = 0.0;   ///< at the goal's last cycle: point/angles/track judged on the true geometry [deg]
  bool preempted = false;
  int saccades = 0;
  double peak_joint_speed_radps = 0.0;   ///< largest |qd| of any joint during the goal
  double peak_joint_accel_radps2 = 0.0;  ///< largest |qd(k) - qd(k-1)| / T
};

/// How the pointing error against the goal in force was judged.
enum class GoalJudge : uint8_t {
  kTruth,       ///< TRACK_TARGET: against its target's true position
  kGeometry,    ///< LOOK_AT_POINT (head base frame) or absolute LOOK_AT_ANGLES: against the goal's own point or direction
  kController,  ///< the controller's own goal error (pixel, hold, home, relative angles, world frame, a target without truth)
  kNone,        ///< RELAX: nothing to judge (NaN)
};
const char* to_string(GoalJudge j);
struct GoalJudgement {
  double error_rad = 0.0;
  GoalJudge how = GoalJudge::kController;
};
/// The pointing error against the goal in force, judged on the head's state
/// (kin: camera centre p_m and axis n of the measured joints) and, where the
/// goal has an independent truth, on it: TRACK_TARGET the true position of
/// its target (target_true_m, frame B; not finite: unknown), LOOK_AT_POINT in
/// the head base frame its point, absolute LOOK_AT_ANGLES its direction; the
/// controller's own error (controller_error_rad) otherwise; RELAX: NaN. One
/// code for gaze_sim (ClosedLoopSim) and the monitor, so both judge alike.
GoalJudgement judge_goal(const GazeGoal& g, const KinematicsData& kin, const Eigen::Vector3d& target_true_m,
                         double controller_error_rad);

/// The per-goal figures of a run, one cycle at a time (ClosedLoopSim and the
/// monitor's report): the error of the goal in force, and for static goals
/// with an independent truth (point, absolute angles) the camera axis and the
/// goal's direction (for the overshoot).
struct GoalTrack {
  std::vector<double> errors;
  std::vector<Eigen::Vector3d> dir, dir_target;
  /// One cycle of goal g: its error (NaN: not judged), kin: the head now.
  void add(const GazeGoal& g, double error_rad, const KinematicsData& kin);
  /// The goal's final error, time within 1 deg and overshoot into r
  /// (period_s: the control period), then empty.
  void close(GoalResult& r, double period_s);
};

struct ErrorStats {
  double rms = 0.0, p95 = 0.0, max = 0.0;
};

struct SimSummary {
  std::string variant, trajectory;
  std::string sensing = "camera";  ///< to_string(Sensing)
  long cycles = 0;
  double duration_s = 0.0;
  /// Against the goal in force (CycleRecord::pointing_error_rad; cycles
  /// without a judgement, RELAX, are not counted).
  ErrorStats pointing_error_deg;
  ErrorStats target0_pointing_error_deg;  ///< against the true target 0, whatever the goal
  long cycles_judged = 0;                 ///< cycles after the settle time counted in pointing_error_deg
  ErrorStats task_error_pan_deg, task_error_tilt_deg;
  /// Two-eye heads: each eye's error against the true target and the
  /// vergence error against the true target's (pointing_error_deg is the
  /// main, left, eye's); JSON and text have them only when two_eyes.
  bool two_eyes = false;
  ErrorStats left_eye_error_deg, right_eye_error_deg, vergence_error_deg;
  std::vector<double> joint_range_used;  ///< (max q - min q) / (q_max - q_min) per joint
  std::vector<double> joint_min_rad, joint_max_rad;
  long joint_limit_violations = 0;     ///< hard stops hit by the simulated head
  long velocity_limit_violations = 0;  ///< cycles with a command or velocity above its limit
  /// (cycle, joint) pairs where the measured velocity changed by > 0.1 rad/s
  /// and back by > 0.1 rad/s in the next cycle: two-cycle chatter.
  long joint_velocity_chatter = 0;
  double posture_cost_final = 0.0;
  double posture_cost_at_stop = 0.0;   ///< H0 when the target comes to rest (mean of the 5 cycles up to the stop)
  double posture_cost_stop_plus_2s = 0.0;  ///< same, 2 s later
  /// The lowest H0 with the gaze on the resting target (posture.hpp): what
  /// self-motion can reach at best; 0 if the target never stops.
  double posture_cost_floor = 0.0;
  /// (H0 at stop - H0 2 s later) / (H0 at stop - floor): 1 = the floor reached.
  double self_motion_progress_2s = 0.0;
  double pointing_error_after_stop_max_deg = 0.0;  ///< from 0.5 s after the stop to the end
  double pointing_error_after_stop_rms_deg = 0.0;  ///< same span, rms
  double pointing_error_after_stop_p95_deg = 0.0;  ///< same span, 95th percentile
  double reversal_error_deg = 0.0;     ///< mean of the peak pointing errors around the target's direction reversals
  int reversals = 0;                   ///< 0: reversal_error_deg is no figure (null in JSON, "n/a" in text)
  /// A moving target came to rest for good before the end (false for one that
  /// never moved, or never stopped). false: the *_stop* figures,
  /// posture_cost_floor and self_motion_progress_2s are no figures (null in
  /// JSON, "n/a" in text); posture_cost_final is always one.
  bool target_stopped = false;
  uint64_t observations_fused = 0, observations_rejected = 0;
  /// A moving base (ClosedLoopSim::set_base_motion; JSON key base_motion,
  /// absent without one): what it did, whether the controller compensated
  /// it, the simulated IMU, and the intake's counts.
  bool base_moving = false;
  std::string base_motion;              ///< BaseMotionSource::name()
  bool egomotion_compensation = false;  ///< egomotion.compensation in force
  SimImuParams imu;
  uint64_t base_samples_accepted = 0, base_samples_rejected = 0;
  uint64_t egomotion_fallbacks = 0;     ///< stream went stale: compensation off
  double compensating_fraction = 0.0;   ///< cycles after the lead-in with egomotion COMPENSATING [-]
  std::vector<GoalResult> goals;     ///< one per scripted goal (empty without a script)
  std::vector<GazeEvent> events;     ///< every event of the run, in order
};

/// The nearest-rank percentile of every figure of a run (the simulator's
/// p95, the monitor's latency p50 / p99): sorted[floor(p (n - 1))], p in [0, 1].
/// Precondition: sorted ascending and not empty.
inline double nearest_rank(const std::vector<double>& sorted, double p) {
  return sorted[static_cast<size_t>(std::floor(p * static_cast<double>(sorted.size() - 1)))];
}

/// The summary metrics of a run from its per-cycle records (used by the
/// simulator and by gaze_monitor on a recording, so both report the same
/// numbers). settle_s: records before it are not counted as tracking;
/// period_s: the control period. Fills everything but variant, trajectory,
/// duration_s, joint_limit_violations and the observation counters.
SimSummary summarize_records(const HeadModel& model, const std::vector<CycleRecord>& records, double settle_s,
                             double period_s);

/// Summary as the JSON document of `gaze_sim --summary-json`.
std::string summary_to_json(const SimSummary& s);
/// A short human-readable summary.
std::string summary_to_text(const SimSummary& s);

}  // namespace gaze
