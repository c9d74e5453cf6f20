#pragma once
/// The enums of the goal interface (docs/GOALS.md): goal modes, frames,
/// states, rejection reasons and event types, with their names. Mirrored in
/// the IDL (gaze_msgs::GoalMode, GazeEventType, ...). Nothing but the standard
/// library: gaze/goals.hpp (the core's goal types) and the installed
/// application SDK (gaze/client.hpp) both include it.
#include <cstdint>

namespace gaze {

enum class GoalMode : uint8_t {
  kTrackTarget = 0,  ///< follow target_id as vision sees it (the paper's predictive tracking)
  kLookAtPoint,      ///< fixate point_m (frame B, or W of the egomotion stream: GoalFrame)
  kLookAtPixel,      ///< fixate what the camera sees at a pixel (mono with depth, or a rectified stereo pair)
  kLookAtAngles,     ///< point the camera axis at pan/tilt (absolute in B, or relative to the current angles)
  kHold,             ///< keep the current fixation point
  kHome,             ///< the lowest-H0 posture looking straight ahead
  kRelax,            ///< zero command: the head stays where it is
};
inline constexpr int kGoalModeCount = 7;
const char* to_string(GoalMode m);

/// The frame of a LOOK_AT_POINT goal's point_m: the head base frame B, or
/// the world (odometry) frame W of the base-motion stream (gaze/egomotion.hpp),
/// mapped into B every cycle with the base's pose, so the gaze stays on the
/// world point while the base moves.
enum class GoalFrame : uint8_t { kHeadBase = 0, kWorld = 1 };
enum class SaccadeOption : uint8_t { kDefault = 0, kOn = 1, kOff = 2 };

/// Progress of the goal in force.
enum class GoalState : uint8_t {
  kMoving = 0,  ///< on the way to a static goal
  kReached,     ///< within tolerance for the dwell time (MOTION_DONE was sent)
  kTracking,    ///< following a target
  kWaiting,     ///< the target of a TRACK_TARGET goal is not seen (yet, or any more)
  kRelaxed,     ///< RELAX: zero command
  kSuspended,   ///< no valid joint state: the head is stopped; the goal resumes when it returns
};
const char* to_string(GoalState s);

/// Why a goal was refused (GOAL_REJECTED's reason code). Mirrored in docs/GOALS.md.
enum class GoalRejectReason : uint8_t {
  kNone = 0,
  kBadIdentity,         ///< client id 0 or goal seq 0
  kStaleSequence,       ///< goal seq not above the client's last one (a duplicate or a replay)
  kUnknownMode,
  kNotFinite,           ///< a NaN or infinite number
  kBadOption,           ///< tolerance, dwell, speed limit or movement time out of range
  kUnknownFrame,        ///< a frame other than head base and world, or world without a fresh base-motion stream
  kBehindHead,          ///< the point is not in front of the head (x <= 0 in B: behind, above, below or beside it)
  kOutOfRange,          ///< closer than min_distance_m or farther than max_distance_m
  kOutOfReach,          ///< no posture of the unlocked joints within their limits looks at it
  kUnknownTarget,       ///< the target id was not seen within target_memory_s
  kAllJointsLocked,     ///< every joint locked (nothing could move)
  kBadLockMask,         ///< a lock bit beyond the model's joints
  kBadCamera,           ///< a camera index the model does not have
  kPixelOutsideImage,   ///< a pixel outside the image
  kBadDisparity,        ///< a stereo pair whose disparity gives no depth in range
  kNoJointState,        ///< the goal needs the current posture (relative, pixel, hold) and there is none
};
inline constexpr int kGoalRejectReasonCount = 17;
const char* to_string(GoalRejectReason r);

enum class GazeEventType : uint8_t {
  kGoalAccepted = 0,
  kGoalRejected,
  kGoalPreempted,
  kMotionOnset,
  kMotionDone,
  kSaccadeOnset,
  kSaccadeDone,
  kTargetAcquired,
  kTargetLost,
  kSuspended,
  kResumed,
  kEgomotionLost,     ///< base-motion stream stale: compensation off (docs/CORE.md "Egomotion compensation")
  kEgomotionResumed,  ///< base motion fresh again (or first seen): compensating
};
inline constexpr int kGazeEventTypeCount = 13;
const char* to_string(GazeEventType e);

}  // namespace gaze
