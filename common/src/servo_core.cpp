#include "gaze/servo_core.hpp"

#include <cmath>
#include <stdexcept>

namespace gaze::servo {

const char* to_string(Mode m) {
  switch (m) {
    case Mode::kIdle: return "IDLE";
    case Mode::kTracking: return "TRACKING";
    case Mode::kStopping: return "STOPPING";
    case Mode::kFault: return "FAULT";
  }
  return "UNKNOWN";
}

const char* to_string(Verdict v) {
  switch (v) {
    case Verdict::kOk: return "OK";
    case Verdict::kClamped: return "CLAMPED";
    case Verdict::kRefusedStale: return "REFUSED_STALE";
    case Verdict::kRefusedInvalid: return "REFUSED_INVALID";
    case Verdict::kStandby: return "STANDBY";
  }
  return "UNKNOWN";
}

const char* to_string(StopCause c) {
  switch (c) {
    case StopCause::kNone: return "none";
    case StopCause::kNoCommand: return "no command yet";
    case StopCause::kCommandTimeout: return "no new command for more than command_max_age_s";
    case StopCause::kNoAliveWriter: return "no alive controller (liveliness)";
    case StopCause::kNoState: return "no joint state from the backend";
    case StopCause::kBackendFault: return "the backend reports a fault";
  }
  return "unknown";
}

const char* mode_name(uint32_t mode) { return mode <= 3 ? to_string(static_cast<Mode>(mode)) : "UNKNOWN"; }
const char* verdict_name(uint32_t verdict) { return verdict <= 4 ? to_string(static_cast<Verdict>(verdict)) : "UNKNOWN"; }

namespace {
int64_t to_ns(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }
}  // namespace

ServoCore::ServoCore(const HeadModel& model, const VecJ& accel_max_radps2, const ServoCoreParams& p)
    : p_(p),
      n_(model.dof()),
      max_age_ns_(to_ns(p.command_max_age_s)),
      handover_ns_(to_ns(p.handover_after_s)),
      limiter_(model, accel_max_radps2, p.period_s, 0.005, p.servo_lag_s),
      clock_(to_ns(p.clock_step_threshold_s)) {
  if (n_ > kMaxJoints) throw std::invalid_argument("ServoCore: at most 8 joints");
  if (!(p.command_max_age_s > 0.0) || !(p.handover_after_s > 0.0) || !(p.transit_excess_max_s > 0.0)) {
    throw std::invalid_argument("ServoCore: command_max_age_s, handover_after_s and transit_excess_max_s must be positive");
  }
  if (p.handover_after_s >= p.command_max_age_s) {
    throw std::invalid_argument("ServoCore: handover_after_s must be below command_max_age_s (a standby takes over before the stop)");
  }
  tp_.excess_max_ns = to_ns(p.transit_excess_max_s);
  tp_.confirm = 0;           // step-free transits: late stays late
  tp_.forget_per_s = 1e-4;   // only the clocks' frequency drift
  for (Slot& s : slots_) s.transit = TransitTracker(tp_);
  request_ = VecJ::Zero(n_);
  zero_ = VecJ::Zero(n_);
  last_q_ = VecJ::Zero(n_);
  for (int j = 0; j < n_; ++j) last_q_[j] = model.joint(j).centre_rad();
  out_.velocity_radps = &limiter_.output();
}

int64_t ServoCore::watch_clock(int64_t mono_before_ns, int64_t rt_ns, int64_t mono_after_ns) {
  const int64_t step = clock_.check(mono_before_ns, rt_ns, mono_after_ns);
  if (step != 0) {
    ++counters_.local_clock_steps;
    counters_.last_local_step_ns = step;
  }
  return step;
}

ServoCore::Slot* ServoCore::slot_for(uint64_t writer) {
  for (Slot& s : slots_) {
    if (s.writer == writer && writer != 0) return &s;
  }
  // A new writer: a free slot, else the one silent the longest.
  Slot* pick = nullptr;
  for (Slot& s : slots_) {
    if (s.writer == 0) {
      pick = &s;
      break;
    }
  }
  if (!pick) {
    pick = &slots_[static_cast<size_t>(next_slot_)];
    next_slot_ = (next_slot_ + 1) % kMaxWriters;
    if (pick == owner_) {
      pick = &slots_[static_cast<size_t>(next_slot_)];
      next_slot_ = (next_slot_ + 1) % kMaxWriters;
    }
  }
  *pick = Slot{};
  pick->transit = TransitTracker(tp_);
  pick->writer = writer;
  return pick;
}

OfferResult ServoCore::offer(const CommandSample& c, int64_t mono_ns, int64_t rt_ns) {
  OfferResult r;
  bool ok = c.n_joints == static_cast<uint32_t>(n_) && c.velocity_radps != nullptr;
  for (int j = 0; ok && j < n_; ++j) ok = std::isfinite(c.velocity_radps[j]);
  if (!ok) {
    ++counters_.refused_invalid;
    r.verdict = Verdict::kRefusedInvalid;
    r.why = c.n_joints != static_cast<uint32_t>(n_) ? "wrong joint count" : "not finite";
    return r;
  }
  if (!seqs_.accept(c.writer, c.seq)) {
    ++counters_.refused_invalid;
    r.verdict = Verdict::kRefusedInvalid;
    r.why = "sequence number not increasing for its writer";
    return r;
  }
  Slot* s = slot_for(c.writer);
  if (s->transit.primed() && c.sender_clock_steps_ns != s->sender_steps_ns) {
    r.writer_clock_step = true;
    r.step_ns = c.sender_clock_steps_ns - s->sender_steps_ns;
    ++counters_.writer_clock_steps;
    counters_.last_writer_step_ns = r.step_ns;
  }
  s->sender_steps_ns = c.sender_clock_steps_ns;
  // Step-free transit: both clocks' steps taken out.
  const int64_t transit = (rt_ns - clock_.total_ns()) - (c.stamp_rt_ns - c.sender_clock_steps_ns);
  const TransitVerdict tv = s->transit.observe(transit, mono_ns);
  r.excess_ns = s->transit.excess_ns();
  if (tv != TransitVerdict::kOnTime) {
    ++counters_.refused_stale;
    r.verdict = Verdict::kRefusedStale;
    r.why = tv == TransitVerdict::kLate ? "arrived late (above its writer's transit floor by more than transit_excess_max_s)"
                                        : "stamped ahead of any possible transit (more than transit_excess_max_s below its writer's floor)";
    return r;
  }
  s->strength = c.strength;
  s->controller_id = c.controller_id;
  s->seq = c.seq;
  for (int j = 0; j < n_; ++j) s->v[static_cast<size_t>(j)] = c.velocity_radps[j];
  s->stamp_rt_ns = c.stamp_rt_ns;
  s->rx_mono_ns = mono_ns;
  s->rx_rt_ns = rt_ns;
  s->has_command = true;
  s->pending = true;
  ++counters_.accepted;
  // Ownership: the owner's own command; a stronger writer takes over at
  // once; a weaker or equal one waits (recorded as standby) unless the
  // owner has been silent for the hand-over time.
  if (s == owner_) return r;
  if (!may_take(c.strength, mono_ns)) {
    ++counters_.standby;
    r.verdict = Verdict::kStandby;
    r.why = "a stronger controller owns the head";
    s->pending = false;
    return r;
  }
  // Taken over at the tick (take_ownership), where the change is reported.
  return r;
}

ServoCore::Slot* ServoCore::best_other(const Slot* except, int64_t mono_ns, int64_t max_age_ns) {
  Slot* best = nullptr;
  for (Slot& s : slots_) {
    if (&s == except || !s.has_command || s.writer == 0 || age_ns(s, mono_ns) > max_age_ns) continue;
    if (!best || s.strength > best->strength || (s.strength == best->strength && s.rx_mono_ns > best->rx_mono_ns)) best = &s;
  }
  return best;
}

bool ServoCore::may_take(int32_t strength, int64_t mono_ns) const {
  if (!owner_ || strength > owner_->strength) return true;
  return age_ns(*owner_, mono_ns) > handover_ns_;
}

void ServoCore::take_ownership(Slot* s, TickOutput& o) {
  if (s == owner_) return;
  o.owner_changed = owner_ != nullptr || s != nullptr;
  o.previous_owner_controller_id = owner_ ? owner_->controller_id : 0;
  o.taken_by_strength = owner_ && s && s->strength > owner_->strength;
  if (owner_ && s) ++counters_.handovers;
  owner_ = s;
  if (s) s->pending = true;  // its newest command is used at once
}

const TickOutput& ServoCore::tick(const TickInput& in) {
  TickOutput& o = out_;
  o = TickOutput{};
  o.velocity_radps = &limiter_.output();
  const int64_t now = in.mono_ns;

  if (in.backend_fault) {
    // The hardware stopped the joints itself (a fault, an emergency stop):
    // nothing is commanded (zero at once, not a ramp: the hardware does not
    // follow it), nobody owns the head, and no command received before the
    // hardware clears the fault is ever used.
    limiter_.resume_from(zero_);
    for (Slot& s : slots_) s.pending = false;
    if (owner_) {
      o.owner_changed = true;
      o.previous_owner_controller_id = owner_->controller_id;
      owner_ = nullptr;
    }
    if (mode_ != Mode::kFault) {
      o.stop_began = true;
      ++counters_.stops;
      ++counters_.faults;
      stop_began_ns_ = now;
    }
    if (in.have_state && in.q_rad) last_q_ = *in.q_rad;
    mode_ = Mode::kFault;
    o.cause = StopCause::kBackendFault;
    o.mode = mode_;
    return o;
  }
  if (mode_ == Mode::kFault) mode_ = Mode::kIdle;  // cleared: a fresh command starts the head again

  // Ownership at this tick: the strongest writer with a fresh pending
  // command, or (owner silent for the hand-over time) the strongest other.
  Slot* want = owner_;
  for (Slot& s : slots_) {
    if (&s == owner_ || !s.pending || s.writer == 0) continue;
    if (may_take(s.strength, now) && (want == owner_ || s.strength > want->strength)) want = &s;
  }
  if (want == owner_ && owner_ && age_ns(*owner_, now) > handover_ns_) {
    if (Slot* other = best_other(owner_, now, handover_ns_)) want = other;
  }
  take_ownership(want, o);
  if (owner_) o.owner_controller_id = owner_->controller_id;

  StopCause cause = StopCause::kNone;
  if (!in.have_state || !in.q_rad) {
    cause = StopCause::kNoState;
  } else if (in.alive_writers <= 0) {
    cause = StopCause::kNoAliveWriter;
  } else if (!owner_) {
    cause = StopCause::kNoCommand;
  } else if (age_ns(*owner_, now) > max_age_ns_) {
    cause = StopCause::kCommandTimeout;
  }
  o.cause = cause;
  o.owner_active = owner_ && cause == StopCause::kNone;
  o.owner_seq = owner_ ? owner_->seq : 0;

  if (in.missed_ticks >= kResumeAfterTicks && in.have_state && in.qd_radps) {
    // The loop was stalled long enough for the servos to have done something
    // else than hold the last command (a board's watchdog, a stop): what the
    // head does now is the truth. (Not after a tick or two: the measured
    // velocity lags the command by the servos' time constant, and resuming
    // from it would dip the command at every small wake-up delay.)
    limiter_.resume_from(*in.qd_radps);
    o.resumed_from_measured = true;
    ++counters_.stalls_resumed;
  }
  if (in.have_state && in.q_rad) last_q_ = *in.q_rad;
  const VecJ& q = last_q_;  // without a state, the limiter's position guard uses the last measured position
  const uint64_t cut_before = limiter_.counters().velocity_clamped + limiter_.counters().position_guarded;
  bool hold = false;
  if (cause != StopCause::kNone && !hold) {
    limiter_.stop(q, in.ramp_fraction);
    if (mode_ == Mode::kTracking) {
      mode_ = Mode::kStopping;
      stop_began_ns_ = now;
      o.stop_began = true;
      ++counters_.stops;
    }
    if (mode_ == Mode::kStopping && limiter_.stopped()) {
      mode_ = Mode::kIdle;
      o.came_to_rest = true;
      o.stop_duration_ns = now - stop_began_ns_;
    }
    if (owner_ && (cause == StopCause::kCommandTimeout || cause == StopCause::kNoAliveWriter)) {
      owner_->pending = false;  // a command that timed out is never used again
      if (cause == StopCause::kCommandTimeout) owner_ = nullptr;
    }
  } else {
    for (int j = 0; j < n_; ++j) request_[j] = owner_->v[static_cast<size_t>(j)];
    limiter_.step(request_, q, in.ramp_fraction);
    mode_ = Mode::kTracking;
    if (owner_->pending) {
      owner_->pending = false;
      o.applied.valid = true;
      o.applied.seq = owner_->seq;
      o.applied.controller_id = owner_->controller_id;
      o.applied.stamp_rt_ns = owner_->stamp_rt_ns;
      o.applied.rx_mono_ns = owner_->rx_mono_ns;
      o.applied.rx_rt_ns = owner_->rx_rt_ns;
      const uint64_t cut_after = limiter_.counters().velocity_clamped + limiter_.counters().position_guarded;
      o.applied.result = cut_after != cut_before ? Verdict::kClamped : Verdict::kOk;
    }
  }
  o.mode = mode_;
  return o;
}

const VecJ& ServoCore::stop_tick(const VecJ& q_rad) {
  mode_ = limiter_.stopped() ? Mode::kIdle : Mode::kStopping;
  return limiter_.stop(q_rad);
}

}  // namespace gaze::servo
