#include "gaze/servo_node.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace gaze::servo {

namespace {
// As the service's timers and QoS convert seconds (truncating), so that the
// node's period is the timer's to the nanosecond.
int64_t truncated_ns(double s) { return static_cast<int64_t>(s * 1e9); }
}  // namespace

ServoNodeParams servo_node_params(const GazeConfig& cfg) {
  const ServoGatewayConfig& s = cfg.services.servo;
  ServoNodeParams p;
  p.core.period_s = s.period_s;
  p.core.command_max_age_s = s.command_max_age_s;
  p.core.handover_after_s = s.handover_after_s;
  p.core.transit_excess_max_s = s.command_max_transit_excess_s;
  p.core.servo_lag_s = s.servo_lag_s;  // the servos' lag (the simulated head's, or the boards' as configured)
  p.liveliness_lease_s = cfg.services.dds.liveliness_lease_s;
  p.apply_on_arrival = s.apply_on_arrival;
  p.apply_on_arrival_min_wait_s = s.apply_on_arrival_min_wait_s;
  p.joint_state_period_s = cfg.services.dds.joint_state_period_s;
  p.intrusion_exit_after_s = s.intrusion_exit_after_s;
  return p;
}

ServoNode::ServoNode(const HeadModel& model, const VecJ& accel_max_radps2, const ServoNodeParams& p)
    : p_(p),
      core_(model, accel_max_radps2, p.core),
      by_strength_(truncated_ns(p.liveliness_lease_s)),
      by_id_(truncated_ns(p.liveliness_lease_s)),
      period_ns_(truncated_ns(p.core.period_s)),
      min_wait_ns_(truncated_ns(p.apply_on_arrival_min_wait_s)),
      intrusion_exit_after_ns_(truncated_ns(p.intrusion_exit_after_s)),
      js_every_(std::max(1L, std::lround(p.joint_state_period_s / p.core.period_s))) {}

bool ServoNode::applies_on_wake(int64_t next_tick_mono_ns, int64_t now_mono_ns) const {
  // At most one tick between two regular ones (a flood of commands cannot
  // make the loop spin nor flood a board); a short wait is left to the tick.
  return p_.apply_on_arrival && between_before_tick_ns_ != next_tick_mono_ns && next_tick_mono_ns - now_mono_ns > min_wait_ns_;
}

int64_t ServoNode::arrival_since_last_tick(int64_t now_rt_ns, int64_t newest_arrival_rt_ns) {
  // The newest one's, if it came since the last tick; else (taken before its
  // listener ran, which follows its insertion) now.
  const int64_t a = newest_arrival_rt_ns >= prev_tick_rt_ns_ ? std::min(now_rt_ns, newest_arrival_rt_ns) : now_rt_ns;
  prev_tick_rt_ns_ = now_rt_ns;
  return a;
}

void ServoNode::begin_tick(int64_t now_mono_ns, int64_t now_rt_ns, int64_t newest_arrival_rt_ns, int32_t alive_writers) {
  arrival_rt_ns_ = arrival_since_last_tick(now_rt_ns, newest_arrival_rt_ns);
  // No alive command writer (DDS liveliness): the controllers seen so far
  // are gone; one that starts now is a restart, not an intrusion.
  if (alive_writers == 0) {
    by_strength_.forget_all();
    by_id_.forget_all();
  }
  offer_mono_ns_ = now_mono_ns;
  offer_rt_ns_ = now_rt_ns;
  taken_ = 0;
}

void ServoNode::begin_between(int64_t next_tick_mono_ns, int64_t now_rt_ns, int64_t newest_arrival_rt_ns) {
  arrival_rt_ns_ = arrival_since_last_tick(now_rt_ns, newest_arrival_rt_ns);
  // Taken as of the next regular tick (its age, on this process's monotonic
  // clock, counts from there, as for every command taken at a tick):
  // applying it early must not make it look older than a writer's command
  // taken at that tick. Otherwise, of a primary and a standby in phase, the
  // standby would look up to 1 ms fresher and take the head when the
  // primary is late by the hand-over time less 1 ms. (Its transit floor
  // uses the real arrival: now_rt.)
  offer_mono_ns_ = next_tick_mono_ns;
  offer_rt_ns_ = now_rt_ns;
  taken_ = 0;
}

CommandOutcome ServoNode::offer(const CommandSample& c, bool strength_known) {
  CommandOutcome r;
  const int64_t now = offer_mono_ns_;
  // Both judged on every sample (no short cut): each keeps its writers live.
  const bool same_strength =
      strength_known && by_strength_.offer(c.writer, static_cast<uint64_t>(c.strength), now) == SoleSource::Verdict::kIntruder;
  const bool same_id = by_id_.offer(c.writer, c.controller_id, now) == SoleSource::Verdict::kIntruder;
  if (!intrusion_ && (same_strength || same_id)) {
    intrusion_ = same_strength ? &by_strength_ : &by_id_;
    intrusion_role_ = same_strength ? "ownership strength" : "controller id";
    intrusion_mono_ns_ = now;
    next_health_ns_ = 0;  // say so now
    r.intrusion_began = true;
  }
  if (intrusion_) {
    // No command of either is trusted any more: the stream goes stale and the head stops.
    r.refused_intrusion = true;
    return r;
  }
  r.offer = core_.offer(c, now, offer_rt_ns_);
  if (r.offer.verdict == Verdict::kOk) {
    ++taken_;
    r.taken = true;
    return r;  // recorded when a tick uses it
  }
  r.record = true;
  r.apply.command_seq = c.seq;
  r.apply.controller_id = c.controller_id;
  r.apply.command_stamp_ns = c.stamp_rt_ns;
  r.apply.receive_time_ns = offer_rt_ns_;
  r.apply.apply_time_ns = offer_rt_ns_;
  r.apply.result = r.offer.verdict;
  return r;
}

TickInput ServoNode::core_input(const NodeTickInput& in) const {
  TickInput ti;
  ti.mono_ns = in.mono_ns;
  ti.rt_ns = in.rt_ns;
  ti.have_state = in.have_state;
  ti.q_rad = in.q_rad;
  ti.qd_radps = in.qd_radps;
  ti.alive_writers = in.alive_writers;
  ti.backend_fault = in.backend_fault;
  ti.missed_ticks = in.missed_ticks;
  // The ramp: the part of a period since the core's last tick (after a tick
  // between two: the rest of the period).
  ti.ramp_fraction = last_step_mono_ns_ == 0
                         ? 1.0
                         : static_cast<double>(in.step_mono_ns - last_step_mono_ns_) / static_cast<double>(period_ns_);
  return ti;
}

void ServoNode::fill_record(const TickOutput& o, int64_t now_rt_ns, int64_t wait_base_ns) {
  if (!o.applied.valid) return;
  ApplyRecord& a = out_.apply;
  out_.record = true;
  a.command_seq = o.applied.seq;
  a.controller_id = o.applied.controller_id;
  a.command_stamp_ns = o.applied.stamp_rt_ns;
  // Taken now: its arrival; else (taken earlier, used again now) its take.
  a.receive_time_ns = o.applied.rx_rt_ns == now_rt_ns ? arrival_rt_ns_ : o.applied.rx_rt_ns;
  a.apply_time_ns = now_rt_ns;
  a.result = o.applied.result;
  a.tick_wait_ns = std::max<int64_t>(1, wait_base_ns + (now_rt_ns - a.receive_time_ns));
}

const NodeOutput& ServoNode::tick(const NodeTickInput& in) {
  out_ = NodeOutput{};
  const TickOutput& o = core_.tick(core_input(in));
  last_step_mono_ns_ = in.step_mono_ns;
  out_.tick = &o;
  fill_record(o, in.rt_ns, 0);
  if (++tick_count_ % js_every_ == 0 && in.have_state) {
    out_.publish_state = true;
    out_.state_mode = o.mode;
    out_.state_command_seq = o.owner_active ? o.owner_seq : 0;
    out_.state_controller_id = o.owner_active ? o.owner_controller_id : 0;
  }
  if (in.mono_ns >= next_health_ns_) {
    out_.health_due = true;
    next_health_ns_ = in.mono_ns + 1000000000LL;
  }
  // Stopped for an intrusion: leave once at rest and the word is out.
  out_.exit_requested = intrusion_ && core_.at_rest() && in.mono_ns - intrusion_mono_ns_ > intrusion_exit_after_ns_;
  return out_;
}

const NodeOutput* ServoNode::tick_between(const NodeTickInput& in) {
  if (taken_ == 0 || last_step_mono_ns_ == 0) return nullptr;  // nothing to apply (refused, standby)
  const int64_t next_tick = offer_mono_ns_;
  between_before_tick_ns_ = next_tick;
  out_ = NodeOutput{};
  NodeTickInput at = in;
  at.step_mono_ns = in.mono_ns;
  at.missed_ticks = 0;
  const TickOutput& o = core_.tick(core_input(at));
  const int64_t period_start = next_tick - period_ns_;
  out_.period_fraction = static_cast<double>(in.mono_ns - period_start) / static_cast<double>(period_ns_);
  last_step_mono_ns_ = in.mono_ns;
  out_.tick = &o;
  if (o.applied.valid) ++between_ticks_;
  fill_record(o, in.rt_ns, next_tick - in.mono_ns);
  return &out_;
}

const char* ServoNode::health_text(const BackendHealth& b) {
  const ServoCoreCounters& c = core_.counters();
  if (intrusion_) {
    std::snprintf(health_, sizeof health_, "INTRUSION 2 controllers, %s %llu; %s", intrusion_role_,
                  static_cast<unsigned long long>(intrusion_->intrusion_key()), to_string(core_.mode()));
  } else if (b.fault) {
    std::snprintf(health_, sizeof health_, "FAULT board %s code %u rej %llu", b.fault_text, b.fault_code, b.rejected);
  } else if (b.silent_ns > 0) {
    std::snprintf(health_, sizeof health_, "NO_BOARD_REPLY %.0f ms rej %llu %s", static_cast<double>(b.silent_ns) * 1e-6,
                  b.rejected, b.peer);
  } else {
    std::snprintf(health_, sizeof health_, "%s acc %llu stale %llu bad %llu stops %llu steps %llu", to_string(core_.mode()),
                  static_cast<unsigned long long>(c.accepted), static_cast<unsigned long long>(c.refused_stale),
                  static_cast<unsigned long long>(c.refused_invalid), static_cast<unsigned long long>(c.stops),
                  static_cast<unsigned long long>(c.local_clock_steps + c.writer_clock_steps));
  }
  return health_;
}

ShutdownStep ServoNode::shutdown_tick(bool have_state, const VecJ& q_rad) {
  ShutdownStep s;
  s.velocity_radps = &core_.stop_tick(q_rad);
  s.publish_state = ++tick_count_ % js_every_ == 0 && have_state;
  return s;
}

}  // namespace gaze::servo
