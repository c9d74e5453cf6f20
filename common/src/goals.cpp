#include "gaze/goals.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace gaze {

const char* to_string(GoalMode m) {
  switch (m) {
    case GoalMode::kTrackTarget: return "TRACK_TARGET";
    case GoalMode::kLookAtPoint: return "LOOK_AT_POINT";
    case GoalMode::kLookAtPixel: return "LOOK_AT_PIXEL";
    case GoalMode::kLookAtAngles: return "LOOK_AT_ANGLES";
    case GoalMode::kHold: return "HOLD";
    case GoalMode::kHome: return "HOME";
    case GoalMode::kRelax: return "RELAX";
  }
  return "UNKNOWN";
}

const char* to_string(GoalState s) {
  switch (s) {
    case GoalState::kMoving: return "MOVING";
    case GoalState::kReached: return "REACHED";
    case GoalState::kTracking: return "TRACKING";
    case GoalState::kWaiting: return "WAITING";
    case GoalState::kRelaxed: return "RELAXED";
    case GoalState::kSuspended: return "SUSPENDED";
  }
  return "UNKNOWN";
}

const char* to_string(GoalRejectReason r) {
  switch (r) {
    case GoalRejectReason::kNone: return "accepted";
    case GoalRejectReason::kBadIdentity: return "bad identity";
    case GoalRejectReason::kStaleSequence: return "goal sequence not increasing";
    case GoalRejectReason::kUnknownMode: return "unknown mode";
    case GoalRejectReason::kNotFinite: return "not finite";
    case GoalRejectReason::kBadOption: return "option out of range";
    case GoalRejectReason::kUnknownFrame: return "unknown frame";
    case GoalRejectReason::kBehindHead: return "not in front of the head";
    case GoalRejectReason::kOutOfRange: return "distance out of range";
    case GoalRejectReason::kOutOfReach: return "out of reach";
    case GoalRejectReason::kUnknownTarget: return "unknown target";
    case GoalRejectReason::kAllJointsLocked: return "every joint locked";
    case GoalRejectReason::kBadLockMask: return "lock of a joint the head does not have";
    case GoalRejectReason::kBadCamera: return "unknown camera";
    case GoalRejectReason::kPixelOutsideImage: return "pixel outside the image";
    case GoalRejectReason::kBadDisparity: return "stereo disparity out of range";
    case GoalRejectReason::kNoJointState: return "no joint state";
  }
  return "unknown reason";
}

void describe_goal(const GazeGoal& g, char* out, size_t size) {
  constexpr double kDeg = 57.29577951308232;
  int n = 0;
  switch (g.mode) {
    case GoalMode::kTrackTarget: n = std::snprintf(out, size, "track target %u", g.target_id); break;
    case GoalMode::kLookAtPoint:
      n = std::snprintf(out, size, "look at (%.2f, %.2f, %.2f) m in the %s frame", g.point_m.x(), g.point_m.y(),
                        g.point_m.z(), g.frame == GoalFrame::kWorld ? "world" : "head base");
      break;
    case GoalMode::kLookAtPixel:
      n = g.stereo ? std::snprintf(out, size, "look at stereo pixels (%.0f, %.0f) (%.0f, %.0f)", g.pixel_px[0],
                                   g.pixel_px[1], g.pixel_px[2], g.pixel_px[3])
                   : std::snprintf(out, size, "look at pixel (%.0f, %.0f) at %.2f m", g.pixel_px[0], g.pixel_px[1],
                                   g.depth_m);
      break;
    case GoalMode::kLookAtAngles:
      n = std::snprintf(out, size, "%s pan %.1f, tilt %.1f deg", g.relative ? "turn by" : "look at", g.angles_rad[0] * kDeg,
                        g.angles_rad[1] * kDeg);
      break;
    case GoalMode::kHold: n = std::snprintf(out, size, "hold the fixation point"); break;
    case GoalMode::kHome: n = std::snprintf(out, size, "go home (lowest-cost posture looking straight ahead)"); break;
    case GoalMode::kRelax: n = std::snprintf(out, size, "relax: zero command"); break;
  }
  if (g.lock_mask != 0U && n > 0 && static_cast<size_t>(n) < size) {
    std::snprintf(out + n, size - static_cast<size_t>(n), ", joints 0x%x locked", g.lock_mask);
  }
}

const char* to_string(GazeEventType e) {
  switch (e) {
    case GazeEventType::kGoalAccepted: return "GOAL_ACCEPTED";
    case GazeEventType::kGoalRejected: return "GOAL_REJECTED";
    case GazeEventType::kGoalPreempted: return "GOAL_PREEMPTED";
    case GazeEventType::kMotionOnset: return "MOTION_ONSET";
    case GazeEventType::kMotionDone: return "MOTION_DONE";
    case GazeEventType::kSaccadeOnset: return "SACCADE_ONSET";
    case GazeEventType::kSaccadeDone: return "SACCADE_DONE";
    case GazeEventType::kTargetAcquired: return "TARGET_ACQUIRED";
    case GazeEventType::kTargetLost: return "TARGET_LOST";
    case GazeEventType::kSuspended: return "SUSPENDED";
    case GazeEventType::kResumed: return "RESUMED";
    case GazeEventType::kEgomotionLost: return "EGOMOTION_LOST";
    case GazeEventType::kEgomotionResumed: return "EGOMOTION_RESUMED";
  }
  return "UNKNOWN";
}

void EventQueue::push(const GazeEvent& e) {
  if (count_ == kCapacity) {
    head_ = (head_ + 1) % kCapacity;  // drop the oldest
    --count_;
    ++overwritten_;
  }
  ring_[(head_ + count_) % kCapacity] = e;
  ++count_;
  ++pushed_;
}

bool EventQueue::pop(GazeEvent& out) {
  if (count_ == 0) return false;
  out = ring_[head_];
  head_ = (head_ + 1) % kCapacity;
  --count_;
  return true;
}

uint32_t lock_mask_from_names(const HeadModel& model, const std::vector<std::string>& items) {
  uint32_t mask = 0;
  for (const std::string& item : items) {
    bool matched = false;
    for (int i = 0; i < model.dof(); ++i) {
      const std::string& name = model.joint(i).name;
      const bool eye = name.find("eye") != std::string::npos;
      if ((item == "eyes" && eye) || (item == "neck" && !eye) || item == name || item == std::to_string(i)) {
        mask |= 1U << i;
        matched = true;
      }
    }
    if (!matched) {
      std::string names;
      for (int i = 0; i < model.dof(); ++i) names += (names.empty() ? "" : ", ") + model.joint(i).name;
      throw std::invalid_argument("'" + item + "' is no joint: expected neck, eyes, 0.." + std::to_string(model.dof() - 1) +
                                  " or one of " + names);
    }
  }
  return mask;
}

double min_jerk(double tau) {
  const double t = std::clamp(tau, 0.0, 1.0);
  return t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
}

double min_jerk_rate(double tau) {
  if (tau <= 0.0 || tau >= 1.0) return 0.0;
  return 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau);
}

double min_jerk_duration(double amplitude_rad, double peak_speed_radps, double peak_accel_radps2) {
  const double a = std::abs(amplitude_rad);
  // Peak speed 1.875 a / D at tau = 1/2; peak acceleration 10/sqrt(3) a / D^2 at tau = 1/2 -/+ sqrt(3)/6.
  const double d_speed = peak_speed_radps > 0.0 ? 1.875 * a / peak_speed_radps : 0.0;
  const double d_accel = peak_accel_radps2 > 0.0 ? std::sqrt(5.773502691896258 * a / peak_accel_radps2) : 0.0;
  return std::max(d_speed, d_accel);
}

}  // namespace gaze
