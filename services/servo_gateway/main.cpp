// servo_gateway: the 1 kHz servo loop behind DDS.
//
// Every servo period (1 ms, sim_head.servo_period_s) on absolute-time sleeps
// (SCHED_FIFO + mlockall when allowed), and (servo_gateway.apply_on_arrival)
// at a command's arrival when the next tick is more than
// apply_on_arrival_min_wait_s away: takes the newest joint velocity
// command, checks it, passes it through its own safety layer
// (gaze::ServoLimiter: velocity clamp, stopping distance to every position
// limit, acceleration ramp) whatever it is sent, drives the backend (the
// simulated head by default, or UDP servo boards) and publishes joint state.
//
// Topics (QoS: gaze::dds::system_qos, docs/TOPICS.md):
//   reads  gaze/joint_command  JointCommand  30 ms  best effort, keep last 8, deadline 1.5 x T, liveliness
//                                                   100 ms, lifespan 45 ms, shared ownership (arbitrated here
//                                                   on the writers' discovered strength)
//   writes gaze/joint_state    JointState    5 ms   best effort, deadline 1.5 x T, liveliness 100 ms
//   writes gaze/servo_apply    ServoApply    30 ms  reliable (one per command: the latency chain)
//   writes gaze/base_motion    BaseMotion    5 ms   with --base-motion (simulated head only): the head base's
//                                                   motion in the world frame, from the core's base motions and
//                                                   SimImu (sim_imu.*: period, delay, noise) as in gaze_sim;
//                                                   best effort, keep last 16, deadline 1.5 x T, automatic
//                                                   liveliness
//   reads  gaze/target_truth   TargetTruth   10 ms  with --base-motion: the base's time origin is the vision
//                                                   gateway's epoch (stamp_ns - trajectory_time_s of its truth),
//                                                   so that the camera and the base agree on the base's pose at
//                                                   every instant; nothing is published before the first truth
//   writes gaze/health         ServiceHealth 1 s    reliable, transient local
// The policy (validation, freshness, arbitration between controllers, the
// stop) is gaze::servo::ServoCore (common/include/gaze/servo_core.hpp, unit
// tested in tests/servo_core_test.cpp); this file is the adapter: DDS in and
// out, the backend, the clocks, the log.
// Failure reactions (docs/FAULTS.md):
//   command stale: none newer than servo_gateway.command_max_age_s (this
//     process's monotonic clock, from receipt), or no alive command writer
//     (liveliness lease), or it arrived late     -> controlled stop: every joint
//                                                 ramps to zero within its
//                                                 acceleration limit
//   bad command (wrong joint count, not finite, seq not increasing for its
//     DDS writer)                               -> refused, counted, recorded
//   a weaker controller's command while a stronger one commands
//                                               -> STANDBY (recorded, not applied)
//   the owner silent for servo_gateway.handover_after_s, a standby commanding
//                                               -> the standby's newest command at once
//   absurd command (too fast, toward a limit)   -> clamped by the safety layer, counted
//   a clock step (this computer's or a sender's) -> detected, logged, counted in
//                                                 the health; ages never use realtime
//   backend without state (udp)                 -> controlled stop; no joint state published;
//                                                 "no reply from board at ADDR:PORT for N ms" (log,
//                                                 1/s) and NO_BOARD_REPLY in the health
//   a state datagram refused (wrong sender, version, joint count, order)
//                                               -> dropped, counted by reason (health: the board's
//                                                 entry), logged once per second per reason
//   the board reports a fault or its e-stop    -> mode FAULT: zero velocity at once, no owner,
//                                                 logged at error, FAULT in the health; only a
//                                                 command received after the board clears it moves the head
//   a second controller that is not a configured hot standby: two live command writers
//     (within the liveliness lease) with the same ownership strength or the same controller id
//     (a standby has a lower strength and its own id; gaze::SoleSource)
//                                               -> INTRUSION: every command refused from then on,
//                                                 controlled stop, an error line, INTRUSION in
//                                                 the health; exits with status 4 once at rest
//   this loop stalled (late wake-up)            -> skipped ticks counted; the limiter resumes
//                                                 from the measured velocity
#include "backend.hpp"

#include <atomic>

#include "gaze/config.hpp"
#include "gaze/egomotion.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/sd_notify.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/servo_core.hpp"
#include "gaze/sole_source.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <array>
#include <cmath>
#include <cstring>

namespace {

using gaze::dds::now_ns;
using gaze::service::monotonic_ns;

// The arrival of the newest joint command (this computer's realtime clock),
// stamped in Cyclone's receive thread: the servo apply record's receive time,
// so that apply - receive is the command's wait for the tick (what the
// controller's ServoPhaseAligner steers; docs/TOPICS.md).
// With servo_gateway.apply_on_arrival the listener also wakes the loop,
// which applies the command at once when the next tick is not close.
std::atomic<int64_t> g_cmd_arrival_rt{0};
gaze::service::Wakeup g_cmd_wakeup;
void on_command(dds_entity_t, void*) {
  g_cmd_arrival_rt.store(now_ns(), std::memory_order_relaxed);
  g_cmd_wakeup.post();
}

// The ownership strength of each command writer, looked up once per new
// writer (the lookup allocates inside Cyclone; a writer appears rarely). A
// writer whose sample arrives before its discovery is complete is not yet
// known: it counts as strength 0 and is looked up again with its next
// command, never cached as 0 (a primary cached as 0 would lose to its standby
// for good).
class StrengthCache {
 public:
  explicit StrengthCache(const gaze::dds::Endpoint& reader) : reader_(reader) {}
  /// known: false while the writer's discovery is not complete (0 returned).
  int32_t get(dds_instance_handle_t w, bool* known = nullptr) {
    if (known) *known = true;
    for (size_t i = 0; i < handle_.size(); ++i) {
      if (handle_[i] == w) return strength_[i];
    }
    const int32_t s = reader_.writer_strength(w);
    if (s < 0) {  // not known yet: ask again next time
      if (known) *known = false;
      return 0;
    }
    spdlog::info("command writer {:x}: ownership strength {}", w, s);
    handle_[next_] = w;
    strength_[next_] = s;
    next_ = (next_ + 1) % handle_.size();
    return s;
  }

 private:
  const gaze::dds::Endpoint& reader_;
  std::array<dds_instance_handle_t, 16> handle_{};
  std::array<int32_t, 16> strength_{};
  size_t next_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"servo_gateway: the 1 kHz servo loop of the distributed gaze controller, with its own safety layer"};
  app.set_version_flag("--version", gaze::version_line("servo_gateway"));
  gaze::service::LoopOptions opt;
  opt.config_path = gaze::default_config_path();
  std::string backend_name;
  app.add_option("--backend", backend_name, "sim|udp (default: servo_gateway.backend)")
      ->check(CLI::IsMember({"sim", "udp"}));
  std::string base_motion;
  double base_motion_stop_after_s = 0.0;
  app.add_option("--base-motion", base_motion,
                 "sim backend: the head base moves, torso-yaw | walk | FILE.csv (header t_s,x_m,y_m,z_m,roll_rad,pitch_rad,"
                 "yaw_rad), published on gaze/base_motion by the simulated IMU (sim_imu.*), time 0 the vision gateway's "
                 "epoch (from gaze/target_truth); give the vision gateway the same (docs/CORE.md \"Egomotion compensation\")");
  app.add_option("--base-motion-stop-after", base_motion_stop_after_s,
                 "fault injection: base-motion samples taken after this base time are not published (the stream stops; "
                 "the head keeps moving with the base) [s]; 0: never")
      ->check(CLI::Range(0.0, 86400.0));
  gaze::service::add_loop_options(app, opt);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("servo_gateway", opt.log_level);
  gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.config_path, opt.model);
  auto& svc = cfg.services.servo;
  if (!backend_name.empty()) svc.backend = backend_name;
  const gaze::HeadModel& model = *cfg.head;
  const int n = model.dof();
  const double dt = cfg.sim_head.servo_period_s;
  std::unique_ptr<gaze::BaseMotionSource> base;
  if (!base_motion.empty()) {
    if (svc.backend != "sim") {
      spdlog::critical("--base-motion needs the simulated head (--backend sim), not {}", svc.backend);
      return 2;
    }
    try {
      base = gaze::make_base_motion(base_motion);
    } catch (const std::exception& e) {
      spdlog::critical("--base-motion: {}", e.what());
      return 2;
    }
  }

  try {
    gaze::servo::UdpBackendParams up;
    up.board_address = svc.board_address;
    up.board_port = svc.board_port;
    up.local_address = svc.local_address;
    up.local_port = svc.local_port;
    up.max_age_s = 5.0 * dt + 0.005;
    std::unique_ptr<gaze::servo::Backend> backend = svc.backend == "udp"
                                                        ? gaze::servo::make_udp_backend(model, up)
                                                        : gaze::servo::make_sim_backend(model, cfg.sim_head);
    gaze::servo::ServoCoreParams cp;
    cp.period_s = dt;
    cp.command_max_age_s = svc.command_max_age_s;
    cp.handover_after_s = svc.handover_after_s;
    cp.transit_excess_max_s = svc.command_max_transit_excess_s;
    cp.servo_lag_s = cfg.sim_head.time_constant_s;  // the servos' lag (the simulated head's, or the boards' as configured)
    gaze::servo::ServoCore core(model, cfg.sim_head.accel_max_radps2, cp);

    // Real-time first: Cyclone's receive and event threads, created with the
    // participant, inherit the policy, so that a reader's deadline and lease
    // checks are not starved while the loop itself runs SCHED_FIFO.
    const std::string rt = gaze::service::apply_realtime(opt, svc.sched_fifo_priority, svc.lock_memory);
    spdlog::info("scheduling: {}", rt);
    gaze::dds::Participant participant("servo_gateway", cfg.services.dds.domain_id, cfg.robot_id);
    const gaze::dds::SystemQos qos = gaze::dds::system_qos(cfg);
    namespace topic = gaze::dds::topic;
    gaze::dds::Reader<gaze_msgs_JointCommand> cmd_reader(participant, topic::kJointCommand, qos.command, on_command, nullptr);
    gaze::dds::Writer<gaze_msgs_JointState> js_writer(participant, topic::kJointState, qos.joint_state);
    gaze::dds::Writer<gaze_msgs_ServoApply> apply_writer(participant, topic::kServoApply, qos.servo_apply);
    gaze::dds::Writer<gaze_msgs_ServiceHealth> health_writer(participant, topic::kHealth, qos.health);
    // The moving base (--base-motion): its writer, and the vision gateway's
    // truth for the time origin.
    std::unique_ptr<gaze::dds::Writer<gaze_msgs_BaseMotion>> bm_writer;
    std::unique_ptr<gaze::dds::Reader<gaze_msgs_TargetTruth>> truth_reader;
    std::unique_ptr<gaze::SimImu> imu;
    if (base) {
      bm_writer = std::make_unique<gaze::dds::Writer<gaze_msgs_BaseMotion>>(participant, topic::kBaseMotion, qos.base_motion);
      truth_reader = std::make_unique<gaze::dds::Reader<gaze_msgs_TargetTruth>>(participant, topic::kTruth, qos.truth);
      spdlog::info("moving base {}: published on {} every {} ms, {} ms late (sim_imu), gyro noise {} rad/s; time 0: the "
                   "vision gateway's epoch (waiting for {}){}",
                   base->name(), topic::kBaseMotion, cfg.sim_imu.period_s * 1e3, cfg.sim_imu.delay_s * 1e3,
                   cfg.sim_imu.gyro_noise_radps, topic::kTruth,
                   base_motion_stop_after_s > 0
                       ? fmt::format("; fault injection: nothing published after {:.3f} s", base_motion_stop_after_s)
                       : std::string());
    }
    int64_t base_epoch_rt = 0;  // realtime of the base's time 0 (0: not known yet)
    uint64_t bm_seq = 0, bm_withheld = 0;
    bool bm_stop_logged = false;
    gaze_msgs_TargetTruth truths[16];
    dds_sample_info_t truth_infos[16];
    gaze_msgs_BaseMotion bm_msg{};
    gaze::BaseMotion bm_sample;
    gaze::dds::ShutdownSignal shutdown(participant);
    StrengthCache strengths(cmd_reader);
    // Per head one controller per strength and per controller id (the
    // primary and its hot standbys differ in both): a second one is an intrusion.
    const int64_t lease_ns = gaze::dds::seconds_to_ns(cfg.services.dds.liveliness_lease_s);
    gaze::SoleSource by_strength(lease_ns), by_id(lease_ns);
    const gaze::SoleSource* intrusion = nullptr;
    const char* intrusion_role = "";
    int64_t intrusion_mono = 0;

    spdlog::info("backend {}, {} joints, servo period {} ms, joint state every {} ms, command max age {} ms, hand-over "
                 "after {} ms",
                 backend->name(), n, dt * 1e3, cfg.services.dds.joint_state_period_s * 1e3,
                 svc.command_max_age_s * 1e3, svc.handover_after_s * 1e3);

    const long js_every = std::max(1L, std::lround(cfg.services.dds.joint_state_period_s / dt));
    gaze_msgs_JointCommand cmds[8];
    dds_sample_info_t infos[8];
    gaze_msgs_ServoApply apply{};
    gaze_msgs_JointState js{};
    gaze_msgs_ServiceHealth health{};
    gaze::service::LogLimiter refuse_log, standby_log;  // a rogue publisher can send every millisecond: one line per second
    gaze::VecJ q = gaze::VecJ::Zero(n), qd = gaze::VecJ::Zero(n);
    int64_t state_stamp = 0;
    uint64_t js_seq = 0;
    long tick = 0;
    uint64_t skipped_seen = 0;
    int64_t prev_tick_rt = 0;
    gaze::servo::BackendStatus last_backend = gaze::servo::BackendStatus::kOk;
    int64_t next_health_ns = 0;
    // The board link in the health as one more "topic": its states, refusals
    // (every reason), silences, and 1 alive writer while it answers without a fault.
    gaze::dds::EntityCounters board_health;
    board_health.topic = backend->peer();
    std::vector<const gaze::dds::EntityCounters*> endpoints = {&cmd_reader.counters(), &js_writer.counters(),
                                                               &apply_writer.counters()};
    if (bm_writer) endpoints.push_back(&bm_writer->counters());
    if (!board_health.topic.empty()) endpoints.push_back(&board_health);
    auto update_board_health = [&](gaze::servo::BackendStatus bs) {
      const gaze::servo::BackendCounters& bc = backend->counters();
      board_health.samples.store(bc.states);
      board_health.rejected.store(bc.rejected());
      board_health.liveliness_lost.store(bc.silences);
      board_health.alive_writers.store(bs == gaze::servo::BackendStatus::kOk ? 1 : 0);
    };
    const int64_t end_mono = opt.duration_s > 0 ? monotonic_ns() + gaze::dds::seconds_to_ns(opt.duration_s) : INT64_MAX;
    auto publish_state = [&](gaze_msgs_ServoMode mode, uint64_t cmd_seq, uint32_t cmd_ctl) {
      std::memset(&js, 0, sizeof js);
      js.stamp_ns = state_stamp;
      js.seq = ++js_seq;
      js.n_joints = static_cast<uint32_t>(n);
      const gaze::VecJ& sent = core.output();
      for (int j = 0; j < n; ++j) {
        js.position_rad[j] = q[j];
        js.velocity_rad_s[j] = qd[j];
        js.command_rad_s[j] = sent[j];
      }
      js.mode = mode;
      js.applied_command_seq = cmd_seq;
      js.applied_controller_id = cmd_ctl;
      js.clock_steps_ns = core.clock_steps_ns();
      js_writer.write(js);
    };

    // The base's motion: the time origin from the vision gateway's truth
    // (every sample says it: stamp - trajectory time; a new origin, i.e. a
    // restarted vision gateway, restarts the IMU), then every sample the
    // simulated IMU delivers by now, stamped at its sampling instant.
    auto publish_base_motion = [&](int64_t now_rt) {
      for (;;) {
        const int k = truth_reader->take(truths, truth_infos, 16);
        for (int i = 0; i < k; ++i) {
          const int64_t origin = truths[i].stamp_ns - std::llround(truths[i].trajectory_time_s * 1e9);
          if (base_epoch_rt != 0 && std::llabs(origin - base_epoch_rt) <= 2000000LL) continue;
          spdlog::info("moving base {}: time origin {} ns from {} ({}), base time now {:.3f} s", base->name(), origin,
                       topic::kTruth, base_epoch_rt == 0 ? "the vision gateway's epoch" : "a new epoch: IMU restarted",
                       static_cast<double>(now_rt - origin) * 1e-9);
          base_epoch_rt = origin;
          imu = std::make_unique<gaze::SimImu>(*base, cfg.sim_imu);  // rare: a (re)start of the vision gateway
        }
        if (k < 16) break;
      }
      if (base_epoch_rt == 0) return;
      const double t = static_cast<double>(now_rt - base_epoch_rt) * 1e-9;
      if (t < 0.0) return;
      imu->capture_until(t);
      while (imu->deliver(t, bm_sample)) {
        if (base_motion_stop_after_s > 0 && bm_sample.t_s >= base_motion_stop_after_s) {
          ++bm_withheld;
          if (!bm_stop_logged) {
            spdlog::warn("moving base: fault injection: base-motion samples after {:.3f} s withheld (the stream stops, "
                         "the base keeps moving)",
                         base_motion_stop_after_s);
            bm_stop_logged = true;
          }
          continue;
        }
        bm_msg.stamp_ns = base_epoch_rt + std::llround(bm_sample.t_s * 1e9);
        bm_msg.seq = ++bm_seq;
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) bm_msg.orientation_wb[3 * r + c] = bm_sample.R_wb(r, c);
          bm_msg.position_m[r] = bm_sample.p_wb_m[r];
          bm_msg.angular_velocity_w_rad_s[r] = bm_sample.omega_w_radps[r];
          bm_msg.linear_velocity_w_m_s[r] = bm_sample.v_w_mps[r];
        }
        bm_msg.trajectory_time_s = bm_sample.t_s;
        bm_writer->write(bm_msg);
      }
    };

    backend->activate();
    gaze::service::SystemdNotifier sd;  // Type=notify: READY=1, then WATCHDOG=1 while the loop runs
    sd.ready(fmt::format("servo loop {} ms, backend {}", dt * 1e3, backend->name()));
    gaze::service::PeriodicTimer timer(dt);
    const int64_t period_ns = timer.period_ns();
    const int64_t on_arrival_min_wait_ns = gaze::dds::seconds_to_ns(svc.apply_on_arrival_min_wait_s);
    if (svc.apply_on_arrival) {
      spdlog::info("commands applied on arrival, between ticks, when the next tick is more than {:.3f} ms away "
                   "(servo_gateway.apply_on_arrival)",
                   svc.apply_on_arrival_min_wait_s * 1e3);
    }
    int64_t last_step_mono = 0;  // the instant of the core's last tick, regular (scheduled) or between [monotonic ns]
    // At most one tick between two regular ones (a flood of commands cannot
    // make the loop spin nor flood a board): the regular tick it preceded.
    int64_t between_before_tick = 0;
    uint64_t between_ticks = 0;  // commands applied on arrival

    // Commands: each one offered to the core, the refused ones recorded.
    // Returns how many were taken (to be applied if their writer owns the head).
    auto take_commands = [&](int64_t now, int64_t now_rt) {
      int taken = 0;
      for (;;) {
        const int k = cmd_reader.take(cmds, infos, 8);
        for (int i = 0; i < k; ++i) {
          const gaze_msgs_JointCommand& c = cmds[i];
          gaze::servo::CommandSample cs;
          cs.writer = infos[i].publication_handle;
          bool strength_known = false;
          cs.strength = strengths.get(infos[i].publication_handle, &strength_known);
          // Both judged on every sample (no short cut): each keeps its writers live.
          const bool same_strength = strength_known && by_strength.offer(cs.writer, static_cast<uint64_t>(cs.strength), now) ==
                                                           gaze::SoleSource::Verdict::kIntruder;
          const bool same_id = by_id.offer(cs.writer, c.controller_id, now) == gaze::SoleSource::Verdict::kIntruder;
          if (!intrusion && (same_strength || same_id)) {
            intrusion = same_strength ? &by_strength : &by_id;
            intrusion_role = same_strength ? "ownership strength" : "controller id";
            intrusion_mono = now;
            next_health_ns = 0;  // say so now
            spdlog::error("INTRUSION: a second controller commands this head with the same {} {} (robot id {}; writer "
                          "{:x}, the first {:x}; a hot standby has a lower strength and its own id): every command "
                          "refused, controlled stop, then exit with status 4",
                          intrusion_role, intrusion->intrusion_key(), participant.robot_id(), intrusion->intruder(),
                          intrusion->incumbent());
          }
          if (intrusion) {
            // No command of either is trusted any more: the stream goes stale and the head stops.
            cmd_reader.counters().rejected.fetch_add(1);
            continue;
          }
          cs.seq = c.seq;
          cs.controller_id = c.controller_id;
          cs.n_joints = c.n_joints;
          cs.velocity_radps = c.velocity_rad_s;
          cs.stamp_rt_ns = c.stamp_ns;
          cs.sender_clock_steps_ns = c.clock_steps_ns;
          const gaze::servo::OfferResult r = core.offer(cs, now, now_rt);
          if (r.writer_clock_step) {
            spdlog::warn("controller {}: its computer's realtime clock stepped by {:+.3f} ms (it says so in its commands): "
                         "taken out of its stamps, nothing refused",
                         c.controller_id, static_cast<double>(r.step_ns) * 1e-6);
          }
          if (r.verdict == gaze::servo::Verdict::kOk) {
            ++taken;
            continue;  // recorded when a tick uses it
          }
          std::memset(&apply, 0, sizeof apply);
          apply.command_seq = c.seq;
          apply.controller_id = c.controller_id;
          apply.command_stamp_ns = c.stamp_ns;
          apply.receive_time_ns = now_rt;
          apply.apply_time_ns = now_rt;
          apply.result = static_cast<gaze_msgs_ApplyResult>(r.verdict);
          apply_writer.write(apply);
          if (r.verdict == gaze::servo::Verdict::kStandby) {
            if (standby_log.allow(now)) {
              spdlog::debug("command seq {} of controller {}: standby ({}; {} more in the last second)", c.seq,
                            c.controller_id, r.why, standby_log.suppressed());
            }
            continue;
          }
          cmd_reader.counters().rejected.fetch_add(1);
          if (refuse_log.allow(now)) {
            spdlog::warn("command seq {} of controller {} refused: {} ({} joints, expected {}; {:.1f} ms above its transit "
                         "floor; {} more refused in the last second)",
                         c.seq, c.controller_id, r.why, c.n_joints, n, static_cast<double>(r.excess_ns) * 1e-6,
                         refuse_log.suppressed());
          }
        }
        if (k < 8) break;
      }
      return taken;
    };

    // After the core's tick (regular or between): the log, and the apply
    // record of the command it first used. tick_wait_ns(receive_rt): the
    // command's wait from its arrival to the next regular tick.
    auto after_tick = [&](const gaze::servo::TickOutput& o, int64_t now_rt, int64_t arrival_rt, auto tick_wait_ns) {
      if (o.owner_changed && o.owner_controller_id != 0) {
        if (o.previous_owner_controller_id != 0 && o.taken_by_strength) {
          spdlog::info("commands now from controller {} (stronger than controller {})", o.owner_controller_id,
                       o.previous_owner_controller_id);
        } else if (o.previous_owner_controller_id != 0) {
          spdlog::warn("commands now from controller {} (controller {} silent for more than {} ms)", o.owner_controller_id,
                       o.previous_owner_controller_id, svc.handover_after_s * 1e3);
        } else {
          spdlog::info("commands from controller {}", o.owner_controller_id);
        }
      }
      if (o.stop_began) spdlog::warn("controlled stop: {}", gaze::servo::to_string(o.cause));
      if (o.came_to_rest) {
        spdlog::info("stopped: all joints at rest {:.1f} ms after the stop began", static_cast<double>(o.stop_duration_ns) * 1e-6);
      }
      if (o.applied.valid) {
        std::memset(&apply, 0, sizeof apply);
        apply.command_seq = o.applied.seq;
        apply.controller_id = o.applied.controller_id;
        apply.command_stamp_ns = o.applied.stamp_rt_ns;
        // Taken now: its arrival; else (taken earlier, used again now) its take.
        apply.receive_time_ns = o.applied.rx_rt_ns == now_rt ? arrival_rt : o.applied.rx_rt_ns;
        apply.apply_time_ns = now_ns();
        apply.result = static_cast<gaze_msgs_ApplyResult>(o.applied.result);
        apply.tick_wait_ns = std::max<int64_t>(1, tick_wait_ns(apply.receive_time_ns));
        apply_writer.write(apply);
      }
    };
    // Its arrival: the newest one's, if it came since the last tick; else
    // (taken before its listener ran, which follows its insertion) now.
    auto arrival_since_last_tick = [&](int64_t now_rt) {
      const int64_t arrived = g_cmd_arrival_rt.load(std::memory_order_relaxed);
      const int64_t a = arrived >= prev_tick_rt ? std::min(now_rt, arrived) : now_rt;
      prev_tick_rt = now_rt;
      return a;
    };
    auto watch_clock = [&](int64_t m0, int64_t now_rt, int64_t now) {
      if (const int64_t step = core.watch_clock(m0, now_rt, now); step != 0) {
        spdlog::warn("this computer's realtime clock stepped by {:+.3f} ms: ages stay on the monotonic clock; the "
                     "step is taken out of the commands' transits and sent with the joint state",
                     static_cast<double>(step) * 1e-6);
      }
    };
    // The core's input at a tick, regular or between two, from the newest
    // backend state (read at the last regular tick). step_mono: this tick's
    // instant, for the ramp: the part of a period since the core's last tick
    // (after a tick between two: the rest of the period).
    auto tick_input = [&](int64_t now, int64_t now_rt, int64_t step_mono, uint64_t missed) {
      gaze::servo::TickInput ti;
      ti.mono_ns = now;
      ti.rt_ns = now_rt;
      // In a fault the board's state is fresh (and published, mode FAULT).
      ti.have_state = last_backend == gaze::servo::BackendStatus::kOk || last_backend == gaze::servo::BackendStatus::kFault;
      ti.q_rad = &q;
      ti.qd_radps = &qd;
      ti.alive_writers = cmd_reader.counters().alive_writers.load();
      ti.backend_fault = last_backend == gaze::servo::BackendStatus::kFault;
      ti.missed_ticks = missed;
      ti.ramp_fraction = last_step_mono == 0 ? 1.0 : static_cast<double>(step_mono - last_step_mono) / static_cast<double>(period_ns);
      return ti;
    };
    // A command that arrived between two ticks and would wait longer than
    // apply_on_arrival_min_wait_s for the next one: applied now, the core's
    // ramp and the simulated head's motion on the part of the period gone.
    auto apply_between_ticks = [&]() {
      const int64_t m0 = monotonic_ns();
      const int64_t now_rt = now_ns();
      const int64_t now = monotonic_ns();
      watch_clock(m0, now_rt, now);
      const int64_t arrival_rt = arrival_since_last_tick(now_rt);
      const int64_t next_tick = timer.next_tick_ns();
      // Taken as of the next regular tick (its age, on this process's
      // monotonic clock, counts from there, as for every command taken at a
      // tick): applying it early must not make it look older than a writer's
      // command taken at that tick. Otherwise, of a primary and a standby in
      // phase, the standby would look up to 1 ms fresher and take the head
      // when the primary is late by the hand-over time less 1 ms.
      // (Its transit floor uses the real arrival: now_rt.)
      if (take_commands(next_tick, now_rt) == 0 || last_step_mono == 0) return;  // nothing to apply (refused, standby)
      between_before_tick = next_tick;
      const int64_t period_start = next_tick - period_ns;
      const gaze::servo::TickOutput& o = core.tick(tick_input(now, now_rt, now, 0));
      backend->write_between(*o.velocity_radps, static_cast<double>(now - period_start) / static_cast<double>(period_ns));
      last_step_mono = now;
      if (o.applied.valid) ++between_ticks;
      after_tick(o, now_rt, arrival_rt, [&](int64_t rx_rt) { return (next_tick - now) + (now_rt - rx_rt); });
    };

    while (!shutdown.requested()) {
      if (svc.apply_on_arrival) {
        // Until the next tick; a command arriving meanwhile with more than the
        // minimum wait left before it is applied at once.
        bool between = false;
        while (g_cmd_wakeup.wait_until(timer.next_tick_ns())) {
          if (between_before_tick != timer.next_tick_ns() && timer.next_tick_ns() - monotonic_ns() > on_arrival_min_wait_ns) {
            between = true;
            break;
          }
        }
        if (between) {
          apply_between_ticks();
          continue;
        }
      }
      const int64_t tick_mono = timer.wait();
      g_cmd_wakeup.clear();  // what arrived so far is taken at this tick
      const int64_t m0 = monotonic_ns();
      const int64_t now_rt = now_ns();
      const int64_t now = monotonic_ns();
      if (now >= end_mono) break;
      sd.alive(now);
      watch_clock(m0, now_rt, now);
      // Ticks this loop did not run (this computer stalled): the head kept
      // moving meanwhile on what it was sent.
      const uint64_t missed_ticks = timer.skipped_ticks() - skipped_seen;
      skipped_seen = timer.skipped_ticks();
      const gaze::servo::BackendStatus bs = backend->read(q, qd, state_stamp);
      if (bs != last_backend) {
        if (bs == gaze::servo::BackendStatus::kOk) {
          spdlog::info("backend: state {} again", gaze::servo::to_string(bs));
        } else if (bs == gaze::servo::BackendStatus::kFault) {
          spdlog::error("backend: {} ({}): not commanding until it clears", gaze::servo::to_string(bs),
                        gaze::servo::fault_text(backend->fault_flags()));
        } else {
          spdlog::warn("backend: {}", gaze::servo::to_string(bs));
        }
        last_backend = bs;
      }

      const int64_t arrival_rt = arrival_since_last_tick(now_rt);
      // No alive command writer (DDS liveliness): the controllers seen so far
      // are gone; one that starts now is a restart, not an intrusion.
      if (cmd_reader.counters().alive_writers.load(std::memory_order_relaxed) == 0) {
        by_strength.forget_all();
        by_id.forget_all();
      }
      take_commands(now, now_rt);

      const gaze::servo::TickInput ti = tick_input(now, now_rt, tick_mono, missed_ticks);  // last_backend is bs now
      const gaze::servo::TickOutput& o = core.tick(ti);
      backend->write(*o.velocity_radps, missed_ticks + 1);
      last_step_mono = tick_mono;
      after_tick(o, now_rt, arrival_rt, [&](int64_t rx_rt) { return now_rt - rx_rt; });
      if (++tick % js_every == 0 && ti.have_state) {
        publish_state(static_cast<gaze_msgs_ServoMode>(o.mode), o.owner_active ? o.owner_seq : 0,
                      o.owner_active ? o.owner_controller_id : 0);
      }
      if (base) publish_base_motion(now_rt);
      if (now >= next_health_ns) {
        const auto& c = core.counters();
        char state[64];
        const unsigned long long board_rej = backend->counters().rejected();
        update_board_health(bs);
        if (intrusion) {
          std::snprintf(state, sizeof state, "INTRUSION 2 controllers, %s %llu; %s", intrusion_role,
                        static_cast<unsigned long long>(intrusion->intrusion_key()), gaze::servo::to_string(o.mode));
        } else if (bs == gaze::servo::BackendStatus::kFault) {
          std::snprintf(state, sizeof state, "FAULT board %s code %u rej %llu",
                        gaze::servo::fault_text(backend->fault_flags()), backend->fault_code(), board_rej);
        } else if (backend->silent_ns() > 0) {
          std::snprintf(state, sizeof state, "NO_BOARD_REPLY %.0f ms rej %llu %s",
                        static_cast<double>(backend->silent_ns()) * 1e-6, board_rej, backend->peer());
        } else {
          std::snprintf(state, sizeof state, "%s acc %llu stale %llu bad %llu stops %llu steps %llu",
                        gaze::servo::to_string(o.mode), static_cast<unsigned long long>(c.accepted),
                        static_cast<unsigned long long>(c.refused_stale),
                        static_cast<unsigned long long>(c.refused_invalid), static_cast<unsigned long long>(c.stops),
                        static_cast<unsigned long long>(c.local_clock_steps + c.writer_clock_steps));
        }
        gaze::dds::fill_health(health, "servo_gateway", 0, state, endpoints);
        health_writer.write(health);
        next_health_ns = now + 1000000000LL;
      }
      // Stopped for an intrusion: leave once at rest and the word is out.
      if (intrusion && core.at_rest() && now - intrusion_mono > 500000000LL) break;
    }
    sd.stopping("ramping the head to rest");
    // Shutting down: ramp the head to rest before leaving (bounded by 2 s),
    // publishing joint state all along, then leave the topic gracefully.
    const int64_t give_up = monotonic_ns() + 2000000000LL;
    while (!core.at_rest() && monotonic_ns() < give_up) {
      timer.wait();
      const gaze::servo::BackendStatus sbs = backend->read(q, qd, state_stamp);
      const bool have = sbs == gaze::servo::BackendStatus::kOk || sbs == gaze::servo::BackendStatus::kFault;
      backend->write(core.stop_tick(q), 1);
      if (++tick % js_every == 0 && have) publish_state(gaze_msgs_SERVO_STOPPING, 0, 0);
    }
    backend->deactivate();
    if (base) {
      spdlog::info("moving base {}: {} base-motion samples published{}", base->name(), bm_seq,
                   bm_withheld > 0 ? fmt::format(", {} withheld (--base-motion-stop-after)", bm_withheld) : std::string());
    }
    js_writer.close();
    cmd_reader.close();
    update_board_health(gaze::servo::BackendStatus::kNoStateYet);
    gaze::dds::fill_health(health, "servo_gateway", 0, intrusion ? "stopped: INTRUSION" : "stopped", endpoints);
    health_writer.write(health);
    const auto& c = core.counters();
    const auto& lc = core.limiter_counters();
    spdlog::info(
        "stopped: commands accepted {}, refused stale {}, refused invalid {}, standby {}; hand-overs {}; controlled stops {}; "
        "clock steps: this computer {}, senders {}; safety layer: velocity clamped {} ticks, position guarded {} ticks; "
        "skipped ticks {} (resumed from the measured state {} times), max wake-up lateness {:.2f} ms; applied on "
        "arrival, between ticks: {} commands",
        c.accepted, c.refused_stale, c.refused_invalid, c.standby, c.handovers, c.stops, c.local_clock_steps,
        c.writer_clock_steps, lc.velocity_clamped, lc.position_guarded, timer.skipped_ticks(), c.stalls_resumed,
        static_cast<double>(timer.max_lateness_ns()) * 1e-6, between_ticks);
    if (!board_health.topic.empty()) {
      const gaze::servo::BackendCounters& bc = backend->counters();
      spdlog::info("{}: states taken {}; refused: wrong sender {}, wrong version {}, wrong joint count {}, out of order {}, "
                   "malformed {}; silences {}; faults reported {}; commands not sent {}",
                   backend->peer(), bc.states, bc.rejected_sender, bc.rejected_version, bc.rejected_joint_count,
                   bc.rejected_out_of_order, bc.rejected_malformed, bc.silences, bc.faults, bc.send_errors);
    }
    if (intrusion) {
      spdlog::error("exiting with status 4: INTRUSION (two controllers with the same {} for robot id {})", intrusion_role,
                    participant.robot_id());
      return 4;
    }
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return 0;
}
