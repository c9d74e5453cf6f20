#include "gaze/dds/convert.hpp"
#include "gaze/dds/dds.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>

namespace gaze::dds {

static_assert(sizeof(gaze_msgs_JointCommand::velocity_rad_s) / sizeof(double) == kMaxWireJoints,
              "kMaxWireJoints (controller_node.hpp) must be the IDL's MAX_JOINTS");

GazeGoal goal_from_idl(const gaze_msgs_GazeGoal& s) {
  GazeGoal g;
  g.client_id = s.client_id;
  g.goal_seq = s.goal_seq;
  const auto mode = static_cast<int64_t>(s.mode);
  g.mode = mode >= 0 && mode < kGoalModeCount ? static_cast<GoalMode>(mode) : static_cast<GoalMode>(kGoalModeCount);
  g.target_id = s.target_id;
  const auto frame = static_cast<int64_t>(s.frame);
  g.frame = frame == 0 ? GoalFrame::kHeadBase : frame == 1 ? GoalFrame::kWorld : static_cast<GoalFrame>(2);
  g.point_m = Eigen::Vector3d(s.point_m[0], s.point_m[1], s.point_m[2]);
  g.camera = s.camera;
  g.stereo = s.stereo;
  for (int i = 0; i < 4; ++i) g.pixel_px[static_cast<size_t>(i)] = s.pixel_px[i];
  g.depth_m = s.depth_m;
  g.angles_rad = Eigen::Vector2d(s.angles_rad[0], s.angles_rad[1]);
  g.relative = s.relative;
  g.lock_mask = s.lock_mask;
  g.max_speed_radps = s.max_speed_rad_s;
  g.movement_time_s = s.movement_time_s;
  g.tolerance_rad = s.tolerance_rad;
  g.dwell_s = s.dwell_s;
  const auto sacc = static_cast<int64_t>(s.saccades);
  g.saccades = sacc >= 0 && sacc <= 2 ? static_cast<SaccadeOption>(sacc) : static_cast<SaccadeOption>(3);
  return g;
}

void goal_to_idl(const GazeGoal& g, gaze_msgs_GazeGoal& s) {
  std::memset(&s, 0, sizeof s);
  s.client_id = g.client_id;
  s.goal_seq = g.goal_seq;
  s.mode = static_cast<gaze_msgs_GoalMode>(g.mode);
  s.target_id = g.target_id;
  s.frame = static_cast<gaze_msgs_GoalFrame>(g.frame);
  for (int i = 0; i < 3; ++i) s.point_m[i] = g.point_m[i];
  s.camera = g.camera;
  s.stereo = g.stereo;
  for (int i = 0; i < 4; ++i) s.pixel_px[i] = g.pixel_px[static_cast<size_t>(i)];
  s.depth_m = g.depth_m;
  s.angles_rad[0] = g.angles_rad[0];
  s.angles_rad[1] = g.angles_rad[1];
  s.relative = g.relative;
  s.lock_mask = g.lock_mask;
  s.max_speed_rad_s = g.max_speed_radps;
  s.movement_time_s = g.movement_time_s;
  s.tolerance_rad = g.tolerance_rad;
  s.dwell_s = g.dwell_s;
  s.saccades = static_cast<gaze_msgs_SaccadeOption>(g.saccades);
}

void event_to_idl(const GazeEvent& e, int64_t t_ns, uint64_t event_seq, uint32_t controller_id, gaze_msgs_GazeEvent& s) {
  std::memset(&s, 0, sizeof s);
  s.stamp_ns = t_ns;
  s.event_seq = event_seq;
  s.controller_id = controller_id;
  s.type = static_cast<gaze_msgs_GazeEventType>(e.type);
  s.client_id = e.client_id;
  s.goal_seq = e.goal_seq;
  const auto mode = static_cast<int>(e.mode);
  s.mode = static_cast<gaze_msgs_GoalMode>(mode < kGoalModeCount ? mode : 0);
  s.reason = static_cast<uint32_t>(e.reason);
  std::snprintf(s.text, sizeof s.text, "%s", e.text.data());
  s.error_rad = e.error_rad;
  s.target_id = e.target_id;
}

// ---- the controller service ----

ObservationSample observation_from_idl(const gaze_msgs_TargetObservation& o, uint64_t writer, int64_t rx_rt_ns,
                                       int64_t rx_mono_ns) {
  ObservationSample s;
  s.writer = writer;
  s.seq = o.seq;
  s.target_id = o.target_id;
  s.frame_id = o.frame_id;
  s.capture_time_ns = o.capture_time_ns;
  s.publish_time_ns = o.publish_time_ns;
  for (size_t a = 0; a < 3; ++a) s.position_m[a] = o.position_m[a];
  for (size_t a = 0; a < 6; ++a) s.covariance_m2[a] = o.covariance_m2[a];
  s.rx_rt_ns = rx_rt_ns;
  s.rx_mono_ns = rx_mono_ns;
  return s;
}

JointStateSample joint_state_from_idl(const gaze_msgs_JointState& j, uint64_t writer) {
  JointStateSample s;
  s.writer = writer;
  s.seq = j.seq;
  s.n_joints = j.n_joints;
  s.position_rad = j.position_rad;
  s.velocity_radps = j.velocity_rad_s;
  s.stamp_rt_ns = j.stamp_ns;
  s.sender_clock_steps_ns = j.clock_steps_ns;
  return s;
}

BaseMotionSample base_motion_from_idl(const gaze_msgs_BaseMotion& b, int64_t rx_rt_ns, int64_t rx_mono_ns) {
  BaseMotionSample s;
  s.seq = b.seq;
  s.stamp_rt_ns = b.stamp_ns;
  for (size_t k = 0; k < 9; ++k) s.orientation_wb[k] = b.orientation_wb[k];
  for (size_t a = 0; a < 3; ++a) {
    s.position_m[a] = b.position_m[a];
    s.angular_velocity_w_radps[a] = b.angular_velocity_w_rad_s[a];
    s.linear_velocity_w_mps[a] = b.linear_velocity_w_m_s[a];
  }
  s.rx_rt_ns = rx_rt_ns;
  s.rx_mono_ns = rx_mono_ns;
  return s;
}

ServoApplySample servo_apply_from_idl(const gaze_msgs_ServoApply& a) {
  ServoApplySample s;
  s.controller_id = a.controller_id;
  s.result = static_cast<uint32_t>(a.result);
  s.receive_time_ns = a.receive_time_ns;
  s.apply_time_ns = a.apply_time_ns;
  s.tick_wait_ns = a.tick_wait_ns;
  return s;
}

void command_to_idl(const CommandReport& c, gaze_msgs_JointCommand& out) {
  std::memset(&out, 0, sizeof out);
  out.stamp_ns = c.stamp_rt_ns;
  out.seq = c.seq;
  out.controller_id = c.controller_id;
  out.n_joints = c.n_joints;
  for (size_t i = 0; i < c.velocity_radps.size(); ++i) out.velocity_rad_s[i] = c.velocity_radps[i];
  out.observation_seq = c.observation_seq;
  out.observation_capture_time_ns = c.observation_capture_time_ns;
  out.status = c.status;
  out.clock_steps_ns = c.clock_steps_ns;
}

void status_to_idl(const StatusReport& s, gaze_msgs_ControllerStatus& st) {
  std::memset(&st, 0, sizeof st);
  st.cycle_time_ns = s.cycle_time_ns;
  st.wake_time_ns = s.wake_time_ns;
  st.command_publish_time_ns = s.command_publish_time_ns;
  st.cycle = s.cycle;
  st.controller_id = s.controller_id;
  st.status = s.status;
  copy_text(st.status_text, s.status_text);
  st.compute_time_us = s.compute_time_us;
  st.observation_is_new = s.observation_is_new;
  st.observation_seq = s.observation_seq;
  st.observation_capture_time_ns = s.observation_capture_time_ns;
  st.observation_publish_time_ns = s.observation_publish_time_ns;
  st.observation_receive_time_ns = s.observation_receive_time_ns;
  st.observation_age_s = s.observation_age_s;
  for (size_t a = 0; a < 3; ++a) {
    st.estimate_m[a] = s.estimate_m[a];
    st.prediction_m[a] = s.prediction_m[a];
    st.fixation_point_m[a] = s.fixation_point_m[a];
  }
  for (size_t a = 0; a < 2; ++a) {
    st.theta_rad[a] = s.theta_rad[a];
    st.theta_f_rad[a] = s.theta_f_rad[a];
    st.dtheta_rad[a] = s.dtheta_rad[a];
    st.kp_per_s[a] = s.kp_per_s[a];
    st.kff[a] = s.kff[a];
  }
  st.k0 = s.k0;
  st.h0 = s.h0;
  st.n_joints = s.n_joints;
  for (size_t i = 0; i < s.w.size(); ++i) {
    st.w[i] = s.w[i];
    st.q_rad[i] = s.q_rad[i];
    st.qd_cmd_rad_s[i] = s.qd_cmd_radps[i];
  }
  st.joint_state_stamp_ns = s.joint_state_stamp_ns;
  st.observations_accepted = s.observations_accepted;
  st.observations_rejected = s.observations_rejected;
  st.joint_states_rejected = s.joint_states_rejected;
  st.goal_client_id = s.goal_client_id;
  st.goal_seq = s.goal_seq;
  st.goal_mode = static_cast<gaze_msgs_GoalMode>(s.goal_mode);
  st.goal_state = static_cast<gaze_msgs_GoalState>(s.goal_state);
  st.tracked_target_id = s.tracked_target_id;
  st.saccade_active = s.saccade_active;
  st.goal_error_rad = s.goal_error_rad;
  st.goals_accepted = s.goals_accepted;
  st.goals_rejected = s.goals_rejected;
  st.egomotion_state = s.egomotion_state;
  st.base_motion_age_s = s.base_motion_age_s;
  st.base_motion_accepted = s.base_motion_accepted;
  st.base_motion_rejected = s.base_motion_rejected;
}

// ---- the servo gateway and the simulated base ----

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

// ---- the vision gateway ----

void observation_to_idl(int64_t capture_time_ns, int64_t publish_time_ns, uint64_t seq, uint32_t frame_id,
                        const std::array<double, 3>& position_m, gaze_msgs_ObservationSource source, uint32_t target_id,
                        gaze_msgs_TargetObservation& out) {
  std::memset(&out, 0, sizeof out);
  out.capture_time_ns = capture_time_ns;
  out.publish_time_ns = publish_time_ns;
  out.seq = seq;
  out.frame_id = frame_id;
  for (size_t i = 0; i < 3; ++i) out.position_m[i] = position_m[i];
  out.source = source;
  out.target_id = target_id;
}

void set_observation_covariance(const std::array<double, 6>& covariance_m2, gaze_msgs_TargetObservation& out) {
  for (size_t i = 0; i < 6; ++i) out.covariance_m2[i] = covariance_m2[i];
}

void truth_to_idl(int64_t stamp_ns, double trajectory_time_s, uint32_t target_id, const std::array<double, 3>& position_m,
                  gaze_msgs_TargetTruth& out) {
  std::memset(&out, 0, sizeof out);
  out.stamp_ns = stamp_ns;
  out.trajectory_time_s = trajectory_time_s;
  out.target_id = target_id;
  for (size_t i = 0; i < 3; ++i) out.position_m[i] = position_m[i];
}

}  // namespace gaze::dds
