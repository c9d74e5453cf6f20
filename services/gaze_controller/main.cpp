// gaze_controller: the estimation-and-control service (the paper's Fig. 3).
//
// Every control period T (30 ms, timing.control_period_s) on absolute-time
// sleeps (clock_nanosleep TIMER_ABSTIME, SCHED_FIFO + mlockall when allowed):
// takes every new target observation and the newest joint state, runs one
// step of the core gaze::GazeController (adaptive Kalman filter fused at the
// capture time, feedback + feedforward control law, weighted damped
// pseudoinverse with self-motion), publishes the joint velocity command and
// the cycle's full status, and measures its own compute time.
//
// Topics (QoS: gaze::dds::system_qos, docs/TOPICS.md):
//   reads  gaze/target_observation  TargetObservation  50 ms   best effort, deadline 1.5 x 50 ms
//   reads  gaze/joint_state         JointState         5 ms    best effort, deadline 1.5 x T, liveliness 100 ms
//   writes gaze/joint_command       JointCommand       T       best effort, deadline, liveliness 100 ms (manual by
//                                                              topic, asserted by every write), lifespan 45 ms,
//                                                              ownership strength (hot standby: lower; the servo
//                                                              gateway arbitrates, docs/TOPICS.md)
//   writes gaze/controller_status   ControllerStatus   T       reliable, keep last 256 (the monitor's records)
//   writes gaze/health              ServiceHealth      1 s     reliable, transient local
//   reads  gaze/gaze_goal           GazeGoal           any     reliable, volatile, keep last 16 (at most 16 a cycle)
//   writes gaze/gaze_event          GazeEvent          events  reliable, transient local, keep last 64
//   reads  gaze/base_motion         BaseMotion         5 ms    best effort, keep last 16, deadline 1.5 x T, automatic
//                                                              liveliness: the head base's motion in a world frame; every
//                                                              sample offered to the core's gaze::BaseMotionGate
//                                                              (GazeController::add_base_motion), as in gaze_sim
// Egomotion (docs/CORE.md "Egomotion compensation", "In the distributed system"):
//   no base motion ever accepted (or --egomotion-compensation off)
//                                   -> OFF: the paper's controller, unchanged
//   bad base-motion sample (NaN, not a rotation, absurd rate or speed, stamp
//     back, duplicate, in the future)
//                                   -> rejected, counted (status, health), logged once per second
//   the stream stops (nothing accepted for egomotion.max_age_s)
//                                   -> STALE: falls back to no compensation (base held where last
//                                      seen), EGOMOTION_LOST event, a warning; COMPENSATING again
//                                      with EGOMOTION_RESUMED when it comes back
// Goals (docs/GOALS.md): every received goal is validated by the core at once
// (against the last joint state) and answered by GOAL_ACCEPTED or
// GOAL_REJECTED with a reason; the newest accepted one preempts the goal in
// force from the next cycle. With no goal ever received the controller tracks
// target 0 as the paper does.
// Failure reactions:
//   no valid joint state (none yet, writer not alive, older than
//     joint_state_max_age_s; samples with a wrong size, non-finite values, a
//     seq going back, a stamp behind or in the future are rejected, counted)
//                                   -> status NO_JOINT_STATE, zero velocity command
//   observations missing            -> COASTING on the prediction for supervisor.coast_s,
//                                      then TARGET_LOST: zero command, gaze held
//   bad observation (not finite, out of order, duplicate, too old, future)
//                                   -> rejected and counted, never fused
//   overrun                         -> missed ticks skipped (counted), never a burst
//   a second source for this head: joint state from a second live servo gateway, observations
//     from a second live vision source (gaze::SoleSource: two writers alive within the
//     liveliness lease / two camera periods)
//                                   -> INTRUSION: its samples refused (counted); zero command
//                                      (status NO_JOINT_STATE, text INTRUSION), an error line, a
//                                      SUSPENDED event, INTRUSION in the health; exits with
//                                      status 4 after 0.5 s (never resumes by itself)
// The joint state (5 ms period) is extrapolated to the cycle instant with its
// measured velocity (at most 10 ms); the status carries it as measured.
// Time: the core runs on this process's CLOCK_MONOTONIC; every age and
// timeout is measured on it (joint states from their arrival,
// gaze::JointStateGate). An observation's capture instant is its arrival
// minus its age: the vision computer's own capture -> publish time plus the
// network transit seen when the clocks agreed (gaze::TransitTracker). A clock
// step of this computer or of another is detected and logged, never taken
// for motion or for staleness.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/goal_convert.hpp"
#include "gaze/dds/sd_notify.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/clock_watch.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/joint_state_gate.hpp"
#include "gaze/loop_delay.hpp"
#include "gaze/servo_phase.hpp"
#include "gaze/sole_source.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>

namespace {

using gaze::dds::now_ns;
using gaze::service::monotonic_ns;

// The arrival of the newest joint state on this process's monotonic clock,
// stamped in Cyclone's receive thread (no hand-off).
std::atomic<int64_t> g_js_arrival_mono{0}, g_js_arrival_rt{0};
void on_joint_state(dds_entity_t, void*) {
  g_js_arrival_mono.store(monotonic_ns(), std::memory_order_relaxed);
  g_js_arrival_rt.store(now_ns(), std::memory_order_relaxed);
}

// Observations are taken once a cycle (up to 30 ms after they arrived): their
// apparent transit varies by that much, so the floor's tolerances are wider
// than the servo gateway's (which takes every millisecond).
gaze::TransitParams observation_transit() {
  gaze::TransitParams p;
  p.excess_max_ns = 100000000;  // later than 100 ms above the floor: off the floor
  p.step_min_ns = 60000000;     // below it by less than 60 ms: a new floor, not a step
  p.agree_ns = 40000000;        // two off-floor samples within 40 ms of each other: a step
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"gaze_controller: the estimation-and-control service of the distributed gaze controller (30 ms loop)"};
  app.set_version_flag("--version", gaze::version_line("gaze_controller"));
  gaze::service::LoopOptions opt;
  opt.config_path = gaze::default_config_path();
  int controller_id = -1, strength = -1;
  app.add_option("--controller-id", controller_id, "instance id in commands and status (default: controller_service.controller_id)")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--ownership-strength", strength,
                 "ownership strength of the command writer, arbitrated by the servo gateway (default: controller_service.ownership_strength; "
                 "a hot standby uses a lower one)")
      ->check(CLI::Range(0, 1000000));
  std::string egomotion_compensation;
  app.add_option("--egomotion-compensation", egomotion_compensation,
                 "on: use gaze/base_motion when it comes (the target tracked in the world frame, the base's motion fed "
                 "forward); off: ignore it (default: egomotion.compensation)")
      ->check(CLI::IsMember({"on", "off"}));
  gaze::service::add_loop_options(app, opt);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("gaze_controller", opt.log_level);
  gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.config_path, opt.model);
  auto& svc = cfg.services.controller;
  if (controller_id > 0) svc.controller_id = controller_id;
  if (strength >= 0) svc.ownership_strength = strength;
  if (!egomotion_compensation.empty()) cfg.controller.egomotion.compensation = egomotion_compensation == "on";
  const gaze::HeadModel& model = *cfg.head;
  const int n = model.dof();
  const double T = cfg.control_period_s;
  const auto id = static_cast<uint32_t>(svc.controller_id);

  try {
    // Real-time first: Cyclone's receive and event threads, created with the
    // participant, inherit the policy, so that a reader's deadline and lease
    // checks are not starved while the loop itself runs SCHED_FIFO.
    const std::string rt = gaze::service::apply_realtime(opt, svc.sched_fifo_priority, svc.lock_memory);
    spdlog::info("scheduling: {}", rt);
    gaze::dds::Participant participant("gaze_controller", cfg.services.dds.domain_id, cfg.robot_id);
    const gaze::dds::SystemQos qos = gaze::dds::system_qos(cfg);
    gaze::dds::QosSpec command_qos = qos.command;
    command_qos.ownership_strength = svc.ownership_strength;
    namespace topic = gaze::dds::topic;
    gaze::dds::Reader<gaze_msgs_TargetObservation> obs_reader(participant, topic::kObservation, qos.observation);
    gaze::dds::Reader<gaze_msgs_JointState> js_reader(participant, topic::kJointState, qos.joint_state, on_joint_state, nullptr);
    gaze::dds::Writer<gaze_msgs_JointCommand> cmd_writer(participant, topic::kJointCommand, command_qos);
    gaze::dds::Writer<gaze_msgs_ControllerStatus> status_writer(participant, topic::kStatus, qos.status);
    gaze::dds::Writer<gaze_msgs_ServiceHealth> health_writer(participant, topic::kHealth, qos.health);
    gaze::dds::Reader<gaze_msgs_GazeGoal> goal_reader(participant, topic::kGoal, qos.goal);
    gaze::dds::Writer<gaze_msgs_GazeEvent> event_writer(participant, topic::kEvent, qos.event);
    gaze::dds::Reader<gaze_msgs_BaseMotion> bm_reader(participant, topic::kBaseMotion, qos.base_motion);
    // The servo's apply records of this controller's commands: their wait for
    // the servo tick steers this cycle's phase (controller_service.servo_phase_target_s).
    gaze::dds::Reader<gaze_msgs_ServoApply> apply_reader(participant, topic::kServoApply, qos.servo_apply);
    gaze::ServoPhaseParams phase_params;
    phase_params.target_wait_ns = gaze::dds::seconds_to_ns(svc.servo_phase_target_s);
    phase_params.servo_period_ns = gaze::dds::seconds_to_ns(cfg.sim_head.servo_period_s);
    if (phase_params.target_wait_ns >= phase_params.servo_period_ns) phase_params.target_wait_ns = 0;
    gaze::ServoPhaseAligner servo_phase(phase_params);
    gaze_msgs_ServoApply applies[16];
    dds_sample_info_t apply_info[16];
    bool phase_logged = false;
    gaze::dds::ShutdownSignal shutdown(participant);

    gaze::GazeController controller(model, cfg.controller);
    spdlog::info("controller {} (ownership strength {}), {} joints, T = {} ms, model {}; egomotion compensation {}", id,
                 svc.ownership_strength, n, T * 1e3, cfg.model.urdf_path,
                 cfg.controller.egomotion.compensation ? "on (when gaze/base_motion comes)" : "off");

    // The core's clock: seconds since this epoch on CLOCK_MONOTONIC.
    const int64_t epoch_mono = monotonic_ns();
    auto to_s = [epoch_mono](int64_t mono_ns) { return static_cast<double>(mono_ns - epoch_mono) * 1e-9; };
    gaze::ClockStepDetector clock_watch;
    gaze::TransitTracker obs_transit{observation_transit()};
    uint64_t obs_transit_writer = 0, obs_clock_steps = 0;
    constexpr int64_t kMaxTransitNs = 100000000;  // network transit counted at most 100 ms (unsynchronised clocks)

    gaze_msgs_TargetObservation obs[16];
    dds_sample_info_t obs_info[16];
    gaze_msgs_JointState js_buf[8];
    dds_sample_info_t js_info[8];
    gaze::JointStateGate js_gate(n, svc.joint_state_max_age_s);
    uint64_t jump_resets_seen = 0;
    gaze::LoopDelayMeter loop_delay;  // the network's delay above its fastest (full_controller.kp_delay_margin_rad)
    // One servo gateway and one vision source per head (robot id): a second
    // live writer is an intrusion (refused, latched, the head stopped).
    gaze::SoleSource js_source(gaze::dds::seconds_to_ns(cfg.services.dds.liveliness_lease_s));
    gaze::SoleSource obs_source(gaze::dds::seconds_to_ns(2.0 * cfg.camera.period_s));
    const char* intrusion_what = nullptr;  // set once: what intruded
    int64_t intrusion_mono = 0;
    gaze_msgs_JointCommand cmd{};
    gaze_msgs_ControllerStatus st{};
    gaze_msgs_ServiceHealth health{};
    gaze_msgs_GazeGoal goal_buf[16];
    dds_sample_info_t goal_info[16];
    gaze_msgs_GazeEvent event_sample{};
    gaze::GazeEvent core_event;
    uint64_t event_seq = 0;
    gaze::service::LogLimiter goal_log, goal_accept_log, event_log;  // a flood of goals: one line per second
    gaze::CycleInput in;
    in.q_rad = gaze::VecJ::Zero(n);
    uint64_t cycle = 0, obs_accepted = 0, obs_rejected = 0, js_rejected = 0;
    // The newest fused observation's latency chain.
    uint64_t last_obs_seq = 0;
    int64_t last_obs_capture = 0, last_obs_publish = 0, last_obs_receive = 0;
    gaze::GazeStatus last_status = gaze::GazeStatus::kWaitingForTarget;
    const std::vector<const gaze::dds::EntityCounters*> endpoints = {&obs_reader.counters(), &js_reader.counters(),
                                                                     &cmd_writer.counters(), &status_writer.counters(),
                                                                     &goal_reader.counters(), &event_writer.counters(),
                                                                     &bm_reader.counters()};
    gaze_msgs_BaseMotion bm_buf[16];
    dds_sample_info_t bm_info[16];
    gaze::BaseMotion bm;
    gaze::EgomotionState last_ego = gaze::EgomotionState::kOff;
    gaze::service::LogLimiter bm_log;
    int64_t next_health_ns = 0;
    const int64_t end_mono = opt.duration_s > 0 ? monotonic_ns() + gaze::dds::seconds_to_ns(opt.duration_s) : INT64_MAX;

    gaze::service::PeriodicTimer timer(T);
    gaze::service::LatencyHistogram lateness;
    gaze::service::LogLimiter obs_log, js_log;  // bad input can come every cycle: one line per second
    gaze::service::LogLimiter intrusion_log;
    auto intruded = [&](const char* what, const char* topic_name, const gaze::SoleSource& src, int64_t mono) {
      if (!intrusion_what) {
        intrusion_what = what;
        intrusion_mono = mono;
        next_health_ns = 0;  // say so now
        spdlog::error("INTRUSION: a second {} writes {} for this head (robot id {}; writer {:x}, the first {:x}): its "
                      "samples are refused, the head is stopped (zero command), and this controller exits with status 4",
                      what, topic_name, participant.robot_id(), src.intruder(), src.incumbent());
        gaze::GazeEvent e;
        e.t_s = to_s(mono);
        e.type = gaze::GazeEventType::kSuspended;
        std::snprintf(e.text.data(), e.text.size(), "INTRUSION: a second %s on %s; head stopped", what, topic_name);
        gaze::dds::event_to_idl(e, now_ns(), ++event_seq, id, event_sample);
        event_writer.write(event_sample);
      } else if (intrusion_log.allow(mono)) {
        spdlog::error("INTRUSION: {} samples of the second {} refused so far", src.refused(), what);
      }
    };
    gaze::service::SystemdNotifier sd;  // Type=notify: READY=1, then WATCHDOG=1 while the loop runs
    sd.ready(fmt::format("controller {}, control loop {} ms", id, T * 1e3));
    while (!shutdown.requested()) {
      const int64_t tick_mono = timer.wait();
      const int64_t wake_mono = monotonic_ns();
      lateness.add(wake_mono - tick_mono);
      const int64_t wake_rt = now_ns();
      const int64_t wake_mono2 = monotonic_ns();
      const int64_t cycle_rt = wake_rt - (wake_mono - tick_mono);  // the scheduled tick on the realtime clock
      if (wake_mono >= end_mono) break;
      sd.alive(wake_mono);
      const double t_s = to_s(wake_mono);
      if (const int64_t step = clock_watch.check(wake_mono, wake_rt, wake_mono2); step != 0) {
        obs_transit.shift(step);
        spdlog::warn("this computer's realtime clock stepped by {:+.3f} ms: the control loop runs on the monotonic clock; "
                     "observation ages and joint-state freshness are unaffected",
                     static_cast<double>(step) * 1e-6);
      }

      // Observations: every new one, validated by the filter (counts rejections).
      bool new_obs = false;
      for (;;) {
        const int k = obs_reader.take(obs, obs_info, 16);
        const int64_t rx = now_ns();
        const int64_t rx_mono = monotonic_ns();
        for (int i = 0; i < k; ++i) {
          if (obs_source.offer(obs_info[i].publication_handle, 0, rx_mono) == gaze::SoleSource::Verdict::kIntruder) {
            ++obs_rejected;
            obs_reader.counters().rejected.fetch_add(1);
            intruded("vision source", topic::kObservation, obs_source, rx_mono);
            continue;
          }
          gaze::Measurement m;
          // Its age at arrival: capture -> publish on the vision computer's
          // own clock, plus the transit as it was before any clock step.
          const int64_t on_camera_ns = obs[i].publish_time_ns - obs[i].capture_time_ns;
          if (obs_info[i].publication_handle != obs_transit_writer) {
            obs_transit = gaze::TransitTracker(observation_transit());
            obs_transit_writer = obs_info[i].publication_handle;
          }
          const int64_t transit_ns = rx - obs[i].publish_time_ns;
          const gaze::TransitVerdict tv = obs_transit.observe(transit_ns, rx_mono);
          if (tv == gaze::TransitVerdict::kStepRebased) {
            ++obs_clock_steps;
            spdlog::warn("observation stamps moved by {:+.3f} ms against this computer's clock, sample after sample: a clock "
                         "step (the vision computer's or ours); transit floor re-based",
                         static_cast<double>(obs_transit.last_step_ns()) * 1e-6);
          }
          const int64_t net_ns = std::clamp(transit_ns - obs_transit.stepped_ns(), int64_t{0}, kMaxTransitNs);
          m.capture_time_s = to_s(rx_mono - on_camera_ns - net_ns);
          m.seq = obs[i].seq;
          m.p_m = Eigen::Vector3d(obs[i].position_m[0], obs[i].position_m[1], obs[i].position_m[2]);
          m.target_id = obs[i].target_id;
          const bool frame_ok = obs[i].frame_id == 0;
          const bool stamps_ok = on_camera_ns >= 0 && on_camera_ns <= 1000000000LL &&
                                 (tv == gaze::TransitVerdict::kOnTime || tv == gaze::TransitVerdict::kStepRebased);
          const gaze::MeasurementVerdict v = frame_ok && stamps_ok ? controller.add_measurement(m, t_s)
                                                                   : gaze::MeasurementVerdict::kRejectedNotFinite;
          if (v == gaze::MeasurementVerdict::kFused) {
            if (const uint64_t resets = controller.counters().jump_resets; resets != jump_resets_seen) {
              jump_resets_seen = resets;
              spdlog::warn("target {} jumped (observation seq {} far off the prediction): its estimate starts afresh there "
                           "({} jumps so far; full_controller.jump_reset_nis)",
                           m.target_id, obs[i].seq, resets);
            }
            ++obs_accepted;
            new_obs = true;
            last_obs_seq = obs[i].seq;
            last_obs_capture = obs[i].capture_time_ns;
            last_obs_publish = obs[i].publish_time_ns;
            last_obs_receive = rx;
          } else {
            ++obs_rejected;
            obs_reader.counters().rejected.fetch_add(1);
            if (obs_log.allow(rx_mono)) {
              spdlog::warn("observation seq {} rejected: {} ({} more rejected in the last second)", obs[i].seq,
                           !frame_ok    ? "unknown frame_id (expected 0, head base)"
                           : !stamps_ok ? (on_camera_ns < 0 || on_camera_ns > 1000000000LL
                                               ? "capture -> publish time not in [0, 1] s"
                                               : "arrived off its transit floor (late, or a clock step not yet confirmed)")
                                        : gaze::to_string(v),
                           obs_log.suppressed());
            }
          }
        }
        if (k < 16) break;
      }

      // Joint state: every sample checked (gaze::JointStateGate: joint count,
      // finite values, a sequence that increases per writer); the newest
      // valid one is used, fresh by its arrival on the monotonic clock.
      const int64_t js_arrival = g_js_arrival_mono.load(std::memory_order_relaxed);
      const int64_t js_arrival_rt = g_js_arrival_rt.load(std::memory_order_relaxed);
      for (;;) {
        const int k = js_reader.take(js_buf, js_info, 8);
        for (int i = 0; i < k; ++i) {
          const gaze_msgs_JointState& s = js_buf[i];
          if (js_source.offer(js_info[i].publication_handle, 0, wake_mono) == gaze::SoleSource::Verdict::kIntruder) {
            ++js_rejected;
            js_reader.counters().rejected.fetch_add(1);
            intruded("servo gateway", topic::kJointState, js_source, wake_mono);
            continue;
          }
          const gaze::JointStateVerdict v = js_gate.offer(js_info[i].publication_handle, s.seq, s.n_joints, s.position_rad,
                                                          s.velocity_rad_s, s.stamp_ns, s.clock_steps_ns, js_arrival,
                                                          js_arrival_rt, clock_watch.total_ns());

          if (v != gaze::JointStateVerdict::kAccepted) {
            ++js_rejected;
            js_reader.counters().rejected.fetch_add(1);
            if (js_log.allow(wake_mono)) {
              spdlog::warn("joint state seq {} rejected: {} ({} joints, expected {}; {} more rejected in the last second)", s.seq,
                           gaze::to_string(v), s.n_joints, n, js_log.suppressed());
            }
          }
        }
        if (k < 8) break;
      }
      // Base motion: every new sample offered to the core's gate (validated,
      // counted, kept in its fixed ring). Its sampling instant on the core's
      // clock: its arrival minus its age (realtime stamps, clocks synchronised).
      for (;;) {
        const int k = bm_reader.take(bm_buf, bm_info, 16);
        const int64_t rx = now_ns();
        const int64_t rx_mono = monotonic_ns();
        for (int i = 0; i < k; ++i) {
          const gaze_msgs_BaseMotion& b = bm_buf[i];
          bm.t_s = to_s(rx_mono) - static_cast<double>(rx - b.stamp_ns) * 1e-9;
          bm.seq = b.seq;
          for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) bm.R_wb(r, c) = b.orientation_wb[3 * r + c];
            bm.p_wb_m[r] = b.position_m[r];
            bm.omega_w_radps[r] = b.angular_velocity_w_rad_s[r];
            bm.v_w_mps[r] = b.linear_velocity_w_m_s[r];
          }
          const gaze::BaseMotionVerdict v = controller.add_base_motion(bm, to_s(rx_mono));
          if (v != gaze::BaseMotionVerdict::kAccepted && v != gaze::BaseMotionVerdict::kDisabled) {
            bm_reader.counters().rejected.fetch_add(1);
            if (bm_log.allow(rx_mono)) {
              spdlog::warn("base-motion sample seq {} rejected: {} ({} rejected in all; {} more in the last second)", b.seq,
                           gaze::to_string(v), controller.base_motion_counters().rejected(), bm_log.suppressed());
            }
          }
        }
        if (k < 16) break;
      }
      const bool have_js = js_gate.have();
      // The network's delay above its fastest, both ways (LoopDelayMeter).
      if (have_js) loop_delay.observe(2e-9 * static_cast<double>(js_gate.excess_ns()), static_cast<double>(wake_mono) * 1e-9);
      const bool js_fresh = js_gate.fresh(wake_mono, js_reader.counters().alive_writers.load());
      in.t_s = t_s;
      in.joint_state_valid = js_fresh && !intrusion_what;  // an intrusion: no motion at all
      in.loop_delay_s = loop_delay.delay_s();  // full_controller.kp_delay_margin_rad
      // The joint state is up to one joint-state period old (5 ms): carried to
      // this instant with its measured velocity (at most 10 ms ahead), so that
      // the control law sees where the head is now, as in-process.
      if (have_js) js_gate.position_at(wake_mono, in.q_rad);
      // Goals: at most one history's worth (16) a cycle, each answered by an event.
      {
        const int k = goal_reader.take(goal_buf, goal_info, 16);
        for (int i = 0; i < k; ++i) {
          const gaze::GazeGoal g = gaze::dds::goal_from_idl(goal_buf[i]);
          const gaze::GoalRejectReason r = controller.submit_goal(g, t_s);
          if (r != gaze::GoalRejectReason::kNone) {
            goal_reader.counters().rejected.fetch_add(1);
            if (goal_log.allow(wake_mono)) {
              spdlog::warn("goal {} of client {} rejected: {} ({} more rejected in the last second)", g.goal_seq, g.client_id,
                           gaze::to_string(r), goal_log.suppressed());
            }
          } else if (goal_accept_log.allow(wake_mono)) {
            spdlog::info("goal {} of client {} accepted: {} ({} more accepted in the last second)", g.goal_seq, g.client_id,
                         gaze::to_string(g.mode), goal_accept_log.suppressed());
          }
        }
      }
      const gaze::CycleOutput& out = controller.step(in);
      const int64_t compute_end = now_ns();
#ifdef GAZE_MUTATION_SKIP_TICKS
      // Mutation check (docs/FAULTS.md): a controller that publishes only every 3rd tick.
      static uint64_t mutation_tick = 0;
      if (++mutation_tick % 3 != 0) continue;
#endif

      ++cycle;
      std::memset(&cmd, 0, sizeof cmd);
      cmd.seq = cycle;
      cmd.controller_id = id;
      cmd.n_joints = static_cast<uint32_t>(n);
      for (int i = 0; i < n; ++i) cmd.velocity_rad_s[i] = out.qd_cmd_radps[i];
      cmd.observation_seq = last_obs_seq;
      cmd.observation_capture_time_ns = last_obs_capture;
      cmd.status = static_cast<uint32_t>(out.status);
      // The stamp is itself a reading of the clock watch, so that a step
      // between the cycle's start and this instant is in clock_steps_ns.
      {
        const int64_t s0 = monotonic_ns();
        cmd.stamp_ns = now_ns();
        const int64_t s1 = monotonic_ns();
        if (const int64_t step = clock_watch.check(s0, cmd.stamp_ns, s1); step != 0) {
          obs_transit.shift(step);
          spdlog::warn("this computer's realtime clock stepped by {:+.3f} ms (seen at the command's stamp)",
                       static_cast<double>(step) * 1e-6);
        }
      }
      cmd.clock_steps_ns = clock_watch.total_ns();
      cmd_writer.write(cmd);
      const int64_t cmd_pub = cmd.stamp_ns;
      // Phase to the servo tick: this controller's applied commands' waits
      // (the servo's next regular tick minus their arrival, both on its
      // clock; also for a command it applied on arrival, between ticks).
      for (int k; (k = apply_reader.take(applies, apply_info, 16)) > 0;) {
        for (int i = 0; i < k; ++i) {
          const gaze_msgs_ServoApply& a = applies[i];
          if (a.controller_id != static_cast<uint32_t>(id) || a.result > gaze_msgs_APPLY_CLAMPED || a.receive_time_ns == 0) continue;
          servo_phase.observe(a.tick_wait_ns > 0 ? a.tick_wait_ns : a.apply_time_ns - a.receive_time_ns);
        }
        if (k < 16) break;
      }
      if (const int64_t shift = servo_phase.step(); shift != 0) {
        timer.shift_next_ns(shift);
      } else if (servo_phase.enabled() && !phase_logged && servo_phase.settled()) {
        // Once, when a decision first finds the wait at the target (its fresh median).
        spdlog::info("servo phase: commands wait {:.2f} ms (median) for the servo tick after shifting this cycle by {:+.2f} ms",
                     static_cast<double>(servo_phase.last_median_ns()) * 1e-6,
                     static_cast<double>(servo_phase.total_shift_ns()) * 1e-6);
        phase_logged = true;
      }

      std::memset(&st, 0, sizeof st);
      st.cycle_time_ns = cycle_rt;
      st.wake_time_ns = wake_rt;
      st.command_publish_time_ns = cmd_pub;
      st.cycle = cycle;
      st.controller_id = id;
      st.status = static_cast<uint32_t>(out.status);
      gaze::dds::copy_text(st.status_text, intrusion_what ? "INTRUSION" : gaze::to_string(out.status));
      st.compute_time_us = static_cast<double>(compute_end - wake_rt) * 1e-3;
      st.observation_is_new = new_obs;
      st.observation_seq = last_obs_seq;
      st.observation_capture_time_ns = last_obs_capture;
      st.observation_publish_time_ns = last_obs_publish;
      st.observation_receive_time_ns = last_obs_receive;
      st.observation_age_s = out.observation_age_s;
      for (int a = 0; a < 3; ++a) {
        st.estimate_m[a] = out.estimate_m[a];
        st.prediction_m[a] = out.prediction_m[a];
      }
      for (int a = 0; a < 2; ++a) {
        st.theta_rad[a] = out.control.theta_rad[a];
        st.theta_f_rad[a] = out.control.theta_f_rad[a];
        st.dtheta_rad[a] = out.control.dtheta_rad[a];
        st.kp_per_s[a] = out.control.kp[a];
        st.kff[a] = out.control.kff[a];
      }
      st.k0 = out.ik.k0;
      st.h0 = out.ik.h0;
      st.n_joints = static_cast<uint32_t>(n);
      for (int i = 0; i < n; ++i) {
        st.w[i] = i < out.ik.w.size() ? out.ik.w[i] : 1.0;
        st.q_rad[i] = have_js ? js_gate.q_rad()[i] : 0.0;  // as measured, at joint_state_stamp_ns
        st.qd_cmd_rad_s[i] = out.qd_cmd_radps[i];
      }
      st.joint_state_stamp_ns = have_js ? js_gate.stamp_rt_ns() : 0;
      st.observations_accepted = obs_accepted;
      st.observations_rejected = obs_rejected;
      st.joint_states_rejected = js_rejected;
      st.goal_client_id = out.goal_client_id;
      st.goal_seq = out.goal_seq;
      st.goal_mode = static_cast<gaze_msgs_GoalMode>(out.goal_mode);
      st.goal_state = static_cast<gaze_msgs_GoalState>(out.goal_state);
      st.tracked_target_id = out.tracked_target_id;
      st.saccade_active = out.saccade_active;
      for (int a = 0; a < 3; ++a) st.fixation_point_m[a] = out.fixation_point_m[a];
      st.goal_error_rad = out.goal_error_rad;
      st.goals_accepted = controller.goals_accepted();
      st.goals_rejected = controller.goals_rejected();
      st.egomotion_state = static_cast<uint32_t>(out.egomotion);
      st.base_motion_age_s = std::isfinite(out.base_motion_age_s) ? out.base_motion_age_s : -1.0;
      st.base_motion_accepted = controller.base_motion_counters().accepted();
      st.base_motion_rejected = controller.base_motion_counters().rejected();
      status_writer.write(st);
      if (out.egomotion != last_ego) {
        if (out.egomotion == gaze::EgomotionState::kStale) {
          spdlog::warn("egomotion {} -> STALE: no base-motion sample accepted for {:.0f} ms (egomotion.max_age_s {:.0f} "
                       "ms): falling back to no compensation (base held where last seen; {} fallbacks)",
                       gaze::to_string(last_ego), out.base_motion_age_s * 1e3, cfg.controller.egomotion.max_age_s * 1e3,
                       controller.egomotion_fallbacks());
        } else {
          spdlog::info("egomotion {} -> {}{}", gaze::to_string(last_ego), gaze::to_string(out.egomotion),
                       out.egomotion == gaze::EgomotionState::kCompensating
                           ? ": base motion fresh, the target tracked in the world frame, the base fed forward"
                           : "");
        }
        last_ego = out.egomotion;
      }
      while (controller.events().pop(core_event)) {
        // On the wire in realtime: this instant minus how long ago it happened.
        gaze::dds::event_to_idl(core_event, wake_rt - static_cast<int64_t>((t_s - core_event.t_s) * 1e9), ++event_seq, id,
                                event_sample);
        event_writer.write(event_sample);
        if (core_event.type != gaze::GazeEventType::kGoalAccepted && core_event.type != gaze::GazeEventType::kGoalRejected &&
            event_log.allow(wake_mono)) {
          spdlog::info("event {} (goal {} of client {}): {} ({} more events in the last second)",
                       gaze::to_string(core_event.type), core_event.goal_seq, core_event.client_id, core_event.text.data(),
                       event_log.suppressed());
        }
      }

      if (out.status != last_status) {
        spdlog::info("status {} -> {}: {}", gaze::to_string(last_status), gaze::to_string(out.status),
                     gaze::describe(out.status));
        last_status = out.status;
      }
      if (wake_mono >= next_health_ns) {
        char state[64];
        if (intrusion_what) {
          std::snprintf(state, sizeof state, "INTRUSION second %s, refused %llu", intrusion_what,
                        static_cast<unsigned long long>(js_source.refused() + obs_source.refused()));
        } else {
          const int used = std::snprintf(
              state, sizeof state, "%s cycle %llu skipped %llu steps %llu loop %.0fms kp %.0f", gaze::to_string(out.status),
              static_cast<unsigned long long>(cycle), static_cast<unsigned long long>(timer.skipped_ticks()),
              static_cast<unsigned long long>(clock_watch.steps() + obs_clock_steps + js_gate.writer_clock_steps()),
              loop_delay.delay_s() * 1e3, controller.kp_cap());
          // The egomotion state once base motion was ever seen (OFF before: as before).
          if (controller.base_motion_counters().accepted() + controller.base_motion_counters().rejected() > 0 && used > 0 &&
              static_cast<size_t>(used) < sizeof state) {
            std::snprintf(state + used, sizeof state - static_cast<size_t>(used), " ego %s", gaze::to_string(out.egomotion));
          }
        }
        gaze::dds::fill_health(health, "gaze_controller", id, state, endpoints);
        health_writer.write(health);
        next_health_ns = wake_mono + 1000000000LL;
      }
      // Stopped for an intrusion: leave once the zero commands and the word are out.
      if (intrusion_what && wake_mono - intrusion_mono > 500000000LL) break;
    }
    sd.stopping("stopping");
    // Last word: a zero command, so that the servos stop at once (they would
    // also stop on the lease/lifespan), and the final health.
    std::memset(&cmd, 0, sizeof cmd);
    cmd.seq = ++cycle;
    cmd.controller_id = id;
    cmd.n_joints = static_cast<uint32_t>(n);
    cmd.status = static_cast<uint32_t>(gaze::GazeStatus::kTargetLost);
    cmd.stamp_ns = now_ns();
    cmd.clock_steps_ns = clock_watch.total_ns();
    cmd_writer.write(cmd);
    cmd_writer.close();  // gone, not a lost lease, for the servo gateway and a standby's ownership
    gaze::dds::fill_health(health, "gaze_controller", id, intrusion_what ? "stopped: INTRUSION" : "stopped", endpoints);
    health_writer.write(health);
    spdlog::info("stopped after {} cycles ({} skipped ticks); observations fused {}, rejected {}; joint states rejected {}",
                 cycle - 1, timer.skipped_ticks(), obs_accepted, obs_rejected, js_rejected);
    {
      const gaze::BaseMotionCounters& bc = controller.base_motion_counters();
      spdlog::info("base motion: accepted {}, ignored (compensation off) {}, rejected {} (not finite {}, not a rotation {}, "
                   "rate {}, speed {}, stamp back {}, duplicate {}, future {}); egomotion fallbacks {}, last state {}",
                   bc.accepted(), bc.count(gaze::BaseMotionVerdict::kDisabled), bc.rejected(),
                   bc.count(gaze::BaseMotionVerdict::kNotFinite), bc.count(gaze::BaseMotionVerdict::kNotOrthonormal),
                   bc.count(gaze::BaseMotionVerdict::kRateTooHigh), bc.count(gaze::BaseMotionVerdict::kSpeedTooHigh),
                   bc.count(gaze::BaseMotionVerdict::kStampBack), bc.count(gaze::BaseMotionVerdict::kDuplicate),
                   bc.count(gaze::BaseMotionVerdict::kFuture), controller.egomotion_fallbacks(), gaze::to_string(last_ego));
    }
    spdlog::info("period jitter (wake-up lateness) over {} cycles: p50 {:.0f} us, p99 {:.0f} us, max {:.0f} us; "
                 "later than the deadline margin ({:.0f} ms): {}; offered deadline misses on commands: {}",
                 lateness.count(), lateness.percentile_us(0.5), lateness.percentile_us(0.99), lateness.max_us(),
                 (cfg.services.dds.deadline_margin - 1.0) * T * 1e3,
                 lateness.above(static_cast<int64_t>((cfg.services.dds.deadline_margin - 1.0) * T * 1e9)),
                 cmd_writer.counters().deadline_missed.load());
    if (intrusion_what) {
      spdlog::error("exiting with status 4: INTRUSION (a second {} for robot id {}; {} samples refused)", intrusion_what,
                    participant.robot_id(), js_source.refused() + obs_source.refused());
      return 4;
    }
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return 0;
}
