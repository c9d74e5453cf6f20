// servo_gateway: the 1 kHz servo loop behind DDS.
//
// Every servo period (1 ms, sim_head.servo_period_s) on absolute-time sleeps
// (SCHED_FIFO + mlockall when allowed): takes the newest joint velocity
// command, checks it, passes it through its own safety layer
// (gaze::ServoLimiter: velocity clamp, stopping distance to every position
// limit, acceleration ramp) whatever it is sent, drives the backend (the
// simulated head by default, or UDP servo boards) and publishes joint state.
//
// Topics (QoS: gaze::dds::system_qos, docs/TOPICS.md):
//   reads  gaze/joint_command  JointCommand  30 ms  best effort, keep last 1, deadline 1.5 x T, liveliness
//                                                   100 ms, lifespan 45 ms, exclusive ownership
//   writes gaze/joint_state    JointState    5 ms   best effort, deadline 1.5 x T, liveliness 100 ms
//   writes gaze/servo_apply    ServoApply    30 ms  reliable (one per command: the latency chain)
//   writes gaze/health         ServiceHealth 1 s    reliable, transient local
// Failure reactions:
//   command stale: no new command for servo_gateway.command_max_age_s, or no
//     alive command writer (liveliness lease), or older than that on arrival
//     (lifespan and own check)       -> controlled stop: every joint ramps to
//                                       zero within its acceleration limit;
//                                       never holds a last velocity
//   bad command (wrong joint count, not finite, seq going back or repeating,
//     stamp in the future)           -> refused, counted, the previous command ages out
//   a second controller's command within one control period of the active
//     controller's last one (exclusive ownership flipped twice, e.g. while
//     this process stalled)           -> not applied, counted: never two
//                                       owners' commands in one cycle
//   absurd command (too fast, toward a limit)
//                                    -> clamped by the safety layer, counted
//   backend without state (udp)      -> no joint state published (the controller
//                                       sees the deadline and sends no motion)
//   this loop stalled (late wake-up)  -> skipped ticks counted; the simulated head
//                                       integrates them (a real head keeps moving)
#include "backend.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/servo_limiter.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <array>
#include <cmath>
#include <cstring>

namespace {

using gaze::dds::now_ns;

const char* mode_name(gaze_msgs_ServoMode m) {
  switch (m) {
    case gaze_msgs_SERVO_IDLE: return "IDLE";
    case gaze_msgs_SERVO_TRACKING: return "TRACKING";
    case gaze_msgs_SERVO_STOPPING: return "STOPPING";
    case gaze_msgs_SERVO_FAULT: return "FAULT";
  }
  return "?";
}

// The last sequence number seen from each command writer (a DDS publication:
// a controller process). Keyed by the writer, not the controller id, so that
// a restarted controller (a new writer, counting from 1 again) is accepted at
// once while a writer's own sequence must increase.
struct SeqBook {
  std::array<dds_instance_handle_t, 8> writer{};
  std::array<uint64_t, 8> seq{};
  size_t next = 0;
  /// True if seq is newer than this writer's last one; records it.
  bool accept(dds_instance_handle_t w, uint64_t s) {
    for (size_t i = 0; i < writer.size(); ++i) {
      if (writer[i] == w && w != 0) {
        if (s <= seq[i]) return false;
        seq[i] = s;
        return true;
      }
    }
    writer[next] = w;
    seq[next] = s;
    next = (next + 1) % writer.size();
    return true;
  }
};

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"servo_gateway: the 1 kHz servo loop of the distributed gaze controller, with its own safety layer"};
  gaze::service::LoopOptions opt;
  opt.config_path = std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml";
  std::string backend_name;
  app.add_option("--backend", backend_name, "sim|udp (default: servo_gateway.backend)")
      ->check(CLI::IsMember({"sim", "udp"}));
  gaze::service::add_loop_options(app, opt);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("servo_gateway", opt.log_level);
  gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.config_path);
  auto& svc = cfg.services.servo;
  if (!backend_name.empty()) svc.backend = backend_name;
  const gaze::HeadModel& model = *cfg.head;
  const int n = model.dof();
  const double dt = cfg.sim_head.servo_period_s;

  try {
    std::unique_ptr<gaze::servo::Backend> backend =
        svc.backend == "udp" ? gaze::servo::make_udp_backend(model, svc.board_address, svc.board_port, svc.local_port,
                                                             5.0 * dt + 0.005)
                             : gaze::servo::make_sim_backend(model, cfg.sim_head);
    gaze::ServoLimiter limiter(model, cfg.sim_head.accel_max_radps2, dt);

    // Real-time first: Cyclone's receive and event threads, created with the
    // participant, inherit the policy, so that a reader's deadline and lease
    // checks are not starved while the loop itself runs SCHED_FIFO.
    const std::string rt = gaze::service::apply_realtime(opt, svc.sched_fifo_priority, svc.lock_memory);
    spdlog::info("scheduling: {}", rt);
    gaze::dds::Participant participant("servo_gateway", cfg.services.dds.domain_id);
    const gaze::dds::SystemQos qos = gaze::dds::system_qos(cfg);
    namespace topic = gaze::dds::topic;
    gaze::dds::Reader<gaze_msgs_JointCommand> cmd_reader(participant, topic::kJointCommand, qos.command);
    gaze::dds::Writer<gaze_msgs_JointState> js_writer(participant, topic::kJointState, qos.joint_state);
    gaze::dds::Writer<gaze_msgs_ServoApply> apply_writer(participant, topic::kServoApply, qos.servo_apply);
    gaze::dds::Writer<gaze_msgs_ServiceHealth> health_writer(participant, topic::kHealth, qos.health);
    gaze::dds::ShutdownSignal shutdown(participant);

    spdlog::info("backend {}, {} joints, servo period {} ms, joint state every {} ms, command max age {} ms",
                 backend->name(), n, dt * 1e3, cfg.services.dds.joint_state_period_s * 1e3,
                 svc.command_max_age_s * 1e3);

    const int64_t max_age_ns = gaze::dds::seconds_to_ns(svc.command_max_age_s);
    const int64_t max_future_ns = 5000000;  // 5 ms: clock offset tolerated between computers
    // A hand-over to another controller only after the active one has been
    // silent for a control period: DDS exclusive ownership can flip back and
    // forth around a stall of this process (the owner's lease seems to expire),
    // and two owners' commands must never be applied in one cycle.
    const int64_t handover_ns = gaze::dds::seconds_to_ns(cfg.control_period_s);
    const long js_every = std::max(1L, std::lround(cfg.services.dds.joint_state_period_s / dt));
    gaze_msgs_JointCommand cmds[8];
    dds_sample_info_t infos[8];
    gaze_msgs_JointCommand active{};
    bool have_active = false;
    int64_t active_rx_ns = 0;
    bool pending_apply = false;
    gaze_msgs_ServoApply apply{};
    gaze_msgs_JointState js{};
    gaze_msgs_ServiceHealth health{};
    SeqBook seqs;
    gaze::service::LogLimiter refuse_log;  // a rogue publisher can send every millisecond: one line per second
    gaze::VecJ q = gaze::VecJ::Zero(n), qd = gaze::VecJ::Zero(n), request = gaze::VecJ::Zero(n);
    int64_t state_stamp = 0;
    bool have_state = false;
    gaze_msgs_ServoMode mode = gaze_msgs_SERVO_IDLE;
    uint64_t refused_stale = 0, refused_invalid = 0, refused_handover = 0, accepted = 0, stops = 0, js_seq = 0;
    int64_t stop_began_ns = 0;
    long tick = 0;
    uint64_t skipped_seen = 0;
    int64_t next_health_ns = 0;
    const std::vector<const gaze::dds::EntityCounters*> endpoints = {&cmd_reader.counters(), &js_writer.counters(),
                                                                     &apply_writer.counters()};
    const int64_t end_ns = opt.duration_s > 0 ? now_ns() + gaze::dds::seconds_to_ns(opt.duration_s) : INT64_MAX;

    gaze::service::PeriodicTimer timer(dt);
    while (!shutdown.requested()) {
      timer.wait();
      const int64_t now = now_ns();
      if (now >= end_ns) break;
      // Ticks this loop did not run (this computer stalled): the real head kept
      // moving meanwhile, so the simulated one catches up on them below.
      const uint64_t missed_ticks = timer.skipped_ticks() - skipped_seen;
      skipped_seen = timer.skipped_ticks();
      have_state = backend->state(q, qd, state_stamp);

      // Commands: validate each; the newest valid one becomes active.
      for (;;) {
        const int k = cmd_reader.take(cmds, infos, 8);
        for (int i = 0; i < k; ++i) {
          const gaze_msgs_JointCommand& c = cmds[i];
          std::memset(&apply, 0, sizeof apply);
          apply.command_seq = c.seq;
          apply.controller_id = c.controller_id;
          apply.command_stamp_ns = c.stamp_ns;
          apply.receive_time_ns = now;
          bool ok = c.n_joints == static_cast<uint32_t>(n);
          for (int j = 0; ok && j < n; ++j) ok = std::isfinite(c.velocity_rad_s[j]);
          ok = ok && seqs.accept(infos[i].publication_handle, c.seq);
          const bool fresh = now - c.stamp_ns <= max_age_ns && c.stamp_ns <= now + max_future_ns;
          if (!ok) {
            ++refused_invalid;
            cmd_reader.counters().rejected.fetch_add(1);
            apply.result = gaze_msgs_APPLY_REFUSED_INVALID;
            apply.apply_time_ns = now;
            apply_writer.write(apply);
            if (refuse_log.allow(now))
              spdlog::warn("command seq {} from controller {} refused: {} joints (expected {}), not finite, or seq not increasing "
                           "({} more refused in the last second)",
                           c.seq, c.controller_id, c.n_joints, n, refuse_log.suppressed());
          } else if (!fresh) {
            ++refused_stale;
            cmd_reader.counters().rejected.fetch_add(1);
            apply.result = gaze_msgs_APPLY_REFUSED_STALE;
            apply.apply_time_ns = now;
            apply_writer.write(apply);
            if (refuse_log.allow(now))
              spdlog::warn("command seq {} from controller {} refused: stamped {:.1f} ms from now ({} more refused in the last second)",
                           c.seq, c.controller_id, static_cast<double>(c.stamp_ns - now) * 1e-6, refuse_log.suppressed());
          } else if (have_active && active.controller_id != c.controller_id && now - active_rx_ns < handover_ns) {
            ++refused_handover;
            if (refuse_log.allow(now))
              spdlog::warn("command seq {} from controller {} not applied: controller {} commanded {:.1f} ms ago (less than a "
                           "control period; {} more refused in the last second)",
                           c.seq, c.controller_id, active.controller_id, static_cast<double>(now - active_rx_ns) * 1e-6,
                           refuse_log.suppressed());
          } else {
            if (have_active && active.controller_id != c.controller_id) {
              spdlog::info("commands now from controller {} (was {})", c.controller_id, active.controller_id);
            }
            active = c;
            have_active = true;
            active_rx_ns = now;
            pending_apply = true;
            ++accepted;
          }
        }
        if (k < 8) break;
      }

      const bool stale = !have_active || now - active_rx_ns > max_age_ns ||
                         cmd_reader.counters().alive_writers.load() == 0 || !have_state;
      const uint64_t clamped_before = limiter.counters().velocity_clamped + limiter.counters().position_guarded;
      if (stale) {
        limiter.stop(q);
        if (mode == gaze_msgs_SERVO_TRACKING) {
          mode = gaze_msgs_SERVO_STOPPING;
          stop_began_ns = now;
          ++stops;
          spdlog::warn("command stream stale ({}): controlled stop",
                       !have_state ? "no joint state from the backend"
                       : cmd_reader.counters().alive_writers.load() == 0
                           ? "no alive controller (liveliness)"
                           : "no new command for more than command_max_age_s");
        }
        if (mode == gaze_msgs_SERVO_STOPPING && limiter.stopped()) {
          mode = gaze_msgs_SERVO_IDLE;
          spdlog::info("stopped: all joints at rest {:.1f} ms after the stop began",
                       static_cast<double>(now - stop_began_ns) * 1e-6);
        }
        have_active = have_active && now - active_rx_ns <= max_age_ns;
      } else {
        for (int j = 0; j < n; ++j) request[j] = active.velocity_rad_s[j];
        limiter.step(request, q);
        if (mode != gaze_msgs_SERVO_TRACKING) spdlog::info("tracking commands of controller {}", active.controller_id);
        mode = gaze_msgs_SERVO_TRACKING;
      }
      backend->command(limiter.output());
      backend->tick();
      for (uint64_t k = 0; k < missed_ticks && k < 1000; ++k) {
        // The ticks that were skipped: the same request through the limiter
        // (ramps and limit guards stay per tick), the head integrates them.
        backend->state(q, qd, state_stamp);
        backend->command(stale ? limiter.stop(q) : limiter.step(request, q));
        backend->tick();
      }
      if (pending_apply) {
        std::memset(&apply, 0, sizeof apply);
        apply.command_seq = active.seq;
        apply.controller_id = active.controller_id;
        apply.command_stamp_ns = active.stamp_ns;
        apply.receive_time_ns = active_rx_ns;
        apply.apply_time_ns = now_ns();
        const uint64_t clamped_after = limiter.counters().velocity_clamped + limiter.counters().position_guarded;
        apply.result = clamped_after != clamped_before ? gaze_msgs_APPLY_CLAMPED : gaze_msgs_APPLY_OK;
        apply_writer.write(apply);
        pending_apply = false;
      }

      if (++tick % js_every == 0 && have_state) {
        std::memset(&js, 0, sizeof js);
        js.stamp_ns = state_stamp;
        js.seq = ++js_seq;
        js.n_joints = static_cast<uint32_t>(n);
        for (int j = 0; j < n; ++j) {
          js.position_rad[j] = q[j];
          js.velocity_rad_s[j] = qd[j];
        }
        js.mode = mode;
        js.applied_command_seq = have_active ? active.seq : 0;
        js.applied_controller_id = have_active ? active.controller_id : 0;
        js_writer.write(js);
      }
      if (now >= next_health_ns) {
        char state[64];
        std::snprintf(state, sizeof state, "%s acc %llu stale %llu bad %llu stops %llu", mode_name(mode),
                      static_cast<unsigned long long>(accepted), static_cast<unsigned long long>(refused_stale),
                      static_cast<unsigned long long>(refused_invalid), static_cast<unsigned long long>(stops));
        gaze::dds::fill_health(health, "servo_gateway", 0, state, endpoints);
        health_writer.write(health);
        next_health_ns = now + 1000000000LL;
      }
    }
    // Shutting down: ramp the head to rest before leaving (bounded by 2 s),
    // publishing joint state all along, then leave the topic gracefully.
    const int64_t give_up = now_ns() + 2000000000LL;
    while (!limiter.stopped() && now_ns() < give_up) {
      timer.wait();
      backend->state(q, qd, state_stamp);
      backend->command(limiter.stop(q));
      backend->tick();
      if (++tick % js_every == 0) {
        js.stamp_ns = now_ns();
        js.seq = ++js_seq;
        for (int j = 0; j < n; ++j) {
          js.position_rad[j] = q[j];
          js.velocity_rad_s[j] = qd[j];
        }
        js.mode = gaze_msgs_SERVO_STOPPING;
        js_writer.write(js);
      }
    }
    js_writer.close();
    cmd_reader.close();
    gaze::dds::fill_health(health, "servo_gateway", 0, "stopped", endpoints);
    health_writer.write(health);
    const auto& lc = limiter.counters();
    spdlog::info(
        "stopped: commands accepted {}, refused stale {}, refused invalid {}, held back at a hand-over {}; controlled stops {}; safety layer: "
        "velocity clamped {} ticks, position guarded {} ticks; skipped ticks {}, max wake-up lateness {:.2f} ms",
        accepted, refused_stale, refused_invalid, refused_handover, stops, lc.velocity_clamped, lc.position_guarded,
        timer.skipped_ticks(), static_cast<double>(timer.max_lateness_ns()) * 1e-6);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return 0;
}
