#include "gaze/controller_node.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace gaze {
namespace {

int64_t to_ns(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }

// Observations are taken once a cycle (up to one period after they arrived):
// their apparent transit varies by that much, so the floor's tolerances are
// wider than the servo gateway's (which takes every millisecond).
TransitParams observation_transit(const ControllerServiceConfig& c) {
  TransitParams p;
  p.excess_max_ns = to_ns(c.observation_transit_excess_max_s);
  p.step_min_ns = to_ns(c.observation_transit_step_min_s);
  p.agree_ns = to_ns(c.observation_transit_agree_s);
  return p;
}

ServoPhaseParams servo_phase_params(const ControllerNodeParams& p) {
  ServoPhaseParams s;
  s.target_wait_ns = to_ns(p.service.servo_phase_target_s);
  s.servo_period_ns = to_ns(p.servo_period_s);
  if (s.target_wait_ns >= s.servo_period_ns) s.target_wait_ns = 0;
  return s;
}

}  // namespace

ControllerNodeParams controller_node_params(const GazeConfig& cfg, uint32_t controller_id) {
  ControllerNodeParams p;
  p.controller_id = controller_id;
  p.robot_id = cfg.robot_id;
  p.control_period_s = cfg.control_period_s;
  p.service = cfg.services.controller;
  p.liveliness_lease_s = cfg.services.dds.liveliness_lease_s;
  p.camera_period_s = cfg.camera.period_s;
  p.servo_period_s = cfg.services.servo.period_s;
  p.deadline_margin = cfg.services.dds.deadline_margin;
  return p;
}

ControllerNode::ControllerNode(const HeadModel& model, const GazeControllerParams& controller,
                               const ControllerNodeParams& params, int64_t epoch_mono_ns, LogSink* log)
    : p_(params),
      n_(model.dof()),
      epoch_mono_ns_(epoch_mono_ns),
      log_(log),
      controller_(model, controller),
      obs_transit_params_(observation_transit(params.service)),
      obs_transit_(obs_transit_params_),
      max_transit_ns_(to_ns(params.service.observation_max_transit_s)),
      max_on_camera_ns_(to_ns(params.service.observation_max_capture_to_publish_s)),
      intrusion_exit_after_ns_(to_ns(params.service.intrusion_exit_after_s)),
      js_gate_(model.dof(), params.service.joint_state_max_age_s, params.service.joint_state_carry_max_s),
      servo_phase_(servo_phase_params(params)),
      js_source_(to_ns(params.liveliness_lease_s)),
      obs_source_(to_ns(2.0 * params.camera_period_s)) {
  in_.q_rad = VecJ::Zero(n_);
}

void ControllerNode::begin_cycle(int64_t tick_mono_ns, int64_t wake_mono_ns, int64_t wake_rt_ns, int64_t wake_mono2_ns) {
  tick_mono_ns_ = tick_mono_ns;
  wake_mono_ns_ = wake_mono_ns;
  wake_rt_ns_ = wake_rt_ns;
  cycle_rt_ns_ = wake_rt_ns - (wake_mono_ns - tick_mono_ns);  // the scheduled tick on the realtime clock
  t_s_ = to_s(wake_mono_ns);
  new_obs_ = false;
  if (const int64_t step = clock_watch_.check(wake_mono_ns, wake_rt_ns, wake_mono2_ns); step != 0) {
    obs_transit_.shift(step);
    logf(log_, LogLevel::kWarn,
         "this computer's realtime clock stepped by %+.3f ms: the control loop runs on the monotonic clock; "
         "observation ages and joint-state freshness are unaffected",
         static_cast<double>(step) * 1e-6);
  }
}

void ControllerNode::intruded(const char* what, const char* topic, const SoleSource& src, int64_t mono_ns, int64_t rt_ns) {
  if (!intrusion_what_) {
    intrusion_what_ = what;
    intrusion_mono_ns_ = mono_ns;
    next_health_ns_ = 0;  // say so now
    logf(log_, LogLevel::kError,
         "INTRUSION: a second %s writes %s for this head (robot id %s; writer %llx, the first %llx): its samples are "
         "refused, the head is stopped (zero command), and this controller exits with status 4",
         what, topic, p_.robot_id.c_str(), static_cast<unsigned long long>(src.intruder()), static_cast<unsigned long long>(src.incumbent()));
    intrusion_event_ = GazeEvent{};
    intrusion_event_.t_s = to_s(mono_ns);
    intrusion_event_.type = GazeEventType::kSuspended;
    std::snprintf(intrusion_event_.text.data(), intrusion_event_.text.size(), "INTRUSION: a second %s on %s; head stopped",
                  what, topic);
    intrusion_event_rt_ns_ = rt_ns;
    intrusion_event_pending_ = true;
  } else if (intrusion_log_.allow(mono_ns)) {
    logf(log_, LogLevel::kError, "INTRUSION: %llu samples of the second %s refused so far",
         static_cast<unsigned long long>(src.refused()), what);
  }
}

void ControllerNode::reject_observation(const ObservationSample& s, const char* why) {
  ++obs_rejected_;
  if (obs_log_.allow(s.rx_mono_ns)) {
    logf(log_, LogLevel::kWarn, "observation seq %llu rejected: %s (%llu more rejected in the last second)",
         static_cast<unsigned long long>(s.seq), why, static_cast<unsigned long long>(obs_log_.suppressed()));
  }
}

bool ControllerNode::offer_observation(const ObservationSample& s) {
  if (obs_source_.offer(s.writer, 0, s.rx_mono_ns) == SoleSource::Verdict::kIntruder) {
    ++obs_rejected_;
    intruded("vision source", "gaze/target_observation", obs_source_, s.rx_mono_ns, s.rx_rt_ns);
    return false;
  }
  // Its age at arrival: capture -> publish on the vision computer's own
  // clock, plus the transit as it was before any clock step.
  const int64_t on_camera_ns = s.publish_time_ns - s.capture_time_ns;
  if (s.writer != obs_transit_writer_) {
    obs_transit_ = TransitTracker(obs_transit_params_);
    obs_transit_writer_ = s.writer;
    obs_offset_warned_ = false;
  }
  const int64_t transit_ns = s.rx_rt_ns - s.publish_time_ns;
  const TransitVerdict tv = obs_transit_.observe(transit_ns, s.rx_mono_ns);
  if (tv == TransitVerdict::kStepRebased) {
    ++obs_clock_steps_;
    logf(log_, LogLevel::kWarn,
         "observation stamps moved by %+.3f ms against this computer's clock, sample after sample: a clock step (the "
         "vision computer's or ours); transit floor re-based",
         static_cast<double>(obs_transit_.last_step_ns()) * 1e-6);
  }
  // The network's share: the transit as it was before any clock step, while
  // the two clocks agree (their floor, step-free, within
  // observation_max_transit_s of zero). Clocks that do not agree (a vision
  // computer not synchronised yet, or a controller started after this
  // computer's clock was stepped: no step to see) would make every
  // observation look observation_max_transit_s old, and the status COASTING
  // for good: then the transit above its floor is counted, and it is said once.
  const int64_t base_floor_ns = obs_transit_.floor_ns() - obs_transit_.stepped_ns();
  const bool clocks_agree = base_floor_ns >= -max_transit_ns_ && base_floor_ns <= max_transit_ns_;
  const int64_t net_ns = std::clamp(transit_ns - (clocks_agree ? obs_transit_.stepped_ns() : obs_transit_.floor_ns()),
                                    int64_t{0}, max_transit_ns_);
  if (!clocks_agree && !obs_offset_warned_) {
    obs_offset_warned_ = true;
    ++obs_clock_offsets_;
    logf(log_, LogLevel::kWarn,
         "observation stamps are %+.3f s off this computer's clock (more than observation_max_transit_s): the vision "
         "computer's clock and this one's differ; synchronise them (chrony, PTP). Until then an observation's age "
         "counts only its transit above the fastest seen",
         static_cast<double>(base_floor_ns) * 1e-9);
  }
  Measurement m;
  m.capture_time_s = to_s(s.rx_mono_ns - on_camera_ns - net_ns);
  m.seq = s.seq;
  m.p_m = Eigen::Vector3d(s.position_m[0], s.position_m[1], s.position_m[2]);
  m.target_id = s.target_id;
  m.cov_m2 = covariance_from_upper(s.covariance_m2);
  if (!plausible_covariance(m.cov_m2)) {
    reject_observation(s, "covariance_m2 not finite, negative or not a covariance");
    return false;
  }
  if (s.frame_id != 0) {
    reject_observation(s, "unknown frame_id (expected 0, head base)");
    return false;
  }
  if (on_camera_ns < 0 || on_camera_ns > max_on_camera_ns_) {
    reject_observation(s, "capture -> publish time out of range (controller_service.observation_max_capture_to_publish_s)");
    return false;
  }
  if (tv != TransitVerdict::kOnTime && tv != TransitVerdict::kStepRebased) {
    reject_observation(s, "arrived off its transit floor (late, or a clock step not yet confirmed)");
    return false;
  }
  const MeasurementVerdict v = controller_.add_measurement(m, t_s_);
  if (v != MeasurementVerdict::kFused) {
    reject_observation(s, to_string(v));
    return false;
  }
  if (const uint64_t resets = controller_.counters().jump_resets; resets != jump_resets_seen_) {
    jump_resets_seen_ = resets;
    logf(log_, LogLevel::kWarn,
         "target %u jumped (observation seq %llu far off the prediction): its estimate starts afresh there (%llu jumps so "
         "far; full_controller.jump_reset_nis)",
         m.target_id, static_cast<unsigned long long>(s.seq), static_cast<unsigned long long>(resets));
  }
  ++obs_accepted_;
  new_obs_ = true;
  last_obs_seq_ = s.seq;
  last_obs_capture_ = s.capture_time_ns;
  last_obs_publish_ = s.publish_time_ns;
  last_obs_receive_ = s.rx_rt_ns;
  return true;
}

bool ControllerNode::offer_joint_state(const JointStateSample& s, int64_t arrival_mono_ns, int64_t arrival_rt_ns) {
  if (js_source_.offer(s.writer, 0, wake_mono_ns_) == SoleSource::Verdict::kIntruder) {
    ++js_rejected_;
    intruded("servo gateway", "gaze/joint_state", js_source_, wake_mono_ns_, wake_rt_ns_);
    return false;
  }
  const JointStateVerdict v = js_gate_.offer(s.writer, s.seq, s.n_joints, s.position_rad, s.velocity_radps, s.stamp_rt_ns,
                                             s.sender_clock_steps_ns, arrival_mono_ns, arrival_rt_ns, clock_watch_.total_ns());
  if (v == JointStateVerdict::kAccepted) return true;
  ++js_rejected_;
  if (js_log_.allow(wake_mono_ns_)) {
    logf(log_, LogLevel::kWarn, "joint state seq %llu rejected: %s (%u joints, expected %d; %llu more rejected in the last second)",
         static_cast<unsigned long long>(s.seq), to_string(v), s.n_joints, n_,
         static_cast<unsigned long long>(js_log_.suppressed()));
  }
  return false;
}

bool ControllerNode::offer_base_motion(const BaseMotionSample& s) {
  // Its sampling instant on the core's clock: its arrival minus its age
  // (realtime stamps, clocks synchronised).
  BaseMotion bm;
  bm.t_s = to_s(s.rx_mono_ns) - static_cast<double>(s.rx_rt_ns - s.stamp_rt_ns) * 1e-9;
  bm.seq = s.seq;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) bm.R_wb(r, c) = s.orientation_wb[static_cast<size_t>(3 * r + c)];
    bm.p_wb_m[r] = s.position_m[static_cast<size_t>(r)];
    bm.omega_w_radps[r] = s.angular_velocity_w_radps[static_cast<size_t>(r)];
    bm.v_w_mps[r] = s.linear_velocity_w_mps[static_cast<size_t>(r)];
  }
  const BaseMotionVerdict v = controller_.add_base_motion(bm, to_s(s.rx_mono_ns));
  if (v == BaseMotionVerdict::kAccepted || v == BaseMotionVerdict::kDisabled) return true;
  if (bm_log_.allow(s.rx_mono_ns)) {
    logf(log_, LogLevel::kWarn, "base-motion sample seq %llu rejected: %s (%llu rejected in all; %llu more in the last second)",
         static_cast<unsigned long long>(s.seq), to_string(v),
         static_cast<unsigned long long>(controller_.base_motion_counters().rejected()),
         static_cast<unsigned long long>(bm_log_.suppressed()));
  }
  return false;
}

bool ControllerNode::offer_goal(const GazeGoal& g) {
  const GoalRejectReason r = controller_.submit_goal(g, t_s_);
  if (r != GoalRejectReason::kNone) {
    if (goal_log_.allow(wake_mono_ns_)) {
      logf(log_, LogLevel::kWarn, "goal %llu of client %u rejected: %s (%llu more rejected in the last second)",
           static_cast<unsigned long long>(g.goal_seq), g.client_id, to_string(r),
           static_cast<unsigned long long>(goal_log_.suppressed()));
    }
    return false;
  }
  if (goal_accept_log_.allow(wake_mono_ns_)) {
    logf(log_, LogLevel::kInfo, "goal %llu of client %u accepted: %s (%llu more accepted in the last second)",
         static_cast<unsigned long long>(g.goal_seq), g.client_id, to_string(g.mode),
         static_cast<unsigned long long>(goal_accept_log_.suppressed()));
  }
  return true;
}

const CycleReport& ControllerNode::step() {
  const bool have_js = js_gate_.have();
  // The network's delay above its fastest, both ways (LoopDelayMeter).
  if (have_js) loop_delay_.observe(2e-9 * static_cast<double>(js_gate_.excess_ns()), static_cast<double>(wake_mono_ns_) * 1e-9);
  const bool js_fresh = js_gate_.fresh(wake_mono_ns_, js_alive_);
  in_.t_s = t_s_;
  in_.joint_state_valid = js_fresh && !intrusion_what_;  // an intrusion: no motion at all
  in_.loop_delay_s = loop_delay_.delay_s();              // full_controller.kp_delay_margin_rad
  // The joint state is up to one joint-state period old (5 ms): carried to
  // this instant with its measured velocity, so that the control law sees
  // where the head is now, as in-process.
  if (have_js) js_gate_.position_at(wake_mono_ns_, in_.q_rad);
  out_ = &controller_.step(in_);

  ++cycle_;
  CommandReport& cmd = report_.command;
  cmd = CommandReport{};
  cmd.seq = cycle_;
  cmd.controller_id = p_.controller_id;
  cmd.n_joints = static_cast<uint32_t>(n_);
  for (int i = 0; i < n_; ++i) cmd.velocity_radps[static_cast<size_t>(i)] = out_->qd_cmd_radps[i];
  cmd.observation_seq = last_obs_seq_;
  cmd.observation_capture_time_ns = last_obs_capture_;
  cmd.status = static_cast<uint32_t>(out_->status);
  return report_;
}

const CommandReport& ControllerNode::stamp_command(int64_t mono0_ns, int64_t rt_ns, int64_t mono1_ns) {
  // The stamp is itself a reading of the clock watch, so that a step between
  // the cycle's start and this instant is in clock_steps_ns.
  report_.command.stamp_rt_ns = rt_ns;
  if (const int64_t step = clock_watch_.check(mono0_ns, rt_ns, mono1_ns); step != 0) {
    obs_transit_.shift(step);
    logf(log_, LogLevel::kWarn, "this computer's realtime clock stepped by %+.3f ms (seen at the command's stamp)",
         static_cast<double>(step) * 1e-6);
  }
  report_.command.clock_steps_ns = clock_watch_.total_ns();
  return report_.command;
}

void ControllerNode::offer_servo_apply(const ServoApplySample& a) {
  // Phase to the servo tick: this controller's applied commands' waits (the
  // servo's next regular tick minus their arrival, both on its clock; also
  // for a command it applied on arrival, between ticks). 0 OK, 1 CLAMPED.
  if (a.controller_id != p_.controller_id || a.result > 1 || a.receive_time_ns == 0) return;
  servo_phase_.observe(a.tick_wait_ns > 0 ? a.tick_wait_ns : a.apply_time_ns - a.receive_time_ns);
}

int64_t ControllerNode::phase_shift_ns() {
  const int64_t shift = servo_phase_.step();
  if (shift == 0 && servo_phase_.enabled() && !phase_logged_ && servo_phase_.settled()) {
    // Once, when a decision first finds the wait at the target (its fresh median).
    logf(log_, LogLevel::kInfo, "servo phase: commands wait %.2f ms (median) for the servo tick after shifting this cycle by %+.2f ms",
         static_cast<double>(servo_phase_.last_median_ns()) * 1e-6, static_cast<double>(servo_phase_.total_shift_ns()) * 1e-6);
    phase_logged_ = true;
  }
  return shift;
}

void ControllerNode::fill_status(int64_t compute_end_rt_ns) {
  const CycleOutput& out = *out_;
  const bool have_js = js_gate_.have();
  StatusReport& st = report_.status;
  st = StatusReport{};
  st.cycle_time_ns = cycle_rt_ns_;
  st.wake_time_ns = wake_rt_ns_;
  st.command_publish_time_ns = report_.command.stamp_rt_ns;
  st.cycle = cycle_;
  st.controller_id = p_.controller_id;
  st.status = static_cast<uint32_t>(out.status);
  st.status_text = intrusion_what_ ? "INTRUSION" : to_string(out.status);
  st.compute_time_us = static_cast<double>(compute_end_rt_ns - wake_rt_ns_) * 1e-3;
  st.observation_is_new = new_obs_;
  st.observation_seq = last_obs_seq_;
  st.observation_capture_time_ns = last_obs_capture_;
  st.observation_publish_time_ns = last_obs_publish_;
  st.observation_receive_time_ns = last_obs_receive_;
  st.observation_age_s = out.observation_age_s;
  for (size_t a = 0; a < 3; ++a) {
    st.estimate_m[a] = out.estimate_m[static_cast<Eigen::Index>(a)];
    st.prediction_m[a] = out.prediction_m[static_cast<Eigen::Index>(a)];
    st.fixation_point_m[a] = out.fixation_point_m[static_cast<Eigen::Index>(a)];
  }
  for (size_t a = 0; a < 2; ++a) {
    const auto i = static_cast<Eigen::Index>(a);
    st.theta_rad[a] = out.control.theta_rad[i];
    st.theta_f_rad[a] = out.control.theta_f_rad[i];
    st.dtheta_rad[a] = out.control.dtheta_rad[i];
    st.kp_per_s[a] = out.control.kp[i];
    st.kff[a] = out.control.kff[i];
  }
  st.k0 = out.ik.k0;
  st.h0 = out.ik.h0;
  st.n_joints = static_cast<uint32_t>(n_);
  for (int i = 0; i < n_; ++i) {
    const auto k = static_cast<size_t>(i);
    st.w[k] = i < out.ik.w.size() ? out.ik.w[i] : 1.0;
    st.q_rad[k] = have_js ? js_gate_.q_rad()[i] : 0.0;  // as measured, at joint_state_stamp_ns
    st.qd_cmd_radps[k] = out.qd_cmd_radps[i];
  }
  st.joint_state_stamp_ns = have_js ? js_gate_.stamp_rt_ns() : 0;
  st.observations_accepted = obs_accepted_;
  st.observations_rejected = obs_rejected_;
  st.joint_states_rejected = js_rejected_;
  st.goal_client_id = out.goal_client_id;
  st.goal_seq = out.goal_seq;
  st.goal_mode = static_cast<uint32_t>(out.goal_mode);
  st.goal_state = static_cast<uint32_t>(out.goal_state);
  st.tracked_target_id = out.tracked_target_id;
  st.saccade_active = out.saccade_active;
  st.goal_error_rad = out.goal_error_rad;
  st.goals_accepted = controller_.goals_accepted();
  st.goals_rejected = controller_.goals_rejected();
  st.egomotion_state = static_cast<uint32_t>(out.egomotion);
  st.base_motion_age_s = std::isfinite(out.base_motion_age_s) ? out.base_motion_age_s : -1.0;
  st.base_motion_accepted = controller_.base_motion_counters().accepted();
  st.base_motion_rejected = controller_.base_motion_counters().rejected();
}

void ControllerNode::log_changes() {
  const CycleOutput& out = *out_;
  if (out.egomotion != last_ego_) {
    if (out.egomotion == EgomotionState::kStale) {
      logf(log_, LogLevel::kWarn,
           "egomotion %s -> STALE: no base-motion sample accepted for %.0f ms (egomotion.max_age_s %.0f ms): falling back "
           "to no compensation (base held where last seen; %llu fallbacks)",
           to_string(last_ego_), out.base_motion_age_s * 1e3, controller_.params().egomotion.max_age_s * 1e3,
           static_cast<unsigned long long>(controller_.egomotion_fallbacks()));
    } else {
      logf(log_, LogLevel::kInfo, "egomotion %s -> %s%s", to_string(last_ego_), to_string(out.egomotion),
           out.egomotion == EgomotionState::kCompensating
               ? ": base motion fresh, the target tracked in the world frame, the base fed forward"
               : "");
    }
    last_ego_ = out.egomotion;
  }
  if (out.status != last_status_) {
    logf(log_, LogLevel::kInfo, "status %s -> %s: %s", to_string(last_status_), to_string(out.status), describe(out.status));
    last_status_ = out.status;
  }
}

void ControllerNode::fill_health(uint64_t skipped_ticks) {
  char* state = report_.health_text;
  const size_t size = sizeof report_.health_text;
  if (intrusion_what_) {
    std::snprintf(state, size, "INTRUSION second %s, refused %llu", intrusion_what_,
                  static_cast<unsigned long long>(intrusion_refused()));
    return;
  }
  // First after the status (the text is cut at 63 characters): the vision
  // computer's clock is off this one's (offer_observation).
  const int used = std::snprintf(state, size, "%s%s cycle %llu skipped %llu steps %llu loop %.0fms kp %.0f",
                                 to_string(out_->status), obs_offset_warned_ ? " vision-clock-off" : "",
                                 static_cast<unsigned long long>(cycle_),
                                 static_cast<unsigned long long>(skipped_ticks), static_cast<unsigned long long>(clock_steps()),
                                 loop_delay_.delay_s() * 1e3, controller_.kp_cap());
  // The egomotion state once base motion was ever seen (OFF before: as before).
  const BaseMotionCounters& bc = controller_.base_motion_counters();
  if (bc.accepted() + bc.rejected() > 0 && used > 0 && static_cast<size_t>(used) < size) {
    std::snprintf(state + used, size - static_cast<size_t>(used), " ego %s", to_string(out_->egomotion));
  }
}

const CycleReport& ControllerNode::finish_cycle(int64_t compute_end_rt_ns, uint64_t skipped_ticks) {
  fill_status(compute_end_rt_ns);
  log_changes();
  report_.health_due = wake_mono_ns_ >= next_health_ns_;
  if (report_.health_due) {
    fill_health(skipped_ticks);
    next_health_ns_ = wake_mono_ns_ + 1000000000LL;
  }
  // Stopped for an intrusion: leave once the zero commands and the word are out.
  report_.exit_requested = intrusion_what_ && wake_mono_ns_ - intrusion_mono_ns_ > intrusion_exit_after_ns_;
  report_.exit_code = intrusion_what_ ? 4 : 0;
  return report_;
}

bool ControllerNode::pop_intrusion_event(GazeEvent& e, int64_t& stamp_rt_ns) {
  if (!intrusion_event_pending_) return false;
  intrusion_event_pending_ = false;
  e = intrusion_event_;
  stamp_rt_ns = intrusion_event_rt_ns_;
  return true;
}

bool ControllerNode::pop_event(GazeEvent& e, int64_t& stamp_rt_ns) {
  if (pop_intrusion_event(e, stamp_rt_ns)) return true;
  if (!out_ || !controller_.events().pop(e)) return false;
  // On the wire in realtime: this instant minus how long ago it happened.
  stamp_rt_ns = wake_rt_ns_ - static_cast<int64_t>((t_s_ - e.t_s) * 1e9);
  if (e.type != GazeEventType::kGoalAccepted && e.type != GazeEventType::kGoalRejected && event_log_.allow(wake_mono_ns_)) {
    logf(log_, LogLevel::kInfo, "event %s (goal %llu of client %u): %s (%llu more events in the last second)", to_string(e.type),
         static_cast<unsigned long long>(e.goal_seq), e.client_id, e.text.data(),
         static_cast<unsigned long long>(event_log_.suppressed()));
  }
  return true;
}

const CommandReport& ControllerNode::final_command(int64_t rt_ns) {
  CommandReport& cmd = report_.command;
  cmd = CommandReport{};
  cmd.seq = ++cycle_;
  cmd.controller_id = p_.controller_id;
  cmd.n_joints = static_cast<uint32_t>(n_);
  cmd.status = static_cast<uint32_t>(GazeStatus::kTargetLost);
  cmd.stamp_rt_ns = rt_ns;
  cmd.clock_steps_ns = clock_watch_.total_ns();
  return cmd;
}

void ControllerNode::log_summary(uint64_t skipped_ticks) const {
  logf(log_, LogLevel::kInfo,
       "stopped after %llu cycles (%llu skipped ticks); observations fused %llu, rejected %llu; joint states rejected %llu",
       static_cast<unsigned long long>(cycle_ > 0 ? cycle_ - 1 : 0), static_cast<unsigned long long>(skipped_ticks),
       static_cast<unsigned long long>(obs_accepted_), static_cast<unsigned long long>(obs_rejected_),
       static_cast<unsigned long long>(js_rejected_));
  const BaseMotionCounters& bc = controller_.base_motion_counters();
  auto n = [&bc](BaseMotionVerdict v) { return static_cast<unsigned long long>(bc.count(v)); };
  logf(log_, LogLevel::kInfo,
       "base motion: accepted %llu, ignored (compensation off) %llu, rejected %llu (not finite %llu, not a rotation %llu, "
       "rate %llu, speed %llu, stamp back %llu, duplicate %llu, future %llu); egomotion fallbacks %llu, last state %s",
       static_cast<unsigned long long>(bc.accepted()), n(BaseMotionVerdict::kDisabled),
       static_cast<unsigned long long>(bc.rejected()), n(BaseMotionVerdict::kNotFinite), n(BaseMotionVerdict::kNotOrthonormal),
       n(BaseMotionVerdict::kRateTooHigh), n(BaseMotionVerdict::kSpeedTooHigh), n(BaseMotionVerdict::kStampBack),
       n(BaseMotionVerdict::kDuplicate), n(BaseMotionVerdict::kFuture),
       static_cast<unsigned long long>(controller_.egomotion_fallbacks()), to_string(last_ego_));
  if (intrusion_what_) {
    logf(log_, LogLevel::kError, "exiting with status 4: INTRUSION (a second %s for robot id %s; %llu samples refused)", intrusion_what_,
         p_.robot_id.c_str(),
         static_cast<unsigned long long>(intrusion_refused()));
  }
}

}  // namespace gaze
