#include "gaze/dds/convert.hpp"

#include <cmath>
#include <cstring>

namespace gaze::dds {

// servo gateway

void joint_state_to_idl(const JointStateFields& f, gaze_msgs_JointState& out) {
  std::memset(&out, 0, sizeof out);
  out.stamp_ns = f.stamp_ns;
  out.seq = f.seq;
  const int n = static_cast<int>(f.q_rad->size());
  out.n_joints = static_cast<uint32_t>(n);
  for (int j = 0; j < n; ++j) {
    out.position_rad[j] = (*f.q_rad)[j];
    out.velocity_rad_s[j] = (*f.qd_radps)[j];
    out.command_rad_s[j] = (*f.command_radps)[j];
  }
  out.mode = static_cast<gaze_msgs_ServoMode>(f.mode);
  out.applied_command_seq = f.applied_command_seq;
  out.applied_controller_id = f.applied_controller_id;
  out.clock_steps_ns = f.clock_steps_ns;
}

void servo_apply_to_idl(const servo::ApplyRecord& a, gaze_msgs_ServoApply& out) {
  std::memset(&out, 0, sizeof out);
  out.command_seq = a.command_seq;
  out.controller_id = a.controller_id;
  out.command_stamp_ns = a.command_stamp_ns;
  out.receive_time_ns = a.receive_time_ns;
  out.apply_time_ns = a.apply_time_ns;
  out.result = static_cast<gaze_msgs_ApplyResult>(a.result);
  out.tick_wait_ns = a.tick_wait_ns;
}

void base_motion_to_idl(const BaseMotion& b, int64_t epoch_rt_ns, uint64_t seq, gaze_msgs_BaseMotion& out) {
  std::memset(&out, 0, sizeof out);
  out.stamp_ns = epoch_rt_ns + std::llround(b.t_s * 1e9);
  out.seq = seq;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.orientation_wb[3 * r + c] = b.R_wb(r, c);
    out.position_m[r] = b.p_wb_m[r];
    out.angular_velocity_w_rad_s[r] = b.omega_w_radps[r];
    out.linear_velocity_w_m_s[r] = b.v_w_mps[r];
  }
  out.trajectory_time_s = b.t_s;
}

}  // namespace gaze::dds
