#include "monitor.hpp"

#include "gaze/dds/service.hpp"
#include "gaze/dds/convert.hpp"
#include "gaze/dds/net_security.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/run_metrics.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <string_view>

namespace gaze::monitor {
namespace {

// The monitor records every joint state (200 Hz): the system's keep-last-1
// would let the next sample replace one the loop has not taken yet (a loop
// late by more than 5 ms: a commit, a loaded machine), losing it without a
// trace. 64 samples hold 320 ms. (Found by scripts/chaos.sh's independent
// observer: 1 % of the joint states missing from the recording.)
dds::QosSpec recorder_joint_state_qos(const dds::SystemQos& q) {
  dds::QosSpec s = q.joint_state;
  s.history_depth = 64;
  return s;
}

constexpr double kDeg = 180.0 / std::numbers::pi;
constexpr int64_t kMs = 1'000'000;

int domain_of(const GazeConfig& c) {
  if (const char* env = std::getenv("GAZE_DDS_DOMAIN"); env && *env) return std::atoi(env);
  return c.services.dds.domain_id;
}

template <class... Ts>
bool all_finite(const Ts&... xs) {
  return (std::isfinite(xs) && ...);
}
template <size_t N>
bool finite_array(const double (&a)[N], size_t n = N) {
  for (size_t i = 0; i < n && i < N; ++i) {
    if (!std::isfinite(a[i])) return false;
  }
  return true;
}

// The reason a status cannot be recorded, or nullptr.
const char* invalid_status(const gaze_msgs_ControllerStatus& s, int dof) {
  if (s.n_joints > gaze_msgs_MAX_JOINTS) return "n_joints above MAX_JOINTS";
  if (static_cast<int>(s.n_joints) != dof) return "n_joints differs from the head model";
  if (!finite_array(s.q_rad, s.n_joints) || !finite_array(s.qd_cmd_rad_s, s.n_joints) || !finite_array(s.w, s.n_joints)) {
    return "non-finite joint values";
  }
  if (!finite_array(s.estimate_m) || !finite_array(s.prediction_m) || !finite_array(s.theta_rad) ||
      !finite_array(s.theta_f_rad) || !finite_array(s.dtheta_rad) || !finite_array(s.kp_per_s) || !finite_array(s.kff) ||
      !all_finite(s.k0, s.h0, s.compute_time_us, s.observation_age_s)) {
    return "non-finite values";
  }
  return nullptr;
}

std::string counter_key(const char* service, uint32_t instance, const char* topic) {
  std::string k(service);
  k += '\0';
  k += std::to_string(instance);
  k += '\0';
  k += topic;
  return k;
}

// The end of the run: the vision gateway's last health, published as its
// source stops (state "..., stopped" or "stopped before start", gateway.cpp).
bool is_run_end(const std::string& service, const gaze_msgs_ServiceHealth& h) {
  if (service != "vision_gateway") return false;
  const std::string_view state = dds::without_security_notice({h.state, strnlen(h.state, sizeof h.state)});
  return state.ends_with("stopped") || state.starts_with("stopped");
}

const char* status_name(uint32_t code) {
  return code < static_cast<uint32_t>(kGazeStatusCount) ? to_string(static_cast<GazeStatus>(code)) : "UNKNOWN";
}

// What the web view plots of an owner's cycle.
ViewCycle view_cycle(const gaze_msgs_ControllerStatus& st, const CycleLatencies& l, double error_deg,
                     double target0_error_deg) {
  ViewCycle v;
  v.time_ns = st.cycle_time_ns;
  v.cycle = st.cycle;
  v.controller_id = st.controller_id;
  v.status = st.status;
  v.observation_is_new = st.observation_is_new;
  v.pointing_error_deg = error_deg;
  v.target0_error_deg = target0_error_deg;
  v.goal_client_id = st.goal_client_id;
  v.goal_seq = st.goal_seq;
  v.goal_mode = static_cast<uint32_t>(st.goal_mode);
  v.goal_state = static_cast<uint32_t>(st.goal_state);
  v.goal_error_deg = st.goal_error_rad * kDeg;
  for (int k = 0; k < 2; ++k) {
    v.theta_deg[k] = st.theta_rad[k] * kDeg;
    v.theta_f_deg[k] = st.theta_f_rad[k] * kDeg;
  }
  v.n_joints = std::min<uint32_t>(st.n_joints, gaze_msgs_MAX_JOINTS);
  for (uint32_t i = 0; i < v.n_joints; ++i) v.q_deg[i] = st.q_rad[i] * kDeg;
  v.latency_ms[0] = l.capture_to_publish_ms;
  v.latency_ms[1] = l.publish_to_receive_ms;
  v.latency_ms[2] = l.receive_to_command_ms;
  v.latency_ms[3] = l.command_to_servo_receive_ms;
  v.latency_ms[4] = l.command_to_servo_ms - l.command_to_servo_receive_ms;
  return v;
}

}  // namespace

Monitor::Monitor(const GazeConfig& config, const MonitorOptions& options, Recorder& recorder, Metrics& metrics)
    : config_(config),
      options_(options),
      recorder_(recorder),
      metrics_(metrics),
      domain_(domain_of(config)),
      participant_("gaze_monitor", config.services.dds.domain_id, config.robot_id),
      qos_(dds::system_qos(config)),
      status_reader_(participant_, dds::topic::kStatus, qos_.status),
      apply_reader_(participant_, dds::topic::kServoApply, qos_.servo_apply),
      truth_reader_(participant_, dds::topic::kTruth, qos_.truth),
      observation_reader_(participant_, dds::topic::kObservation, qos_.observation),
      joint_state_reader_(participant_, dds::topic::kJointState, recorder_joint_state_qos(qos_)),
      command_reader_(participant_, dds::topic::kJointCommand, qos_.command),
      health_reader_(participant_, dds::topic::kHealth, qos_.health),
      base_motion_reader_(participant_, dds::topic::kBaseMotion, qos_.base_motion),
      goal_reader_(participant_, dds::topic::kGoal, qos_.goal),
      event_reader_(participant_, dds::topic::kEvent, qos_.event),
      shutdown_(participant_) {
  waitset_ = dds::check(dds_create_waitset(participant_.id()), "dds_create_waitset");
  for (dds_entity_t cond : {status_reader_.read_condition(), apply_reader_.read_condition(), truth_reader_.read_condition(),
                            observation_reader_.read_condition(), joint_state_reader_.read_condition(),
                            command_reader_.read_condition(), health_reader_.read_condition(),
                            base_motion_reader_.read_condition(), goal_reader_.read_condition(),
                            event_reader_.read_condition(), shutdown_.guard()}) {
    dds::check(dds_waitset_attach(waitset_, cond, cond), "dds_waitset_attach");
  }
}

Monitor::~Monitor() {
  if (waitset_ > 0) dds_delete(waitset_);
}

std::string Monitor::run() {
  const int64_t start_mono = service::monotonic_ns();
  const auto duration_ns = static_cast<int64_t>(options_.duration_s * 1e9);
  last_status_line_mono_ns_ = start_mono;
  last_self_health_mono_ns_ = start_mono;
  std::string reason = "signal";
  while (!shutdown_.requested()) {
    dds_attach_t triggered[8];
    const dds_return_t n = dds_waitset_wait(waitset_, triggered, 8, DDS_MSECS(20));
    if (n < 0) spdlog::error("dds_waitset_wait: {}", dds_strretcode(n));
    drain();
    const int64_t now_mono = service::monotonic_ns();
    finalize_ready(now_mono, false);
    pending_.expire_orphans(now_mono, 1000 * kMs);
    if (now_mono - last_self_health_mono_ns_ >= static_cast<int64_t>(options_.self_health_period_s * 1e9)) {
      last_self_health_mono_ns_ = now_mono;
      self_health(dds::now_ns());
    }
    recorder_.maybe_commit(now_mono);
    if (options_.on_iteration) options_.on_iteration(now_mono);
    if (now_mono - last_status_line_mono_ns_ >= static_cast<int64_t>(config_.services.monitor.status_period_s * 1e9)) {
      last_status_line_mono_ns_ = now_mono;
      print_status(now_mono);
    }
    if (duration_ns > 0 && now_mono - start_mono >= duration_ns) {
      reason = "duration";
      break;
    }
    if (options_.stop_after_run_end_s >= 0.0 && run_end_mono_ns_ != 0 &&
        now_mono - run_end_mono_ns_ >= static_cast<int64_t>(options_.stop_after_run_end_s * 1e9)) {
      reason = "run end";
      break;
    }
  }
  // What is still in the readers, then every pending cycle (without its apply: incomplete).
  drain();
  finalize_ready(service::monotonic_ns(), true);
  self_health(dds::now_ns());
  recorder_.commit();
  spdlog::info("stopped ({}): {} cycles recorded, {} incomplete, {} samples rejected", reason, cycles_, cycles_incomplete_,
               rejected_);
  return reason;
}

void Monitor::drain() {
  const int64_t now_ns = dds::now_ns();
  const int64_t now_mono = service::monotonic_ns();
  int n = 0;
  // Health and the streams the join needs first, statuses before applies.
  while ((n = health_reader_.take(health_buf_.data(), infos_.data(), static_cast<int>(health_buf_.size()))) > 0) {
    for (int i = 0; i < n; ++i) on_health(health_buf_[static_cast<size_t>(i)], now_ns);
  }
  while ((n = truth_reader_.take(truth_buf_.data(), infos_.data(), kBatch)) > 0) {
    for (int i = 0; i < n; ++i) on_truth(truth_buf_[static_cast<size_t>(i)], now_mono);
  }
  while ((n = joint_state_reader_.take(joint_state_buf_.data(), infos_.data(), kBatch)) > 0) {
    for (int i = 0; i < n; ++i) on_joint_state(joint_state_buf_[static_cast<size_t>(i)]);
  }
  while ((n = observation_reader_.take(observation_buf_.data(), infos_.data(), kBatch)) > 0) {
    for (int i = 0; i < n; ++i) on_observation(observation_buf_[static_cast<size_t>(i)], now_ns);
  }
  while ((n = base_motion_reader_.take(base_motion_buf_.data(), infos_.data(), kBatch)) > 0) {
    for (int i = 0; i < n; ++i) on_base_motion(base_motion_buf_[static_cast<size_t>(i)], now_ns);
  }
  // Goals before the statuses that name them; events whenever.
  while ((n = goal_reader_.take(goal_buf_.data(), infos_.data(), static_cast<int>(goal_buf_.size()))) > 0) {
    for (int i = 0; i < n; ++i) on_goal(goal_buf_[static_cast<size_t>(i)], now_ns);
  }
  while ((n = event_reader_.take(event_buf_.data(), infos_.data(), kBatch)) > 0) {
    for (int i = 0; i < n; ++i) on_event(event_buf_[static_cast<size_t>(i)], now_ns);
  }
  // Commands: only for the reader's counters (deadline, liveliness of the controllers).
  while (command_reader_.take(command_buf_.data(), infos_.data(), kBatch) == kBatch) {
  }
  while ((n = status_reader_.take(status_buf_.data(), infos_.data(), kBatch)) > 0) {
    for (int i = 0; i < n; ++i) on_status(status_buf_[static_cast<size_t>(i)], now_ns, now_mono);
  }
  while ((n = apply_reader_.take(apply_buf_.data(), infos_.data(), kBatch)) > 0) {
    for (int i = 0; i < n; ++i) on_apply(apply_buf_[static_cast<size_t>(i)], now_ns, now_mono);
  }
}

void Monitor::reject(dds::EntityCounters& c, const char* why) {
  c.rejected.fetch_add(1, std::memory_order_relaxed);
  ++rejected_;
  // One log line per second per topic.
  const size_t slot = std::hash<std::string>{}(c.topic) % last_reject_log_mono_ns_.size();
  const int64_t now = service::monotonic_ns();
  if (now - last_reject_log_mono_ns_[slot] >= 1000 * kMs) {
    last_reject_log_mono_ns_[slot] = now;
    spdlog::warn("{}: sample rejected ({}); {} rejected on this topic so far", c.topic, why, c.rejected.load());
  }
}

void Monitor::on_status(const gaze_msgs_ControllerStatus& st, int64_t now_ns, int64_t now_mono) {
  if (const char* why = invalid_status(st, config_.head->dof())) {
    reject(status_reader_.counters(), why);
    return;
  }
  if (first_controller_id_ == 0) first_controller_id_ = st.controller_id;
  // Alive controllers: a status within the last 0.25 s.
  AliveController* slot = nullptr;
  for (AliveController& a : alive_) {
    if (a.id == st.controller_id) {
      slot = &a;
      break;
    }
    if (!slot && (a.id == 0 || now_mono - a.last_mono_ns > 250 * kMs)) slot = &a;
  }
  if (slot) {
    slot->id = st.controller_id;
    slot->last_mono_ns = now_mono;
  }
  PendingCycle* c = pending_.add(st, now_mono, now_ns);
  if (!c) {
    // Every slot waits for an apply: the oldest is written now (incomplete).
    PendingCycle* old = pending_.oldest();
    if (old) finalize(*old);
    c = pending_.add(st, now_mono, now_ns);
  }
  (void)c;
}

void Monitor::on_apply(const gaze_msgs_ServoApply& ap, int64_t now_ns, int64_t now_mono) {
  if (static_cast<uint32_t>(ap.result) > static_cast<uint32_t>(gaze_msgs_APPLY_REFUSED_INVALID)) {
    reject(apply_reader_.counters(), "unknown apply result");
    return;
  }
  recorder_.servo_apply(ap, now_ns);
  if (ap.result == gaze_msgs_APPLY_OK || ap.result == gaze_msgs_APPLY_CLAMPED) owner_id_ = ap.controller_id;
  pending_.attach(ap, now_mono);
}

void Monitor::on_truth(const gaze_msgs_TargetTruth& t, int64_t now_mono) {
  // Each target's truth apart: target 0 (the default goal's) is recorded and
  // gives the run's time; the others judge a TRACK_TARGET goal of theirs.
  if (t.target_id >= kTruthTargets) return;
  if (!all_finite(t.trajectory_time_s) || !finite_array(t.position_m)) {
    reject(truth_reader_.counters(), "non-finite values");
    return;
  }
  TruthBuffer::Sample s;
  s.stamp_ns = t.stamp_ns;
  s.trajectory_time_s = t.trajectory_time_s;
  s.position_m = Eigen::Vector3d(t.position_m[0], t.position_m[1], t.position_m[2]);
  truth_[t.target_id].add(s);
  if (t.target_id != 0) return;
  recorder_.truth(t);
  truth_last_mono_ns_ = now_mono;
  if (std::isnan(truth_first_s_)) truth_first_s_ = t.trajectory_time_s;
  truth_last_s_ = t.trajectory_time_s;
}

void Monitor::on_observation(const gaze_msgs_TargetObservation& o, int64_t now_ns) {
  if (!finite_array(o.position_m)) {
    reject(observation_reader_.counters(), "non-finite position");
    return;
  }
  recorder_.observation(o, now_ns);
}

void Monitor::on_joint_state(const gaze_msgs_JointState& js) {
  if (js.n_joints > gaze_msgs_MAX_JOINTS || !finite_array(js.position_rad, js.n_joints) ||
      !finite_array(js.velocity_rad_s, js.n_joints)) {
    reject(joint_state_reader_.counters(), js.n_joints > gaze_msgs_MAX_JOINTS ? "n_joints above MAX_JOINTS" : "non-finite values");
    return;
  }
  recorder_.joint_state(js);
  joint_states_.add(js);
  if (js.applied_controller_id != 0) owner_id_ = js.applied_controller_id;
}

void Monitor::on_base_motion(const gaze_msgs_BaseMotion& b, int64_t now_ns) {
  if (!finite_array(b.orientation_wb) || !finite_array(b.position_m) || !finite_array(b.angular_velocity_w_rad_s) ||
      !finite_array(b.linear_velocity_w_m_s) || !all_finite(b.trajectory_time_s)) {
    reject(base_motion_reader_.counters(), "non-finite values");
    return;
  }
  recorder_.base_motion(b, now_ns);
}

void Monitor::on_health(const gaze_msgs_ServiceHealth& h, int64_t now_ns) {
  if (h.n_topics > gaze_msgs_MAX_HEALTH_TOPICS) {
    reject(health_reader_.counters(), "n_topics above MAX_HEALTH_TOPICS");
    return;
  }
  recorder_.health(++snapshot_id_, h, now_ns);
  if (options_.view) options_.view->health(h, now_ns, service::monotonic_ns());
  const std::string service(h.service, strnlen(h.service, sizeof h.service));
  const bool in_run = run_end_ns_ == 0 || h.stamp_ns <= run_end_ns_;
  // Only for a run with an end (--stop-at-run-end, the launcher): a monitor
  // that runs all day counts a stopped camera's consequences, they are real.
  if (options_.stop_after_run_end_s >= 0.0 && run_end_ns_ == 0 && is_run_end(service, h)) {
    run_end_ns_ = h.stamp_ns;
    run_end_mono_ns_ = service::monotonic_ns();
    recorder_.meta("run_end_ns", std::to_string(run_end_ns_));
    spdlog::info("end of the run: {} stopped ({}); what follows is the shutdown, not counted", service,
                 std::string(h.state, strnlen(h.state, sizeof h.state)));
  }
  for (uint32_t i = 0; i < h.n_topics; ++i) {
    const gaze_msgs_TopicHealth& t = h.topics[i];
    const std::string topic(t.topic, strnlen(t.topic, sizeof t.topic));
    const std::string key = counter_key(service.c_str(), h.instance_id, topic.c_str());
    auto it = counters_.find(key);
    const bool first = it == counters_.end();
    if (first) {
      it = counters_.emplace(key, TopicCounters{}).first;
      metrics_.endpoint_seen(service, topic);  // its counters exported at 0 from now on
    }
    if (in_run) {
      run_counters_[key] = TopicCounters{t.deadline_missed, t.liveliness_lost, t.sample_lost, t.incompatible_qos,
                                         t.rejected};
    }
    TopicCounters& old = it->second;
    const std::pair<const char*, std::pair<uint64_t*, uint64_t>> fields[] = {
        {"deadline_missed", {&old.deadline_missed, t.deadline_missed}},
        {"liveliness_lost", {&old.liveliness_lost, t.liveliness_lost}},
        {"sample_lost", {&old.sample_lost, t.sample_lost}},
        {"incompatible_qos", {&old.incompatible_qos, t.incompatible_qos}},
        {"rejected", {&old.rejected, t.rejected}},
    };
    for (const auto& [name, values] : fields) {
      uint64_t& before = *values.first;
      const uint64_t now_value = values.second;
      if (now_value == before) continue;  // (a first sighting at zero is no event either)
      recorder_.qos_event(h.stamp_ns, service.c_str(), h.instance_id, topic.c_str(), name,
                          first ? -1 : static_cast<int64_t>(before), static_cast<int64_t>(now_value));
      if (options_.view) {
        options_.view->qos_event(h.stamp_ns, service, h.instance_id, topic, name,
                                 first ? -1 : static_cast<int64_t>(before), static_cast<int64_t>(now_value));
      }
      // A counter that went down: the service restarted and counts from zero again.
      if (in_run) metrics_.counter_increase(service, topic, name, now_value >= before ? now_value - before : now_value);
      // The monitor's own readers are logged by the DDS layer already (and an
      // idle system misses the status deadline every period).
      const auto level = service == "gaze_monitor" ? spdlog::level::debug : spdlog::level::info;
      spdlog::log(level, "QoS event: {} {} {}: {} -> {}", service, topic, name,
                  first ? std::string("(first seen)") : std::to_string(before), now_value);
      before = now_value;
    }
  }
}

void Monitor::self_health(int64_t now_ns) {
  gaze_msgs_ServiceHealth h;
  char state[64];
  if (recorder_.paused()) {
    std::snprintf(state, sizeof state, "recording PAUSED (write failed), dropped %llu",
                  static_cast<unsigned long long>(recorder_.samples_dropped()));
  } else if (recorder_.low_space()) {
    std::snprintf(state, sizeof state, "recording, disk LOW (%.1f MB free)",
                  static_cast<double>(recorder_.free_bytes()) * 1e-6);
  } else {
    std::snprintf(state, sizeof state, "recording%s", recorder_.samples_dropped() > 0 ? " (resumed)" : "");
  }
  metrics_.recording(recorder_.paused(), recorder_.samples_dropped(), recorder_.free_bytes(),
                     recorder_.low_space());
  dds::fill_health(h, "gaze_monitor", 0, state,
                   {&status_reader_.counters(), &apply_reader_.counters(), &truth_reader_.counters(),
                    &observation_reader_.counters(), &joint_state_reader_.counters(), &command_reader_.counters(),
                    &health_reader_.counters(), &base_motion_reader_.counters()});
  h.stamp_ns = now_ns;
  on_health(h, now_ns);
}

void Monitor::on_goal(const gaze_msgs_GazeGoal& g, int64_t now_ns) {
  if (!finite_array(g.point_m) || !finite_array(g.angles_rad)) {
    // The controller refuses it (not finite): it never is the goal in force.
    reject(goal_reader_.counters(), "non-finite values");
    return;
  }
  recorder_.goal(g, now_ns);
  SeenGoal& slot = goals_[goals_next_++ % goals_.size()];
  slot.client_id = g.client_id;
  slot.goal_seq = g.goal_seq;
  slot.goal = dds::goal_from_idl(g);
}

void Monitor::on_event(const gaze_msgs_GazeEvent& e, int64_t now_ns) {
  recorder_.gaze_event(e, now_ns);
  if (options_.view) options_.view->gaze_event(e);
}

GazeGoal Monitor::goal_in_force(const gaze_msgs_ControllerStatus& st) const {
  if (st.goal_client_id != 0) {
    for (const SeenGoal& s : goals_) {
      if (s.client_id == st.goal_client_id && s.goal_seq == st.goal_seq) return s.goal;
    }
  }
  // The default goal (track target 0), or a goal whose sample was not seen
  // (the monitor started after it): its mode and target from the status; a
  // point or angles are not known then, so the controller's own error judges it.
  GazeGoal g;
  g.client_id = st.goal_client_id;
  g.goal_seq = st.goal_seq;
  const auto mode = static_cast<uint32_t>(st.goal_mode);
  g.mode = mode < static_cast<uint32_t>(kGoalModeCount) ? static_cast<GoalMode>(mode) : GoalMode::kHold;
  if (g.mode == GoalMode::kLookAtPoint || g.mode == GoalMode::kLookAtAngles) g.mode = GoalMode::kHold;
  g.target_id = st.tracked_target_id;
  return g;
}

void Monitor::judge(const gaze_msgs_ControllerStatus& st, CycleRow& row) {
  // As in ClosedLoopSim: the camera axis n(q) and centre p(q) of the measured
  // joints, against the true target or the goal's own geometry (gaze::judge_goal).
  VecJ q(static_cast<Eigen::Index>(st.n_joints));
  for (uint32_t i = 0; i < st.n_joints; ++i) q[i] = st.q_rad[i];
  forward_kinematics(*config_.head, q, kin_);
  if (row.has_truth) row.target0_pointing_error_rad = angle_between(kin_.n, row.truth.position_m - kin_.p_m);
  const GazeGoal g = goal_in_force(st);
  Eigen::Vector3d target = Eigen::Vector3d::Constant(std::nan(""));
  if (g.mode == GoalMode::kTrackTarget && g.target_id < kTruthTargets) {
    const auto hold_ns = static_cast<int64_t>(2.0 * config_.services.dds.truth_period_s * 1e9);
    TruthBuffer::Sample s;
    if (g.target_id == 0 ? row.has_truth : truth_[g.target_id].at(st.joint_state_stamp_ns, hold_ns, s)) {
      target = g.target_id == 0 ? row.truth.position_m : s.position_m;
    }
  }
  const GoalJudgement j = judge_goal(g, kin_, target, st.goal_error_rad);
  // A tracked target without its truth (a real camera): nothing is known of the true error.
  const bool unknown = g.mode == GoalMode::kTrackTarget && !target.allFinite();
  row.judge = unknown ? GoalJudge::kNone : j.how;
  row.pointing_error_rad = unknown ? std::nan("") : j.error_rad;
}

uint32_t Monitor::owner_id() const { return owner_id_ != 0 ? owner_id_ : first_controller_id_; }

bool Monitor::truth_ready(const PendingCycle& c, int64_t now_mono) const {
  // No truth stream (real camera): nothing to wait for.
  if (truth_last_mono_ns_ == 0 || now_mono - truth_last_mono_ns_ > 1000 * kMs) return true;
  return truth_[0].newest_stamp_ns() >= c.status.joint_state_stamp_ns;
}

void Monitor::finalize_ready(int64_t now_mono, bool all) {
  const auto timeout_ns = static_cast<int64_t>(options_.apply_timeout_s * 1e9);
  // Oldest first, so that rows go into the recording in arrival order.
  for (;;) {
    PendingCycle* next = nullptr;
    for (PendingCycle& c : pending_.slots()) {
      if (!c.used) continue;
      const bool ready = all || (c.has_apply && truth_ready(c, now_mono)) || now_mono - c.received_mono_ns > timeout_ns;
      if (ready && (!next || c.received_mono_ns < next->received_mono_ns)) next = &c;
    }
    if (!next) break;
    finalize(*next);
  }
}

void Monitor::finalize(PendingCycle& c) {
  const gaze_msgs_ControllerStatus& st = c.status;
  CycleRow row;
  row.status = &st;
  row.monitor_receive_ns = c.monitor_receive_ns;
  row.apply = c.has_apply ? &c.apply : nullptr;
  row.owner = st.controller_id == owner_id();
  row.joint_state = joint_states_.nearest(st.joint_state_stamp_ns, 20 * kMs);
  const auto hold_ns = static_cast<int64_t>(2.0 * config_.services.dds.truth_period_s * 1e9);
  row.has_truth = truth_[0].at(st.joint_state_stamp_ns, hold_ns, row.truth);
  judge(st, row);
  recorder_.cycle(row);

  const CycleLatencies l = latencies(st, row.apply);
  metrics_.cycle(st.controller_id, row.owner, row.apply != nullptr, st.status, st.observation_is_new, l, st.compute_time_us);
  ++cycles_;
  if (row.owner) {
    cycles_incomplete_ += row.apply ? 0 : 1;
    if (st.observation_is_new) capture_to_command_ms_.add(l.capture_to_command_ms);
    command_to_servo_ms_.add(l.command_to_servo_ms);
    last_status_ = st.status;
    last_goal_client_ = st.goal_client_id;
    last_goal_seq_ = st.goal_seq;
    last_goal_mode_ = static_cast<uint32_t>(st.goal_mode);
    last_goal_state_ = static_cast<uint32_t>(st.goal_state);
    last_goal_error_deg_ = st.goal_error_rad * kDeg;
    have_status_ = true;
    // Against the goal in force (NaN: nothing to judge, RELAX, or no truth of a tracked target).
    error_now_deg_ = row.pointing_error_rad * kDeg;
    target0_error_now_deg_ = row.target0_pointing_error_rad * kDeg;
    // The run's rms: on the trajectory's time after the lead-in when the truth is known, else from the start.
    const bool after_lead_in = !row.has_truth || row.truth.trajectory_time_s >= config_.sim.settle_s;
    if (std::isfinite(error_now_deg_) && after_lead_in) {
      error_sq_sum_deg2_ += error_now_deg_ * error_now_deg_;
      ++error_count_;
    }
    metrics_.tracking(error_now_deg_, target0_error_now_deg_, std::abs(st.dtheta_rad[0]) * kDeg,
                      std::abs(st.dtheta_rad[1]) * kDeg);
    metrics_.goal(st.goal_client_id, st.goal_seq, last_goal_mode_, last_goal_state_, last_goal_error_deg_);
    if (options_.view) options_.view->add_cycle(view_cycle(st, l, error_now_deg_, target0_error_now_deg_));
  }
  pending_.release(c);
}

void Monitor::print_status(int64_t now_mono) {
  int alive = 0;
  for (const AliveController& a : alive_) alive += a.id != 0 && now_mono - a.last_mono_ns <= 250 * kMs ? 1 : 0;
  metrics_.alive_controllers(alive);
  uint64_t deadline = 0, liveliness = 0;
  for (const auto& [key, c] : run_counters_) {
    deadline += c.deadline_missed;
    liveliness += c.liveliness_lost;
  }
  if (options_.view) options_.view->totals(cycles_, cycles_incomplete_, deadline, liveliness);
  if (options_.quiet) return;
  auto count = [](uint64_t n) { return n == 0 ? std::string("none") : std::to_string(n); };
  const double rms = error_count_ ? std::sqrt(error_sq_sum_deg2_ / static_cast<double>(error_count_)) : std::nan("");
  auto num = [](double v, int decimals) { return std::isfinite(v) ? fmt::format("{:.{}f}", v, decimals) : std::string("-"); };
  const std::string line = fmt::format(
      "cycles {} (incomplete {}) | {} | error {} deg (rms {}) | capture->command p50 {} ms | command->servo p50 {} ms | "
      "deadline misses {} | liveliness lost {} | controllers alive {} (command writers {}){}\n",
      cycles_, cycles_incomplete_, have_status_ ? status_name(last_status_) : "NO_STATUS", num(error_now_deg_, 2),
      num(rms, 2), num(capture_to_command_ms_.quantile(0.5), 1), num(command_to_servo_ms_.quantile(0.5), 2),
      count(deadline), count(liveliness), alive, command_reader_.counters().alive_writers.load(),
      // An application's goal: the error above is against it; say which, and target 0's error.
      last_goal_client_ != 0
          ? fmt::format(" | goal {} {} of client {} {}: controller's error {} deg | target 0 error {} deg", last_goal_seq_,
                        goal_mode_name(last_goal_mode_), last_goal_client_, goal_state_name(last_goal_state_),
                        num(last_goal_error_deg_, 2), num(target0_error_now_deg_, 2))
          : std::string());
  std::fputs(line.c_str(), stdout);
  std::fflush(stdout);
}

}  // namespace gaze::monitor
