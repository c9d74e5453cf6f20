// The servo gateway's adapter: DDS, the backend and the clocks around the
// core's ServoNode (what the service is: servo_gateway.hpp).
#include "servo_gateway.hpp"

#include "gaze/dds/convert.hpp"
#include "gaze/dds/topics.hpp"

#include <spdlog/spdlog.h>

#include <atomic>
#include <climits>

namespace gaze::servo {

namespace {

using dds::now_ns;
using service::monotonic_ns;

// The arrival of the newest joint command (this computer's realtime clock),
// stamped in Cyclone's receive thread: the servo apply record's receive time,
// so that apply - receive is the command's wait for the tick (what the
// controller's ServoPhaseAligner steers; docs/TOPICS.md).
// With servo_gateway.apply_on_arrival the listener also wakes the loop,
// which applies the command at once when the next tick is not close.
std::atomic<int64_t> g_cmd_arrival_rt{0};
service::Wakeup g_cmd_wakeup;
void on_command(dds_entity_t, void*) {
  g_cmd_arrival_rt.store(now_ns(), std::memory_order_relaxed);
  g_cmd_wakeup.post();
}

}  // namespace

int32_t StrengthCache::get(dds_instance_handle_t w, bool* known) {
  *known = true;
  for (size_t i = 0; i < handle_.size(); ++i) {
    if (handle_[i] == w) return strength_[i];
  }
  const int32_t s = reader_.writer_strength(w);
  if (s < 0) {  // not known yet: ask again next time
    *known = false;
    return 0;
  }
  spdlog::info("command writer {:x}: ownership strength {}", w, s);
  handle_[next_] = w;
  strength_[next_] = s;
  next_ = (next_ + 1) % handle_.size();
  return s;
}

Gateway::Gateway(const GazeConfig& cfg, Backend& backend, ServoNode& node, dds::Participant& participant)
    : cfg_(cfg),
      svc_(cfg.services.servo),
      backend_(backend),
      node_(node),
      participant_(participant),
      qos_(dds::system_qos(cfg)),
      cmd_reader_(participant, dds::topic::kJointCommand, qos_.command, on_command, nullptr),
      js_writer_(participant, dds::topic::kJointState, qos_.joint_state),
      apply_writer_(participant, dds::topic::kServoApply, qos_.servo_apply),
      health_writer_(participant, dds::topic::kHealth, qos_.health),
      shutdown_(participant),
      strengths_(cmd_reader_) {
  const int n = cfg.head->dof();
  q_ = VecJ::Zero(n);
  qd_ = VecJ::Zero(n);
  board_health_.topic = backend.peer();
  endpoints_ = {&cmd_reader_.counters(), &js_writer_.counters(), &apply_writer_.counters()};
  if (!board_health_.topic.empty()) endpoints_.push_back(&board_health_);
  spdlog::info("backend {}, {} joints, servo period {} ms, joint state every {} ms, command max age {} ms, hand-over "
               "after {} ms",
               backend.name(), n, svc_.period_s * 1e3, cfg.services.dds.joint_state_period_s * 1e3,
               svc_.command_max_age_s * 1e3, svc_.handover_after_s * 1e3);
}

void Gateway::update_board_health(BackendStatus bs) {
  const BackendCounters& bc = backend_.counters();
  board_health_.samples.store(bc.states);
  board_health_.rejected.store(bc.rejected());
  board_health_.liveliness_lost.store(bc.silences);
  board_health_.alive_writers.store(bs == BackendStatus::kOk ? 1 : 0);
}

void Gateway::publish_state(Mode mode, uint64_t cmd_seq, uint32_t cmd_ctl) {
  dds::JointStateFields f;
  f.stamp_ns = state_stamp_;
  f.seq = ++js_seq_;
  f.q_rad = &q_;
  f.qd_radps = &qd_;
  f.command_radps = &node_.core().output();
  f.mode = mode;
  f.applied_command_seq = cmd_seq;
  f.applied_controller_id = cmd_ctl;
  f.clock_steps_ns = node_.core().clock_steps_ns();
  dds::joint_state_to_idl(f, js_);
  js_writer_.write(js_);
}

void Gateway::read_clocks(int64_t& now, int64_t& now_rt) {
  const int64_t m0 = monotonic_ns();
  now_rt = now_ns();
  now = monotonic_ns();
  watch_clock(m0, now_rt, now);
}

void Gateway::watch_clock(int64_t m0, int64_t now_rt, int64_t now) {
  if (const int64_t step = node_.watch_clock(m0, now_rt, now); step != 0) {
    spdlog::warn("this computer's realtime clock stepped by {:+.3f} ms: ages stay on the monotonic clock; the "
                 "step is taken out of the commands' transits and sent with the joint state",
                 static_cast<double>(step) * 1e-6);
  }
}

// Commands: each one offered to the node, the refused ones recorded.
// Returns how many were taken (to be applied if their writer owns the head).
int Gateway::take_commands() {
  int taken = 0;
  const int n = cfg_.head->dof();
  for (;;) {
    const int k = cmd_reader_.take(cmds_, infos_, 8);
    for (int i = 0; i < k; ++i) {
      const gaze_msgs_JointCommand& c = cmds_[i];
      CommandSample cs;
      cs.writer = infos_[i].publication_handle;
      bool strength_known = false;
      cs.strength = strengths_.get(infos_[i].publication_handle, &strength_known);
      cs.seq = c.seq;
      cs.controller_id = c.controller_id;
      cs.n_joints = c.n_joints;
      cs.velocity_radps = c.velocity_rad_s;
      cs.stamp_rt_ns = c.stamp_ns;
      cs.sender_clock_steps_ns = c.clock_steps_ns;
      const CommandOutcome r = node_.offer(cs, strength_known);
      if (r.intrusion_began) {
        const SoleSource& in = *node_.intrusion_tracker();
        spdlog::error("INTRUSION: a second controller commands this head with the same {} {} (robot id {}; writer "
                      "{:x}, the first {:x}; a hot standby has a lower strength and its own id): every command "
                      "refused, controlled stop, then exit with status 4",
                      node_.intrusion_role(), in.intrusion_key(), participant_.robot_id(), in.intruder(), in.incumbent());
      }
      if (r.refused_intrusion) {
        cmd_reader_.counters().rejected.fetch_add(1);
        continue;
      }
      if (r.offer.writer_clock_step) {
        spdlog::warn("controller {}: its computer's realtime clock stepped by {:+.3f} ms (it says so in its commands): "
                     "taken out of its stamps, nothing refused",
                     c.controller_id, static_cast<double>(r.offer.step_ns) * 1e-6);
      }
      if (r.taken) {
        ++taken;
        continue;  // recorded when a tick uses it
      }
      dds::servo_apply_to_idl(r.apply, apply_);
      apply_writer_.write(apply_);
      const int64_t now = node_.offer_mono_ns();
      if (r.offer.verdict == Verdict::kStandby) {
        if (standby_log_.allow(now)) {
          spdlog::debug("command seq {} of controller {}: standby ({}; {} more in the last second)", c.seq, c.controller_id,
                        r.offer.why, standby_log_.suppressed());
        }
        continue;
      }
      cmd_reader_.counters().rejected.fetch_add(1);
      if (refuse_log_.allow(now)) {
        spdlog::warn("command seq {} of controller {} refused: {} ({} joints, expected {}; {:.1f} ms above its transit "
                     "floor; {} more refused in the last second)",
                     c.seq, c.controller_id, r.offer.why, c.n_joints, n, static_cast<double>(r.offer.excess_ns) * 1e-6,
                     refuse_log_.suppressed());
      }
    }
    if (k < 8) break;
  }
  return taken;
}

// After the node's tick (regular or between): the log, and the apply record
// of the command it first used.
void Gateway::after_tick(const NodeOutput& out) {
  const TickOutput& o = *out.tick;
  if (o.owner_changed && o.owner_controller_id != 0) {
    if (o.previous_owner_controller_id != 0 && o.taken_by_strength) {
      spdlog::info("commands now from controller {} (stronger than controller {})", o.owner_controller_id,
                   o.previous_owner_controller_id);
    } else if (o.previous_owner_controller_id != 0) {
      spdlog::warn("commands now from controller {} (controller {} silent for more than {} ms)", o.owner_controller_id,
                   o.previous_owner_controller_id, svc_.handover_after_s * 1e3);
    } else {
      spdlog::info("commands from controller {}", o.owner_controller_id);
    }
  }
  if (o.stop_began) spdlog::warn("controlled stop: {}", to_string(o.cause));
  if (o.came_to_rest) {
    spdlog::info("stopped: all joints at rest {:.1f} ms after the stop began", static_cast<double>(o.stop_duration_ns) * 1e-6);
  }
  if (out.record) {
    ApplyRecord a = out.apply;
    a.apply_time_ns = now_ns();  // the latency chain ends as the record leaves
    dds::servo_apply_to_idl(a, apply_);
    apply_writer_.write(apply_);
  }
}

// The node's input at a tick, regular or between two, from the newest
// backend state (read at the last regular tick).
NodeTickInput Gateway::input(int64_t now, int64_t now_rt, int64_t step_mono, uint64_t missed) const {
  NodeTickInput in;
  in.mono_ns = now;
  in.rt_ns = now_rt;
  in.step_mono_ns = step_mono;
  // In a fault the board's state is fresh (and published, mode FAULT).
  in.have_state = last_backend_ == BackendStatus::kOk || last_backend_ == BackendStatus::kFault;
  in.backend_fault = last_backend_ == BackendStatus::kFault;
  in.q_rad = &q_;
  in.qd_radps = &qd_;
  in.alive_writers = cmd_reader_.counters().alive_writers.load();
  in.missed_ticks = missed;
  return in;
}

// A command that arrived between two ticks and would wait longer than
// apply_on_arrival_min_wait_s for the next one: applied now, the core's ramp
// and the simulated head's motion on the part of the period gone.
void Gateway::between_tick() {
  int64_t now = 0, now_rt = 0;
  read_clocks(now, now_rt);
  node_.begin_between(timer_->next_tick_ns(), now_rt, g_cmd_arrival_rt.load(std::memory_order_relaxed));
  take_commands();
  const NodeOutput* o = node_.tick_between(input(now, now_rt, now, 0));
  if (!o) return;
  backend_.write_between(*o->tick->velocity_radps, o->period_fraction);
  after_tick(*o);
}

void Gateway::publish_health(BackendStatus bs) {
  update_board_health(bs);
  BackendHealth b;
  b.fault = bs == BackendStatus::kFault;
  b.fault_text = fault_text(backend_.fault_flags());
  b.fault_code = backend_.fault_code();
  b.rejected = backend_.counters().rejected();
  b.silent_ns = backend_.silent_ns();
  b.peer = backend_.peer();
  dds::fill_health(health_, "servo_gateway", 0, node_.health_text(b), endpoints_);
  health_writer_.write(health_);
}

bool Gateway::regular_tick(int64_t tick_mono, int64_t end_mono) {
  const int64_t m0 = monotonic_ns();
  const int64_t now_rt = now_ns();
  const int64_t now = monotonic_ns();
  if (now >= end_mono) return false;
  sd_.alive(now);
  watch_clock(m0, now_rt, now);
  // Ticks this loop did not run (this computer stalled): the head kept
  // moving meanwhile on what it was sent.
  const uint64_t missed_ticks = timer_->skipped_ticks() - skipped_seen_;
  skipped_seen_ = timer_->skipped_ticks();
  const BackendStatus bs = backend_.read(q_, qd_, state_stamp_);
  if (bs != last_backend_) {
    if (bs == BackendStatus::kOk) {
      spdlog::info("backend: state {} again", to_string(bs));
    } else if (bs == BackendStatus::kFault) {
      spdlog::error("backend: {} ({}): not commanding until it clears", to_string(bs), fault_text(backend_.fault_flags()));
    } else {
      spdlog::warn("backend: {}", to_string(bs));
    }
    last_backend_ = bs;
  }
  node_.begin_tick(now, now_rt, g_cmd_arrival_rt.load(std::memory_order_relaxed),
                   static_cast<int32_t>(cmd_reader_.counters().alive_writers.load(std::memory_order_relaxed)));
  take_commands();
  const NodeOutput& o = node_.tick(input(now, now_rt, tick_mono, missed_ticks));
  backend_.write(*o.tick->velocity_radps, missed_ticks + 1);
  after_tick(o);
  if (o.publish_state) publish_state(o.state_mode, o.state_command_seq, o.state_controller_id);
  if (o.health_due) publish_health(bs);
  return !o.exit_requested;  // stopped for an intrusion: leave once at rest and the word is out
}

int Gateway::run(double duration_s) {
  const int64_t end_mono = duration_s > 0 ? monotonic_ns() + dds::seconds_to_ns(duration_s) : INT64_MAX;
  backend_.activate();
  sd_.ready(fmt::format("servo loop {} ms, backend {}", svc_.period_s * 1e3, backend_.name()));  // Type=notify
  timer_.emplace(svc_.period_s);
  if (svc_.apply_on_arrival) {
    spdlog::info("commands applied on arrival, between ticks, when the next tick is more than {:.3f} ms away "
                 "(servo_gateway.apply_on_arrival)",
                 svc_.apply_on_arrival_min_wait_s * 1e3);
  }
  while (!shutdown_.requested()) {
    if (node_.apply_on_arrival()) {
      // Until the next tick; a command arriving meanwhile with more than the
      // minimum wait left before it is applied at once.
      bool between = false;
      while (g_cmd_wakeup.wait_until(timer_->next_tick_ns())) {
        if (node_.applies_on_wake(timer_->next_tick_ns(), monotonic_ns())) {
          between = true;
          break;
        }
      }
      if (between) {
        between_tick();
        continue;
      }
    }
    const int64_t tick_mono = timer_->wait();
    g_cmd_wakeup.clear();  // what arrived so far is taken at this tick
    if (!regular_tick(tick_mono, end_mono)) break;
  }
  shutdown_and_report();
  return node_.exit_status();
}

// Shutting down: ramp the head to rest before leaving (bounded by 2 s),
// publishing joint state all along, then leave the topic gracefully.
void Gateway::shutdown_and_report() {
  sd_.stopping("ramping the head to rest");
  const int64_t give_up = monotonic_ns() + ServoNode::kShutdownRampMaxNs;
  while (!node_.at_rest() && monotonic_ns() < give_up) {
    timer_->wait();
    const BackendStatus sbs = backend_.read(q_, qd_, state_stamp_);
    const bool have = sbs == BackendStatus::kOk || sbs == BackendStatus::kFault;
    const ShutdownStep s = node_.shutdown_tick(have, q_);
    backend_.write(*s.velocity_radps, 1);
    if (s.publish_state) publish_state(Mode::kStopping, 0, 0);
  }
  backend_.deactivate();
  js_writer_.close();
  cmd_reader_.close();
  update_board_health(BackendStatus::kNoStateYet);
  dds::fill_health(health_, "servo_gateway", 0, node_.final_health_text(), endpoints_);
  health_writer_.write(health_);
  const ServoCoreCounters& c = node_.core().counters();
  const ServoLimiterCounters& lc = node_.core().limiter_counters();
  spdlog::info(
      "stopped: commands accepted {}, refused stale {}, refused invalid {}, standby {}; hand-overs {}; controlled stops {}; "
      "clock steps: this computer {}, senders {}; safety layer: velocity clamped {} ticks, position guarded {} ticks; "
      "skipped ticks {} (resumed from the measured state {} times), max wake-up lateness {:.2f} ms; applied on "
      "arrival, between ticks: {} commands",
      c.accepted, c.refused_stale, c.refused_invalid, c.standby, c.handovers, c.stops, c.local_clock_steps,
      c.writer_clock_steps, lc.velocity_clamped, lc.position_guarded, timer_->skipped_ticks(), c.stalls_resumed,
      static_cast<double>(timer_->max_lateness_ns()) * 1e-6, node_.between_ticks());
  if (!board_health_.topic.empty()) {
    const BackendCounters& bc = backend_.counters();
    spdlog::info("{}: states taken {}; refused: wrong sender {}, wrong version {}, wrong joint count {}, out of order {}, "
                 "malformed {}; silences {}; faults reported {}; commands not sent {}",
                 backend_.peer(), bc.states, bc.rejected_sender, bc.rejected_version, bc.rejected_joint_count,
                 bc.rejected_out_of_order, bc.rejected_malformed, bc.silences, bc.faults, bc.send_errors);
  }
  if (node_.intrusion_tracker()) {
    spdlog::error("exiting with status 4: INTRUSION (two controllers with the same {} for robot id {})", node_.intrusion_role(),
                  participant_.robot_id());
  }
}

}  // namespace gaze::servo
