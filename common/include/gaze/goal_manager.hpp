#pragma once
/// The lifecycle of the goal in force (docs/GOALS.md "Goal lifecycle"): which
/// goal, its resolved aim, where it is in its life (GoalPhase), whether
/// MOTION_DONE was sent, the dwell timer, and whether the joint state is
/// there (JointLink). The controller (GazeController) asks it at each step
/// and tells it what happened; it sends the events of the goal's life.
///
/// GoalPhase transitions (each with the events it sends):
///
///   any           --accept()------> kPending (point, pixel, angles, hold, HOME),
///                                   kPendingRoute (the same, CheckedGoal::route),
///                                   kSeeking (TRACK_TARGET), kRelaxed (RELAX)
///                                   GOAL_PREEMPTED for the old goal (not the default), GOAL_ACCEPTED
///   any           --reject()------> unchanged                          GOAL_REJECTED
///   kPending      --begin()-------> kApproach   the goal's first cycle with a joint state; the
///   kPendingRoute --begin()-------> kRouting    caller judges MOTION_ONSET (and a movement time)
///   kRouting      --route_done()--> kApproach   every free joint within route_handover_rad
///   kSeeking      --acquire()-----> kTracking   the estimate is fresh      TARGET_ACQUIRED
///   kTracking     --lose_target()-> kSeeking    unseen for coast_s         TARGET_LOST
///
/// Orthogonal to the phase (a goal can be reached during its route, and a
/// tracked target's MOTION_DONE is not repeated after a loss):
///   - the MOTION_DONE latch (update_progress): set when the error has been
///     within tolerance for the dwell time with no planned profile running
///     (MOTION_DONE); cleared by a new goal, or, for a goal that is not
///     TRACK_TARGET, when the error exceeds twice the tolerance (MOTION_ONSET);
///   - JointLink: kNone -> kValid on the first valid joint state; kValid ->
///     kLost when it goes missing (SUSPENDED); kLost -> kValid when it comes
///     back (RESUMED). Kept across goals.
/// Pure, no allocation after construction, never throws.
#include "gaze/goals.hpp"
#include "gaze/types.hpp"

#include <Eigen/Core>

#include <cstdint>

namespace gaze {

/// Where the goal in force is in its life.
enum class GoalPhase : uint8_t {
  kPending = 0,   ///< accepted, its first cycle not run yet: that cycle judges the onset
  kPendingRoute,  ///< the same, for a goal reachable only through joint space (CheckedGoal::route)
  kRouting,       ///< joint space to the posture the validation found, until route_handover_rad
  kApproach,      ///< point, pixel, angles, hold or HOME under way or held (gaze law, profile, HOME's joint move)
  kSeeking,       ///< TRACK_TARGET: the target not acquired (not yet, or lost)
  kTracking,      ///< TRACK_TARGET: acquired (TARGET_ACQUIRED sent)
  kRelaxed,       ///< RELAX: zero command
};
const char* to_string(GoalPhase p);

/// The joint state as the goal sees it.
enum class JointLink : uint8_t {
  kNone = 0,  ///< none valid yet (a loss then sends no SUSPENDED)
  kValid,     ///< the last one was valid
  kLost,      ///< missing or invalid since a valid one (SUSPENDED sent)
};

/// One event of goal g at t_s, with the gaze error error_rad at that moment
/// and detail as its text (nullptr or empty: the event's name).
void push_event(EventQueue& q, GazeEventType type, double t_s, const GazeGoal& g, double error_rad,
                GoalRejectReason reason = GoalRejectReason::kNone, const char* detail = nullptr);

class GoalManager {
 public:
  /// With the default goal (track target 0) in force. Allocates.
  GoalManager(const GoalParams& params, int dof);

  const GazeGoal& goal() const { return goal_; }
  GoalPhase phase() const { return phase_; }
  bool motion_done() const { return done_; }
  JointLink joint_link() const { return link_; }
  bool have_joint_state() const { return link_ != JointLink::kNone; }
  bool tracking() const { return goal_.mode == GoalMode::kTrackTarget; }
  const Eigen::Vector3d& aim_point_m() const { return aim_point_m_; }  ///< point, pixel, hold [m, B]
  const Eigen::Vector2d& aim_angles_rad() const { return aim_angles_rad_; }  ///< angles [rad]
  const VecJ& route_posture() const { return q_route_; }  ///< kRouting's target posture [rad]
  uint64_t accepted() const { return accepted_; }
  uint64_t rejected() const { return rejected_; }
  /// The goal's tolerance and dwell, or the configured defaults.
  double tolerance_rad() const;
  double dwell_s() const;
  /// Saccades allowed for the goal in force (never for the default goal).
  bool saccades_enabled() const;

  /// g is in force from now (see the table above); route_posture non-null
  /// when the goal is to be approached through joint space first.
  void accept(const GazeGoal& g, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad,
              const VecJ* route_posture, double now_s, EventQueue& q, double error_rad);
  /// g refused for reason r, detail saying why.
  void reject(const GazeGoal& g, GoalRejectReason r, const char* detail, double now_s, EventQueue& q, double error_rad);
  /// The joint state of this cycle is missing or invalid / valid.
  void joint_state_lost(double t_s, EventQueue& q, double error_rad);
  void joint_state_valid(double t_s, EventQueue& q, double error_rad);
  /// kPending / kPendingRoute -> kApproach / kRouting; true if this was the
  /// goal's first cycle (the caller judges the onset), false in other phases.
  bool begin();
  /// kRouting -> kApproach.
  void route_done();
  /// kSeeking -> kTracking (TARGET_ACQUIRED); true if this acquired the target.
  bool acquire(double t_s, EventQueue& q, double error_rad);
  /// kTracking -> kSeeking (TARGET_LOST); no change in other phases.
  void lose_target(double t_s, EventQueue& q, double error_rad);
  /// The dwell timer and the MOTION_DONE latch for this cycle's error
  /// error_rad (profile_active: a planned movement runs, so not done yet);
  /// event_error_rad goes into the events. Returns the GoalState to report.
  GoalState update_progress(double t_s, double error_rad, bool profile_active, EventQueue& q, double event_error_rad);

 private:
  GoalParams params_;
  GazeGoal goal_;
  GoalPhase phase_ = GoalPhase::kSeeking;  ///< the default goal tracks target 0
  bool done_ = false;                      ///< the MOTION_DONE latch
  double within_since_s_ = -1.0;           ///< start of the current stretch within tolerance (-1: outside)
  JointLink link_ = JointLink::kNone;
  Eigen::Vector3d aim_point_m_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d aim_angles_rad_ = Eigen::Vector2d::Zero();
  VecJ q_route_;
  uint64_t accepted_ = 0, rejected_ = 0;
};

}  // namespace gaze
