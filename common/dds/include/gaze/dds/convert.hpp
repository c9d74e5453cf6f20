#pragma once
/// Conversions between the IDL's samples and the core's plain types, in one
/// place (the services convert here, never field by field in their mains).
/// Each function fills the whole sample (zeroed first where the sample has
/// fields the core does not set).
#include "gaze/egomotion.hpp"
#include "gaze/head_model.hpp"
#include "gaze/servo_node.hpp"
#include "gaze_msgs.h"

#include <cstdint>

namespace gaze::dds {

// servo gateway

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

}  // namespace gaze::dds
