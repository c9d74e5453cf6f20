#include "gaze/goal_manager.hpp"

#include <cstdio>

namespace gaze {

namespace {
constexpr double kRadToDeg = 57.29577951308232;
}  // namespace

const char* to_string(GoalPhase p) {
  switch (p) {
    case GoalPhase::kPending: return "PENDING";
    case GoalPhase::kPendingRoute: return "PENDING_ROUTE";
    case GoalPhase::kRouting: return "ROUTING";
    case GoalPhase::kApproach: return "APPROACH";
    case GoalPhase::kSeeking: return "SEEKING";
    case GoalPhase::kTracking: return "TRACKING";
    case GoalPhase::kRelaxed: return "RELAXED";
  }
  return "UNKNOWN";
}

void push_event(EventQueue& q, GazeEventType type, double t_s, const GazeGoal& g, double error_rad, GoalRejectReason reason,
                const char* detail) {
  GazeEvent e;
  e.t_s = t_s;
  e.type = type;
  e.client_id = g.client_id;
  e.goal_seq = g.goal_seq;
  e.mode = g.mode;
  e.reason = reason;
  e.target_id = g.mode == GoalMode::kTrackTarget ? g.target_id : 0U;
  e.error_rad = error_rad;
  const char* words = detail != nullptr && detail[0] != '\0' ? detail : to_string(type);
  std::snprintf(e.text.data(), e.text.size(), "%s", words);
  q.push(e);
}

GoalManager::GoalManager(const GoalParams& params, int dof) : params_(params), q_route_(VecJ::Zero(dof)) {
  goal_ = GazeGoal{};  // the default goal: track target 0
}

double GoalManager::tolerance_rad() const { return goal_.tolerance_rad > 0.0 ? goal_.tolerance_rad : params_.tolerance_rad; }

double GoalManager::dwell_s() const { return goal_.dwell_s > 0.0 ? goal_.dwell_s : params_.dwell_s; }

bool GoalManager::saccades_enabled() const {
  if (goal_.is_default()) return false;  // no goal sent: the paper's controller, unchanged
  switch (goal_.saccades) {
    case SaccadeOption::kOn: return true;
    case SaccadeOption::kOff: return false;
    case SaccadeOption::kDefault: break;
  }
  return params_.saccades;
}

void GoalManager::accept(const GazeGoal& g, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad,
                         const VecJ* route_posture, double now_s, EventQueue& q, double error_rad) {
  if (!goal_.is_default()) {
    char text[96];
    std::snprintf(text, sizeof text, "preempted by goal %llu of client %u", static_cast<unsigned long long>(g.goal_seq),
                  g.client_id);
    push_event(q, GazeEventType::kGoalPreempted, now_s, goal_, error_rad, GoalRejectReason::kNone, text);
  }
  goal_ = g;
  aim_point_m_ = point_m;
  aim_angles_rad_ = angles_rad;
  if (route_posture != nullptr) q_route_ = *route_posture;
  switch (g.mode) {
    case GoalMode::kTrackTarget: phase_ = GoalPhase::kSeeking; break;
    case GoalMode::kRelax: phase_ = GoalPhase::kRelaxed; break;
    default: phase_ = route_posture != nullptr ? GoalPhase::kPendingRoute : GoalPhase::kPending; break;
  }
  within_since_s_ = -1.0;
  done_ = false;
  ++accepted_;
  char text[96];
  describe_goal(goal_, text, sizeof text);
  push_event(q, GazeEventType::kGoalAccepted, now_s, goal_, error_rad, GoalRejectReason::kNone, text);
}

void GoalManager::reject(const GazeGoal& g, GoalRejectReason r, const char* detail, double now_s, EventQueue& q,
                         double error_rad) {
  ++rejected_;
  char text[96];
  std::snprintf(text, sizeof text, "%s: %s", to_string(r), detail);
  push_event(q, GazeEventType::kGoalRejected, now_s, g, error_rad, r, text);
}

void GoalManager::joint_state_lost(double t_s, EventQueue& q, double error_rad) {
  if (link_ != JointLink::kValid) return;
  link_ = JointLink::kLost;
  push_event(q, GazeEventType::kSuspended, t_s, goal_, error_rad, GoalRejectReason::kNone,
             "joint state missing or invalid: head stopped");
}

void GoalManager::joint_state_valid(double t_s, EventQueue& q, double error_rad) {
  if (link_ == JointLink::kLost) {
    push_event(q, GazeEventType::kResumed, t_s, goal_, error_rad, GoalRejectReason::kNone, "joint state back: goal resumed");
  }
  link_ = JointLink::kValid;
}

bool GoalManager::begin() {
  if (phase_ == GoalPhase::kPending) {
    phase_ = GoalPhase::kApproach;
    return true;
  }
  if (phase_ == GoalPhase::kPendingRoute) {
    phase_ = GoalPhase::kRouting;
    return true;
  }
  return false;
}

void GoalManager::route_done() {
  if (phase_ == GoalPhase::kRouting) phase_ = GoalPhase::kApproach;
}

bool GoalManager::acquire(double t_s, EventQueue& q, double error_rad) {
  if (phase_ != GoalPhase::kSeeking) return false;
  phase_ = GoalPhase::kTracking;
  char text[96];
  std::snprintf(text, sizeof text, "target %u seen: tracking it, gaze %.2f deg off", goal_.target_id, error_rad * kRadToDeg);
  push_event(q, GazeEventType::kTargetAcquired, t_s, goal_, error_rad, GoalRejectReason::kNone, text);
  return true;
}

void GoalManager::lose_target(double t_s, EventQueue& q, double error_rad) {
  if (phase_ != GoalPhase::kTracking) return;
  phase_ = GoalPhase::kSeeking;
  push_event(q, GazeEventType::kTargetLost, t_s, goal_, error_rad, GoalRejectReason::kNone,
             "target not seen for the coast time");
}

GoalState GoalManager::update_progress(double t_s, double error_rad, bool profile_active, EventQueue& q,
                                       double event_error_rad) {
  const bool tracking = goal_.mode == GoalMode::kTrackTarget;
  const double tol = tolerance_rad();
  if (error_rad <= tol) {
    if (within_since_s_ < 0.0) within_since_s_ = t_s;
    if (!done_ && !profile_active && t_s - within_since_s_ >= dwell_s() - 1e-9) {
      done_ = true;
      char text[96];
      if (goal_.mode == GoalMode::kHome) {
        std::snprintf(text, sizeof text, "home: every free joint within %.3f rad for %.2f s", params_.home_joint_tolerance_rad,
                      dwell_s());
      } else {
        std::snprintf(text, sizeof text, "on the goal: %.2f deg off, within the %.2f deg tolerance for %.2f s",
                      event_error_rad * kRadToDeg, tol * kRadToDeg, dwell_s());
      }
      push_event(q, GazeEventType::kMotionDone, t_s, goal_, event_error_rad, GoalRejectReason::kNone, text);
    }
  } else {
    within_since_s_ = -1.0;
    if (done_ && !tracking && error_rad > 2.0 * tol) {
      // A reached goal pushed off (the body moved, a joint was forced): a new motion.
      done_ = false;
      char text[96];
      std::snprintf(text, sizeof text, "pushed off the goal: %.2f deg off, above twice the %.2f deg tolerance",
                    event_error_rad * kRadToDeg, tol * kRadToDeg);
      push_event(q, GazeEventType::kMotionOnset, t_s, goal_, event_error_rad, GoalRejectReason::kNone, text);
    }
  }
  return tracking ? GoalState::kTracking : (done_ ? GoalState::kReached : GoalState::kMoving);
}

}  // namespace gaze
