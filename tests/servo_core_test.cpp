// The servo gateway's policy (gaze::servo::ServoCore) and the clock helpers
// (gaze::ClockStepDetector, gaze::TransitTracker), on simulated time: every
// rule of docs/FAULTS.md that the process tests can only sample, checked
// tick by tick here.
#include "gaze/clock_watch.hpp"
#include "gaze/config.hpp"
#include "gaze/joint_state_gate.hpp"
#include "gaze/servo_core.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace gaze {
namespace {

constexpr int64_t kMs = 1000000;

TEST(ClockStepDetector, SeesStepsNotSlewNorPreemption) {
  ClockStepDetector d(1 * kMs);
  int64_t mono = 1000 * kMs, rt = 1'700'000'000'000 * kMs;
  EXPECT_EQ(d.check(mono, rt, mono + 1000), 0);
  // NTP slewing at 500 ppm for 10 s, read every ms: never a step.
  for (int i = 0; i < 10000; ++i) {
    mono += kMs;
    rt += kMs + 500;  // 0.5 us per ms
    ASSERT_EQ(d.check(mono, rt, mono + 1000), 0) << i;
  }
  // A step of +1 s, then -1 s.
  mono += kMs;
  rt += kMs + 1000 * kMs;
  EXPECT_EQ(d.check(mono, rt, mono + 1000), 1000 * kMs);
  mono += kMs;
  rt += kMs - 1000 * kMs;
  EXPECT_EQ(d.check(mono, rt, mono + 1000), -1000 * kMs);
  EXPECT_EQ(d.steps(), 2u);
  // A reading preempted between its monotonic reads tells nothing.
  mono += kMs;
  rt += kMs + 50 * kMs;
  EXPECT_EQ(d.check(mono, rt, mono + 5 * kMs), 0);
}

TEST(TransitTracker, JitterIsOnTimeLateIsRefusedAndStepsAreRebasedAfterTwoSamples) {
  TransitTracker t{TransitParams{}};
  std::mt19937 rng(7);
  std::uniform_int_distribution<int64_t> jitter(0, 3 * kMs);
  int64_t mono = 0;
  const int64_t offset = 123 * kMs;  // the two clocks disagree by 123 ms: only the floor matters
  for (int i = 0; i < 1000; ++i) {
    mono += 30 * kMs;
    ASSERT_EQ(t.observe(offset + jitter(rng), mono), TransitVerdict::kOnTime) << i;
  }
  // A command that sat 100 ms in a queue: late, and the floor does not move.
  const int64_t floor = t.floor_ns();
  mono += 30 * kMs;
  EXPECT_EQ(t.observe(offset + 100 * kMs, mono), TransitVerdict::kLate);
  EXPECT_NEAR(static_cast<double>(t.floor_ns()), static_cast<double>(floor), 0.1 * kMs);
  mono += 30 * kMs;
  EXPECT_EQ(t.observe(offset + 1 * kMs, mono), TransitVerdict::kOnTime);
  // The sender's clock steps back 1 s: its stamps look 1 s late. One sample
  // is refused, the second agreeing one re-bases the floor.
  for (const int64_t step : {1000 * kMs, -1000 * kMs, -1000 * kMs, 1000 * kMs}) {
    const int64_t base = t.floor_ns() + step;
    mono += 30 * kMs;
    EXPECT_EQ(t.observe(base + jitter(rng), mono), step > 0 ? TransitVerdict::kLate : TransitVerdict::kEarly) << step;
    mono += 30 * kMs;
    EXPECT_EQ(t.observe(base + jitter(rng), mono), TransitVerdict::kStepRebased) << step;
    EXPECT_NEAR(static_cast<double>(t.last_step_ns()), static_cast<double>(step), 4.0 * kMs);
    for (int i = 0; i < 20; ++i) {
      mono += 30 * kMs;
      ASSERT_EQ(t.observe(base + jitter(rng), mono), TransitVerdict::kOnTime) << step << " " << i;
    }
  }
  // Late samples of different lateness (a stalled receiver draining) never re-base.
  const int64_t f2 = t.floor_ns();
  for (int i = 0; i < 5; ++i) {
    mono += 1 * kMs;
    EXPECT_EQ(t.observe(f2 + (60 + 20 * i) * kMs, mono), TransitVerdict::kLate) << i;
  }
  // This computer's step, reported by the detector, moves the floor: no refusal.
  t.shift(500 * kMs);
  mono += 30 * kMs;
  EXPECT_EQ(t.observe(f2 + 500 * kMs + kMs, mono), TransitVerdict::kOnTime);
}

TEST(TransitTracker, StepFreeTransitsStayLateUnderALongerDelay) {
  TransitParams p;
  p.confirm = 0;
  TransitTracker t{p};
  int64_t mono = 0;
  for (int i = 0; i < 100; ++i) {
    mono += 30 * kMs;
    ASSERT_EQ(t.observe(5 * kMs + (i % 3) * kMs, mono), TransitVerdict::kOnTime);
  }
  for (int i = 0; i < 100; ++i) {  // 70 ms slower from here: late, sample after sample
    mono += 30 * kMs;
    ASSERT_EQ(t.observe(75 * kMs, mono), TransitVerdict::kLate) << i;
  }
  mono += 30 * kMs;
  EXPECT_EQ(t.observe(1 * kMs, mono), TransitVerdict::kOnTime) << "faster: a new floor";
  EXPECT_EQ(t.floor_ns(), 1 * kMs);
  // A stamp 5 s ahead (a rogue or wrong stamp, no step said): refused, the floor kept.
  mono += 30 * kMs;
  EXPECT_EQ(t.observe(-5000 * kMs, mono), TransitVerdict::kEarly);
  mono += 30 * kMs;
  EXPECT_EQ(t.observe(2 * kMs, mono), TransitVerdict::kOnTime);
}

// A simulated servo loop around the core: commands from writers, clocks, the head as the limiter's output.
class Loop {
 public:
  explicit Loop(servo::ServoCoreParams p = {}) : cfg_(load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml")) {
    p.period_s = cfg_.services.servo.period_s;
    core_ = std::make_unique<servo::ServoCore>(*cfg_.head, cfg_.services.servo.accel_max_radps2, p);
    n_ = cfg_.head->dof();
    q_ = VecJ::Zero(n_);
    qd_ = VecJ::Zero(n_);
  }
  const GazeConfig& cfg() const { return cfg_; }
  int n() const { return n_; }
  servo::ServoCore& core() { return *core_; }
  int64_t mono() const { return mono_; }
  int64_t rt() const { return mono_ + rt_offset_; }
  /// This computer's realtime clock steps.
  void step_clock(int64_t d) { rt_offset_ += d; }
  servo::OfferResult send(uint64_t writer, int32_t strength, uint64_t seq, const double* v, int64_t sender_rt_offset = 0,
                          int64_t transit = 200000, uint32_t n = 0, int64_t sender_steps = 0) {
    servo::CommandSample c;
    c.writer = writer;
    c.strength = strength;
    c.seq = seq;
    c.controller_id = static_cast<uint32_t>(writer);
    c.n_joints = n ? n : static_cast<uint32_t>(n_);
    c.velocity_radps = v;
    // Stamped by a sender whose realtime is this computer's true time + its offset.
    c.stamp_rt_ns = mono_ + base_rt_ + sender_rt_offset - transit;
    c.sender_clock_steps_ns = sender_steps;
    return core_->offer(c, mono_, rt());
  }
  /// A tick `fraction` of a period after the previous one (a command applied
  /// on its arrival between two ticks, and the tick after it).
  const servo::TickOutput& tick_after(double fraction) {
    return run(static_cast<int64_t>(fraction * 1e6), 1, true, 0, false, fraction);
  }
  const servo::TickOutput& tick(int32_t alive = 1, bool have_state = true, uint64_t missed = 0, bool fault = false) {
    return run(static_cast<int64_t>((1 + missed) * 1000000), alive, have_state, missed, fault, 1.0);
  }
  /// Advances the clock without a tick (the offers of this tick come at this instant).
  void set_measured_velocity(const VecJ& v) { qd_ = v; }

 private:
  const servo::TickOutput& run(int64_t advance_ns, int32_t alive, bool have_state, uint64_t missed, bool fault,
                               double fraction) {
    mono_ += advance_ns;
    core_->watch_clock(mono_, rt(), mono_ + 1000);
    servo::TickInput in;
    in.mono_ns = mono_;
    in.rt_ns = rt();
    in.have_state = have_state;
    in.q_rad = &q_;
    in.qd_radps = &qd_;
    in.alive_writers = alive;
    in.missed_ticks = missed;
    in.backend_fault = fault;
    in.ramp_fraction = fraction;
    const servo::TickOutput& o = core_->tick(in);
    qd_ = *o.velocity_radps;  // an ideal head follows its command
    q_ += qd_ * cfg_.services.servo.period_s * fraction;
    return o;
  }
  GazeConfig cfg_;
  std::unique_ptr<servo::ServoCore> core_;
  int n_ = 0;
  int64_t mono_ = 1000 * kMs;
  int64_t base_rt_ = 0;     // the network's true realtime = mono + base (0 for simplicity)
  int64_t rt_offset_ = 0;   // this computer's realtime error
  VecJ q_, qd_;
};

double max_abs(const VecJ& v) { return v.cwiseAbs().maxCoeff(); }

TEST(ServoCore, FollowsTheOwnerThenStopsInARampExactlyAtTheCommandTimeout) {
  Loop l;
  const double v[8] = {0.3, -0.3, 0.2, 0.2, -0.2, 0.3, 0, 0};  // far from every limit within the 0.6 s
  int64_t last_cmd = 0;
  uint64_t seq = 0;
  for (int t = 0; t < 600; ++t) {
    if (t % 30 == 0) {
      ASSERT_EQ(l.send(1, 100, ++seq, v).verdict, servo::Verdict::kOk);
      last_cmd = l.mono();  // its receipt
    }
    const servo::TickOutput& o = l.tick();
    ASSERT_EQ(o.cause, servo::StopCause::kNone) << t;
  }
  for (int j = 0; j < l.n(); ++j) EXPECT_NEAR(l.core().output()[j], v[j], 1e-9) << j;
  // No more commands: the stop begins at the first tick more than
  // command_max_age after the last command's receipt, not one tick later.
  const auto& accel = l.cfg().services.servo.accel_max_radps2;
  VecJ prev = l.core().output();
  int64_t began = 0;
  for (int t = 0; t < 400 && !l.core().at_rest(); ++t) {
    const servo::TickOutput& o = l.tick();
    if (o.stop_began) {
      began = l.mono();
      EXPECT_EQ(o.cause, servo::StopCause::kCommandTimeout);
    }
    for (int j = 0; j < l.n(); ++j) {
      ASSERT_LE(std::abs((*o.velocity_radps)[j] - prev[j]), accel[j] * 1e-3 + 1e-12) << "ramp within a_max, joint " << j;
      if (began) {
        ASSERT_LE(std::abs((*o.velocity_radps)[j]), std::abs(prev[j]) + 1e-12) << "never speeds up while stopping";
      }
    }
    prev = *o.velocity_radps;
  }
  ASSERT_GT(began, 0);
  const double detect_ms = static_cast<double>(began - last_cmd) * 1e-6;
  EXPECT_GT(detect_ms, l.core().params().command_max_age_s * 1e3);
  EXPECT_LE(detect_ms, l.core().params().command_max_age_s * 1e3 + 1.0 + 1e-6);
  EXPECT_TRUE(l.core().at_rest());
  // The ramp takes max_j |v_j| / a_j (to the tick).
  double ramp_s = 0;
  for (int j = 0; j < l.n(); ++j) ramp_s = std::max(ramp_s, std::abs(v[j]) / accel[j]);
  EXPECT_NEAR(static_cast<double>(l.mono() - began) * 1e-9, ramp_s, 2e-3);
}

// servo_gateway.apply_on_arrival: a command that arrives 0.3 ms after a tick
// is applied then (its apply record at that tick), the ramp of that part of
// the period only; the tick after it ramps the rest. The head reaches the
// new velocity 0.7 ms sooner than when it waits for the tick.
TEST(ServoCore, ACommandAppliedBetweenTicksIsUsedAtOnceWithinTheRamp) {
  Loop l;
  const auto& accel = l.cfg().services.servo.accel_max_radps2;
  const double v0[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  ASSERT_EQ(l.send(1, 100, 1, v0).verdict, servo::Verdict::kOk);
  l.tick();
  ASSERT_TRUE(l.core().at_rest());
  // 0.3 ms after the tick: a step of 1 rad/s on the eyes' pan.
  const double v1[8] = {0, 0, 0, 0, 0, 1.0, 0, 0};
  const double f = 0.3;
  l.tick_after(0.0);  // nothing new: no change at all (a wake-up without a command)
  EXPECT_DOUBLE_EQ(l.core().output()[5], 0.0);
  // Offered at its arrival, then the tick between.
  ASSERT_EQ(l.send(1, 100, 2, v1).verdict, servo::Verdict::kOk);
  const servo::TickOutput* o = &l.tick_after(f);
  ASSERT_TRUE(o->applied.valid) << "applied at its arrival";
  EXPECT_EQ(o->applied.seq, 2u);
  const double between = l.core().output()[5];
  EXPECT_NEAR(between, accel[5] * 1e-3 * f, 1e-12) << "the ramp of 0.3 of a period";
  o = &l.tick_after(1.0 - f);  // the regular tick
  EXPECT_FALSE(o->applied.valid) << "recorded once";
  EXPECT_NEAR(l.core().output()[5], accel[5] * 1e-3, 1e-12) << "one period's ramp over the whole period";
  // Waiting for the tick instead: no change before the tick, then the same.
  Loop w;
  ASSERT_EQ(w.send(1, 100, 1, v0).verdict, servo::Verdict::kOk);
  w.tick();
  ASSERT_EQ(w.send(1, 100, 2, v1).verdict, servo::Verdict::kOk);  // (it arrived 0.3 ms after this tick)
  o = &w.tick();
  EXPECT_TRUE(o->applied.valid);
  EXPECT_NEAR(w.core().output()[5], accel[5] * 1e-3, 1e-12);
}

TEST(ServoCore, RefusesInvalidCommandsPerWriterAndAcceptsARestartedWriter) {
  Loop l;
  double v[8] = {0.1, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(l.send(1, 100, 5, v).verdict, servo::Verdict::kOk);
  l.tick();  // writer 1 owns the head from here
  EXPECT_EQ(l.send(1, 100, 5, v).verdict, servo::Verdict::kRefusedInvalid) << "repeated seq";
  EXPECT_EQ(l.send(1, 100, 4, v).verdict, servo::Verdict::kRefusedInvalid) << "seq going back";
  EXPECT_EQ(l.send(1, 100, 6, v, 0, 200000, 3).verdict, servo::Verdict::kRefusedInvalid) << "wrong joint count";
  v[2] = std::nan("");
  EXPECT_EQ(l.send(1, 100, 7, v).verdict, servo::Verdict::kRefusedInvalid) << "not finite";
  v[2] = 0;
  EXPECT_EQ(l.send(2, 100, 1, v).verdict, servo::Verdict::kStandby) << "a restarted controller is a new writer: valid";
  EXPECT_EQ(l.send(1, 100, 8, v).verdict, servo::Verdict::kOk);
  // Late on arrival (sat 100 ms in a queue, or this loop was stalled): stale.
  for (int t = 0; t < 30; ++t) l.tick();
  EXPECT_EQ(l.send(1, 100, 9, v, 0, 100 * kMs).verdict, servo::Verdict::kRefusedStale);
  EXPECT_EQ(l.core().counters().refused_invalid, 4u);
  EXPECT_EQ(l.core().counters().refused_stale, 1u);
}

// A clock step of this computer (+-1 s) while the controller commands: not
// one command refused, not one stop: ages are monotonic, floors move.
TEST(ServoCore, ThisComputersClockStepsChangeNothing) {
  Loop l;
  const double v[8] = {0.8, 0.4, 0, 0, 0, 0, 0, 0};
  uint64_t seq = 0;
  for (int t = 0; t < 3000; ++t) {
    if (t == 1000) l.step_clock(1000 * kMs);
    if (t == 2000) l.step_clock(-2000 * kMs);
    if (t % 30 == 0) {
      ASSERT_EQ(l.send(1, 100, ++seq, v).verdict, servo::Verdict::kOk) << t;
    }
    ASSERT_EQ(l.tick().cause, servo::StopCause::kNone) << t;
  }
  EXPECT_EQ(l.core().counters().local_clock_steps, 2u);
  EXPECT_EQ(l.core().counters().stops, 0u);
}

// The sender's clock steps (+-1 s), and it says so in its commands (the
// sum of its steps): nothing is refused, nothing stops. A network that gets
// 70 ms slower (nothing said: the transit rises) makes every command late:
// all refused, the head stops in a ramp and never holds a velocity.
TEST(ServoCore, ASendersReportedClockStepRefusesNothingASlowerNetworkRefusesAll) {
  for (const int64_t step : {1000 * kMs, -1000 * kMs}) {
    Loop l;
    const double v[8] = {0.2, 0.1, 0, 0, 0, 0, 0, 0};
    uint64_t seq = 0;
    int64_t offset = 0;
    for (int t = 0; t < 2000; ++t) {
      if (t == 900) offset = step;
      if (t % 30 == 0) {
        ASSERT_EQ(l.send(1, 100, ++seq, v, offset, 200000, 0, offset).verdict, servo::Verdict::kOk) << step << " " << t;
      }
      ASSERT_EQ(l.tick().cause, servo::StopCause::kNone) << step << " " << t;
    }
    EXPECT_EQ(l.core().counters().writer_clock_steps, 1u) << step;
    EXPECT_EQ(l.core().counters().last_writer_step_ns, step);
    EXPECT_EQ(l.core().counters().stops, 0u);
  }
  Loop l;
  const double v[8] = {0.2, 0.1, 0, 0, 0, 0, 0, 0};
  uint64_t seq = 0;
  int64_t transit = 200000, last_ok = 0;
  long refused = 0;
  for (int t = 0; t < 2000; ++t) {
    if (t == 900) transit += 70 * kMs;
    if (t % 30 == 0) {
      const servo::OfferResult r = l.send(1, 100, ++seq, v, 0, transit);
      if (r.verdict == servo::Verdict::kOk) {
        last_ok = l.mono();
      } else {
        ++refused;
      }
    }
    const servo::TickOutput& o = l.tick();
    if (static_cast<double>(l.mono() - last_ok) * 1e-9 > l.core().params().command_max_age_s + 1e-3 + 1e-9) {
      ASSERT_NE(o.cause, servo::StopCause::kNone) << t << ": a velocity held";
    }
  }
  EXPECT_EQ(refused, (1999 - 900) / 30 + 1) << "every command after the delay rose";
  EXPECT_TRUE(l.core().at_rest());
}

// Hot standby: the primary (strength 100) and a standby (50) both command,
// out of phase. The standby is never applied while the primary commands; when
// the primary falls silent, the standby's newest command is applied
// handover_after_s after the primary's last one, before the stop timeout:
// the head does not slow down. The primary back takes over at once.
TEST(ServoCore, HotStandbyTakesOverBeforeTheStopAndThePrimaryTakesBack) {
  Loop l;
  const double vp[8] = {0.05, 0.05, 0, 0, 0, 0, 0, 0};  // slow: far from every limit in 3 s
  const double vs[8] = {0.05, 0.05, 0, 0, 0, 0, 0, 0};
  uint64_t sp = 0, ss = 0;
  int64_t primary_last = 0, handed = 0, back = 0;
  double handover_ms = 0;
  bool primary_on = true;
  double min_speed_after_first = 1e9;
  for (int t = 0; t < 3000; ++t) {
    if (t == 1000) primary_on = false;
    if (t == 2000) primary_on = true;
    if (primary_on && t % 30 == 0) {
      EXPECT_EQ(l.send(1, 100, ++sp, vp).verdict, servo::Verdict::kOk);
      primary_last = l.mono();
    }
    if (t % 30 == 13) {
      const servo::OfferResult r = l.send(2, 50, ++ss, vs);
      if (t > 60 && t < 1000) {
        EXPECT_EQ(r.verdict, servo::Verdict::kStandby) << t;
      }
    }
    const servo::TickOutput& o = l.tick();
    if (t > 100) {
      ASSERT_EQ(o.cause, servo::StopCause::kNone) << t;
      min_speed_after_first = std::min(min_speed_after_first, max_abs(*o.velocity_radps));
    }
    if (o.owner_changed && o.owner_controller_id == 2 && t > 100) {
      EXPECT_FALSE(o.taken_by_strength) << "the standby took over because the primary fell silent";
      handed = l.mono();
      handover_ms = static_cast<double>(handed - primary_last) * 1e-6;
    }
    if (o.owner_changed && o.owner_controller_id == 1 && t > 1500) {
      EXPECT_TRUE(o.taken_by_strength) << "the primary takes back by its strength";
      back = l.mono();
    }
    if (t > 100 && t < 1000) {
      ASSERT_FALSE(o.applied.valid && o.applied.controller_id == 2) << "standby applied at " << t;
    }
  }
  ASSERT_GT(handed, 0);
  EXPECT_GT(handover_ms, l.core().params().handover_after_s * 1e3);
  EXPECT_LE(handover_ms, l.core().params().handover_after_s * 1e3 + 1.0 + 1e-6);
  EXPECT_GT(min_speed_after_first, 0.05 - 1e-9) << "the head never slowed down";
  ASSERT_GT(back, 0);
  EXPECT_EQ(l.core().counters().handovers, 2u);
  EXPECT_EQ(l.core().counters().stops, 0u);
}

TEST(ServoCore, NoAliveWriterOrNoStateStopsAndAStalledLoopResumesFromTheMeasuredVelocity) {
  Loop l;
  const double v[8] = {1.0, 0, 0, 0, 0, 0, 0, 0};
  uint64_t seq = 0;
  for (int t = 0; t < 200; ++t) {
    if (t % 30 == 0) l.send(1, 100, ++seq, v);
    l.tick();
  }
  l.send(1, 100, ++seq, v);
  EXPECT_EQ(l.tick(0).cause, servo::StopCause::kNoAliveWriter);
  Loop l2;
  for (int t = 0; t < 200; ++t) {
    if (t % 30 == 0) l2.send(1, 100, t / 30 + 1, v);
    l2.tick();
  }
  l2.send(1, 100, 100, v);
  EXPECT_EQ(l2.tick(1, false).cause, servo::StopCause::kNoState);
  // A stall of 50 ms: the head's measured velocity (here 0.2 rad/s, the
  // board slowed it) is where the ramp continues, not the 1 rad/s last sent.
  // (The last command was received before the stall: it has timed out, so
  // the ramp goes down from 0.2.)
  Loop l3;
  for (int t = 0; t < 200; ++t) {
    if (t % 30 == 0) l3.send(1, 100, t / 30 + 1, v);
    l3.tick();
  }
  VecJ measured = VecJ::Zero(l3.n());
  measured[0] = 0.2;
  l3.set_measured_velocity(measured);
  l3.send(1, 100, 1000, v);
  const servo::TickOutput& o = l3.tick(1, true, 50);
  EXPECT_TRUE(o.resumed_from_measured);
  EXPECT_EQ(o.cause, servo::StopCause::kCommandTimeout);
  EXPECT_NEAR((*o.velocity_radps)[0], 0.2 - l3.cfg().services.servo.accel_max_radps2[0] * 1e-3, 1e-9);
}

// The board reports a fault or its emergency stop: zero at once (the board
// stopped the joints; a ramp would be commanding), no owner, and nothing
// received before the board clears it is ever used.
TEST(ServoCore, ABackendFaultCommandsZeroAtOnceAndOnlyACommandAfterTheClearResumes) {
  Loop l;
  const double v[8] = {0.5, 0, 0, 0, 0, 0.5, 0, 0};
  uint64_t seq = 0;
  for (int t = 0; t < 200; ++t) {
    if (t % 30 == 0) l.send(1, 100, ++seq, v);
    ASSERT_EQ(l.tick().cause, servo::StopCause::kNone) << t;
  }
  ASSERT_NEAR(l.core().output()[0], 0.5, 1e-9);
  const servo::TickOutput& f = l.tick(1, true, 0, true);
  EXPECT_TRUE(f.stop_began);
  EXPECT_EQ(f.cause, servo::StopCause::kBackendFault);
  EXPECT_EQ(f.mode, servo::Mode::kFault);
  EXPECT_EQ(max_abs(*f.velocity_radps), 0.0) << "zero at the first fault tick, no ramp";
  // Commands keep coming during the fault: none is applied.
  for (int t = 0; t < 300; ++t) {
    if (t % 30 == 0) {
      EXPECT_EQ(l.send(1, 100, ++seq, v).verdict, servo::Verdict::kOk);
    }
    const servo::TickOutput& o = l.tick(1, true, 0, true);
    ASSERT_EQ(o.mode, servo::Mode::kFault) << t;
    ASSERT_FALSE(o.applied.valid) << t;
    ASSERT_EQ(max_abs(*o.velocity_radps), 0.0) << t;
  }
  EXPECT_EQ(l.core().counters().faults, 1u);
  // Cleared, a command received during the fault (the last, 20 ms ago) is not used.
  l.send(1, 100, ++seq, v);
  for (int t = 0; t < 5; ++t) l.tick(1, true, 0, true);
  const servo::TickOutput& c = l.tick();
  EXPECT_NE(c.mode, servo::Mode::kFault);
  EXPECT_NE(c.cause, servo::StopCause::kNone) << "no command since the clear";
  EXPECT_EQ(max_abs(*c.velocity_radps), 0.0);
  // The next command starts the head again, in a ramp from zero.
  l.send(1, 100, ++seq, v);
  const servo::TickOutput& r = l.tick();
  EXPECT_EQ(r.cause, servo::StopCause::kNone);
  EXPECT_EQ(r.mode, servo::Mode::kTracking);
  EXPECT_TRUE(r.applied.valid);
  EXPECT_NEAR((*r.velocity_radps)[0], l.cfg().services.servo.accel_max_radps2[0] * 1e-3, 1e-9);
}

TEST(ServoCore, StatusNamesAreOneTable) {
  EXPECT_STREQ(servo::verdict_name(4), "STANDBY");
  EXPECT_STREQ(servo::verdict_name(99), "UNKNOWN");
  EXPECT_STREQ(servo::mode_name(2), "STOPPING");
  servo::ServoCoreParams bad;
  bad.handover_after_s = 0.05;
  bad.command_max_age_s = 0.045;
  const GazeConfig cfg = load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
  EXPECT_THROW(servo::ServoCore(*cfg.head, cfg.services.servo.accel_max_radps2, bad), std::invalid_argument);
}

// The controller's joint-state intake: validation per writer, freshness by
// arrival on the monotonic clock whatever the stamps say, carry-over.
TEST(JointStateGate, FreshByArrivalNotByStampAndValidatedPerWriter) {
  JointStateGate g(6, 0.045);
  double q[6] = {0.1, 0, 0, 0, 0, 0}, qd[6] = {1.0, 0, 0, 0, 0, 0};
  const int64_t rt0 = 1'700'000'000'000 * kMs;
  int64_t mono = 10 * kMs;
  EXPECT_FALSE(g.fresh(mono, 1)) << "nothing yet";
  EXPECT_EQ(g.offer(1, 10, 6, q, qd, rt0, 0, mono, rt0 + kMs), JointStateVerdict::kAccepted);
  EXPECT_TRUE(g.fresh(mono + 45 * kMs, 1));
  EXPECT_FALSE(g.fresh(mono + 46 * kMs, 1)) << "older than max age since its arrival";
  EXPECT_FALSE(g.fresh(mono, 0)) << "no alive writer";
  EXPECT_EQ(g.offer(1, 10, 6, q, qd, rt0, 0, mono, rt0), JointStateVerdict::kSeqNotIncreasing);
  EXPECT_EQ(g.offer(1, 11, 3, q, qd, rt0, 0, mono, rt0), JointStateVerdict::kWrongJointCount);
  q[3] = std::nan("");
  EXPECT_EQ(g.offer(1, 11, 6, q, qd, rt0, 0, mono, rt0), JointStateVerdict::kNotFinite);
  q[3] = 0;
  EXPECT_EQ(g.offer(2, 1, 6, q, qd, rt0, 0, mono, rt0), JointStateVerdict::kAccepted) << "a restarted servo gateway";
  // The servo computer's clock steps to 5 s ahead, then 2 s behind, and
  // says so (the sum of its steps in each sample); this computer's clock
  // steps by 300 ms: accepted, fresh as long as they keep arriving.
  for (int i = 0; i < 100; ++i) {
    mono += 5 * kMs;
    const int64_t wrong = i < 50 ? 5000 * kMs : -2000 * kMs;
    const int64_t local = i < 70 ? 0 : 300 * kMs;
    ASSERT_EQ(g.offer(2, 2 + static_cast<uint64_t>(i), 6, q, qd, rt0 + mono + wrong, wrong, mono, rt0 + mono + local, local),
              JointStateVerdict::kAccepted)
        << i;
    ASSERT_TRUE(g.fresh(mono + 1 * kMs, 1)) << i;
  }
  EXPECT_EQ(g.writer_clock_steps(), 2u) << "both steps (to +5 s, then to -2 s) are seen and reported";
  // Carried to the cycle instant with its velocity, at most 10 ms.
  VecJ at = VecJ::Zero(6);
  g.position_at(mono + 4 * kMs, at);
  EXPECT_NEAR(at[0], 0.1 + 0.004, 1e-12);
  g.position_at(mono + 40 * kMs, at);
  EXPECT_NEAR(at[0], 0.1 + 0.010, 1e-12);
  // The network 70 ms slower (nothing said): late, every sample.
  for (int i = 0; i < 10; ++i) {
    mono += 5 * kMs;
    ASSERT_EQ(g.offer(2, 200 + static_cast<uint64_t>(i), 6, q, qd, rt0 + mono - 2000 * kMs - 70 * kMs, -2000 * kMs, mono,
                      rt0 + mono + 300 * kMs, 300 * kMs),
              JointStateVerdict::kLate)
        << i;
  }
}

}  // namespace
}  // namespace gaze
