#pragma once
/// Every conversion between the IDL's samples (gaze_msgs.h) and the core's
/// plain types, in one place: the services only take, convert and write.
/// Out-of-range enum values from the wire are mapped to values the core's
/// validation refuses, never cast blindly. No allocation.
#include "gaze/controller_node.hpp"
#include "gaze/egomotion.hpp"
#include "gaze/goals.hpp"
#include "gaze/head_model.hpp"
#include "gaze/servo_node.hpp"
#include "gaze_msgs.h"

#include <array>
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

// ---- the controller service (gaze::ControllerNode) ----
/// writer: the sample's publication handle; rx_*: when it was taken.
ObservationSample observation_from_idl(const gaze_msgs_TargetObservation& o, uint64_t writer, int64_t rx_rt_ns,
                                       int64_t rx_mono_ns);
/// Points into s (valid while s is).
JointStateSample joint_state_from_idl(const gaze_msgs_JointState& s, uint64_t writer);
BaseMotionSample base_motion_from_idl(const gaze_msgs_BaseMotion& b, int64_t rx_rt_ns, int64_t rx_mono_ns);
ServoApplySample servo_apply_from_idl(const gaze_msgs_ServoApply& a);
void command_to_idl(const CommandReport& c, gaze_msgs_JointCommand& out);
void status_to_idl(const StatusReport& s, gaze_msgs_ControllerStatus& out);

// ---- the servo gateway (gaze::servo::ServoNode) and the simulated base ----

/// The joint state the servo gateway publishes: the backend's measured state
/// (stamp_ns: its sampling instant), the velocity last sent, the mode and the
/// command in use (0, 0: none), the sum of this computer's clock steps.
struct JointStateFields {
  int64_t stamp_ns = 0;
  uint64_t seq = 0;
  const VecJ* q_rad = nullptr;
  const VecJ* qd_radps = nullptr;
  const VecJ* command_radps = nullptr;
  servo::Mode mode = servo::Mode::kIdle;
  uint64_t applied_command_seq = 0;
  uint32_t applied_controller_id = 0;
  int64_t clock_steps_ns = 0;
};
void joint_state_to_idl(const JointStateFields& f, gaze_msgs_JointState& out);
/// An apply record of the servo gateway's node.
void servo_apply_to_idl(const servo::ApplyRecord& a, gaze_msgs_ServoApply& out);
/// One base-motion sample (the simulated IMU's, t_s its base time) stamped
/// at epoch_rt_ns + t_s on the realtime clock.
void base_motion_to_idl(const BaseMotion& b, int64_t epoch_rt_ns, uint64_t seq, gaze_msgs_BaseMotion& out);

// ---- the vision gateway ----
/// An observation of the vision gateway's sources (UDP, replay, simulated
/// camera): stamps on the realtime clock, position in frame_id.
void observation_to_idl(int64_t capture_time_ns, int64_t publish_time_ns, uint64_t seq, uint32_t frame_id,
                        const std::array<double, 3>& position_m, gaze_msgs_ObservationSource source, uint32_t target_id,
                        gaze_msgs_TargetObservation& out);
/// Its covariance (xx, xy, xz, yy, yz, zz [m^2] in frame_id): the stereo front end's.
void set_observation_covariance(const std::array<double, 6>& covariance_m2, gaze_msgs_TargetObservation& out);
/// The simulated source's true target at stamp_ns (trajectory time t_s).
void truth_to_idl(int64_t stamp_ns, double trajectory_time_s, uint32_t target_id, const std::array<double, 3>& position_m,
                  gaze_msgs_TargetTruth& out);

}  // namespace gaze::dds
