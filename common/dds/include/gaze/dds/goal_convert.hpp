#pragma once
/// Conversions between the goal and event samples of the IDL and the core's
/// goal types (gaze/goals.hpp). Out-of-range enum values from the wire are
/// mapped to values the core's validation refuses, never cast blindly.
#include "gaze/goals.hpp"
#include "gaze_msgs.h"

#include <cstdint>

namespace gaze::dds {

/// A received goal as the core sees it. An unknown mode becomes a mode value
/// >= kGoalModeCount (refused as "unknown mode"), an unknown frame kWorld + 1
/// (refused as "unknown frame"), an unknown saccade option 3 (refused as a bad option).
GazeGoal goal_from_idl(const gaze_msgs_GazeGoal& g);
/// The sample a client writes for a core goal (stamp_ns set by the caller).
void goal_to_idl(const GazeGoal& g, gaze_msgs_GazeGoal& out);
/// The event sample; t_ns is the event's time on the wire's clock.
void event_to_idl(const GazeEvent& e, int64_t t_ns, uint64_t event_seq, uint32_t controller_id, gaze_msgs_GazeEvent& out);

}  // namespace gaze::dds
