// The servo gateway's node (gaze::servo::ServoNode: the core plus what the
// service's loop decides around it) tick by tick on synthetic clocks: the
// intrusion latch and its exit request, forgetting the writers when none is
// alive, the apply-on-arrival decision, the apply records, the joint-state
// decimation, the health text and the shutdown ramp. The multi-process
// tests (tests/servo_gateway_test.cpp) sample the same rules through DDS.
#include "gaze/config.hpp"
#include "gaze/servo_node.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>

namespace gaze {
namespace {

constexpr int64_t kMs = 1000000;
constexpr int64_t kUs = 1000;

// A simulated service loop around the node: regular ticks every period,
// ticks between them, commands from writers, an ideal head.
class NodeLoop {
 public:
  explicit NodeLoop(bool apply_on_arrival = true) : cfg_(load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml")) {
    const ServoGatewayConfig& s = cfg_.services.servo;
    servo::ServoNodeParams p = servo::servo_node_params(cfg_);
    p.apply_on_arrival = apply_on_arrival;
    node_ = std::make_unique<servo::ServoNode>(*cfg_.head, s.accel_max_radps2, p);
    n_ = cfg_.head->dof();
    q_ = VecJ::Zero(n_);
    qd_ = VecJ::Zero(n_);
    next_tick_ = mono_ + kMs;
  }
  const GazeConfig& cfg() const { return cfg_; }
  servo::ServoNode& node() { return *node_; }
  int n() const { return n_; }
  int64_t mono() const { return mono_; }
  int64_t rt() const { return mono_ + kRtOffset; }
  int64_t next_tick() const { return next_tick_; }
  /// Commands sent in the last period, each with its writer; offered at the next (regular or between) tick.
  struct Cmd {
    uint64_t writer;
    int32_t strength;
    uint32_t controller_id;
    double v5;
    bool strength_known;
  };
  void send(uint64_t writer, int32_t strength, uint32_t controller_id, double v5 = 0.1, bool strength_known = true) {
    pending_[n_pending_++] = Cmd{writer, strength, controller_id, v5, strength_known};
  }
  /// A regular tick; offers what was sent; alive: command writers alive.
  const servo::NodeOutput& tick(int32_t alive = 1, bool have_state = true, bool fault = false) {
    mono_ = next_tick_;
    next_tick_ += kMs;
    if (n_pending_ > 0) arrival_rt_ = rt() - 500 * kUs;  // what was sent arrived 0.5 ms before the tick
    node_->watch_clock(mono_, rt(), mono_ + 100);
    node_->begin_tick(mono_, rt(), arrival_rt_, alive);
    offer_pending();
    const servo::NodeOutput& o = node_->tick(input(alive, have_state, fault));
    follow(*o.tick->velocity_radps, 1.0);
    return o;
  }
  /// A wake-up `after` a regular tick by a command's arrival; nullptr: nothing applied between ticks.
  const servo::NodeOutput* wake(int64_t after_last_tick_ns, int32_t alive = 1) {
    mono_ = next_tick_ - kMs + after_last_tick_ns;
    if (!node_->applies_on_wake(next_tick_, mono_)) {
      ++declined_;
      return nullptr;
    }
    arrival_rt_ = rt();  // the arrival woke the loop
    node_->watch_clock(mono_, rt(), mono_ + 100);
    node_->begin_between(next_tick_, rt(), arrival_rt_);
    offer_pending();
    const servo::NodeOutput* o = node_->tick_between(input(alive, true, false));
    if (o) follow(*o->tick->velocity_radps, o->period_fraction);
    return o;
  }
  int declined() const { return declined_; }
  const servo::CommandOutcome& last_outcome() const { return last_; }
  int intrusions_began() const { return intrusions_began_; }
  int refused_intrusion() const { return refused_intrusion_; }

 private:
  static constexpr int64_t kRtOffset = 1'700'000'000'000 * kMs;
  servo::NodeTickInput input(int32_t alive, bool have_state, bool fault) const {
    servo::NodeTickInput in;
    in.mono_ns = mono_;
    in.rt_ns = rt();
    in.step_mono_ns = mono_;
    in.have_state = have_state;
    in.backend_fault = fault;
    in.q_rad = &q_;
    in.qd_radps = &qd_;
    in.alive_writers = alive;
    return in;
  }
  void offer_pending() {
    for (int i = 0; i < n_pending_; ++i) {
      const Cmd& c = pending_[i];
      double v[8] = {0, 0, 0, 0, 0, c.v5, 0, 0};
      servo::CommandSample s;
      s.writer = c.writer;
      s.strength = c.strength;
      s.seq = ++seq_[c.writer % 8];
      s.controller_id = c.controller_id;
      s.n_joints = static_cast<uint32_t>(n_);
      s.velocity_radps = v;
      s.stamp_rt_ns = rt() - 200 * kUs;
      last_ = node_->offer(s, c.strength_known);
      intrusions_began_ += last_.intrusion_began ? 1 : 0;
      refused_intrusion_ += last_.refused_intrusion ? 1 : 0;
    }
    n_pending_ = 0;
  }
  void follow(const VecJ& v, double fraction) {
    qd_ = v;
    q_ += v * cfg_.services.servo.period_s * fraction;
  }
  GazeConfig cfg_;
  std::unique_ptr<servo::ServoNode> node_;
  int n_ = 0;
  int64_t mono_ = 1000 * kMs, next_tick_ = 0, arrival_rt_ = 0;
  VecJ q_, qd_;
  Cmd pending_[16];
  int n_pending_ = 0;
  uint64_t seq_[8] = {};
  servo::CommandOutcome last_;
  int declined_ = 0, intrusions_began_ = 0, refused_intrusion_ = 0;
};

// Two live writers with the same controller id (a second controller, not a
// standby): INTRUSION at its first command, latched; every command of both
// refused; the head stops; the health says so at once; the exit request
// comes once at rest and 0.5 s after the intrusion, not before.
TEST(ServoNode, AnIntrusionIsLatchedStopsTheHeadAndAsksToExitOnceAtRest) {
  NodeLoop l;
  for (int t = 0; t < 300; ++t) {
    if (t % 30 == 0) l.send(1, 100, 7, 0.5);
    const servo::NodeOutput& o = l.tick();
    ASSERT_FALSE(o.exit_requested);
  }
  EXPECT_EQ(l.node().core().mode(), servo::Mode::kTracking);
  EXPECT_EQ(l.node().exit_status(), 0);
  l.send(2, 50, 7, 0.5);  // another writer, weaker (as a standby) but with the primary's id
  const servo::NodeOutput& o = l.tick();
  EXPECT_EQ(l.intrusions_began(), 1);
  EXPECT_TRUE(l.last_outcome().refused_intrusion);
  ASSERT_NE(l.node().intrusion_tracker(), nullptr);
  EXPECT_STREQ(l.node().intrusion_role(), "controller id");
  EXPECT_EQ(l.node().intrusion_tracker()->intrusion_key(), 7u);
  EXPECT_EQ(l.node().intrusion_tracker()->intruder(), 2u);
  EXPECT_EQ(l.node().intrusion_tracker()->incumbent(), 1u);
  EXPECT_TRUE(o.health_due) << "the health says it at once";
  EXPECT_EQ(std::string(l.node().health_text({})).rfind("INTRUSION 2 controllers, controller id 7; ", 0), 0u)
      << l.node().health_text({});
  const int64_t found = l.mono();
  int64_t exit_at = 0, rest_at = 0;
  for (int t = 0; t < 2000 && !exit_at; ++t) {
    if (t % 30 == 0) l.send(1, 100, 7, 0.5);  // the primary goes on: refused too
    const servo::NodeOutput& x = l.tick();
    EXPECT_FALSE(x.record) << "nothing applied after an intrusion";
    if (!rest_at && l.node().at_rest()) rest_at = l.mono();
    if (x.exit_requested) exit_at = l.mono();
  }
  EXPECT_EQ(l.intrusions_began(), 1) << "latched: said once";
  EXPECT_GE(l.refused_intrusion(), 5);
  ASSERT_GT(rest_at, 0) << "the head stopped";
  EXPECT_LT(rest_at - found, 100 * kMs) << "stale after command_max_age_s, then the ramp";
  EXPECT_EQ(exit_at, found + 500 * kMs + kMs) << "the first tick more than servo_gateway.intrusion_exit_after_s (0.5 s) on";
  EXPECT_EQ(l.node().exit_status(), 4);
  EXPECT_STREQ(l.node().final_health_text(), "stopped: INTRUSION");
}

// The same ownership strength (once the writers' strengths are known) is an
// intrusion too; a writer whose strength is not yet known is judged on its
// id only, and a hot standby (lower strength, its own id) is none.
TEST(ServoNode, TheSameStrengthIsAnIntrusionAStandbyOrAnUnknownStrengthIsNot) {
  NodeLoop l;
  l.send(1, 100, 1);
  l.tick();
  l.send(2, 50, 2);  // a standby
  l.tick();
  l.send(3, 100, 3, 0.1, false);  // strength 100 not yet discovered
  l.tick();
  EXPECT_EQ(l.intrusions_began(), 0);
  EXPECT_EQ(l.node().exit_status(), 0);
  l.send(3, 100, 3);  // now known: the primary's strength
  l.tick();
  EXPECT_EQ(l.intrusions_began(), 1);
  EXPECT_STREQ(l.node().intrusion_role(), "ownership strength");
  EXPECT_EQ(l.node().intrusion_tracker()->intrusion_key(), 100u);
}

// No alive command writer at a regular tick (every controller gone, as DDS
// sees it): the writers are forgotten, so that a controller restarted at
// once (a new writer with the same id, the old one's last command within the
// lease) is a restart, not an intrusion. Without that tick it is one.
TEST(ServoNode, WritersAreForgottenWhenNoneIsAliveSoARestartIsNoIntrusion) {
  for (const bool gone_seen : {true, false}) {
    NodeLoop l;
    l.send(1, 100, 7);
    l.tick();
    l.tick(gone_seen ? 0 : 1);  // the old controller's writer deleted (or still alive)
    l.send(2, 100, 7);          // 2 ms after its last command: within the 100 ms lease
    l.tick();
    EXPECT_EQ(l.intrusions_began(), gone_seen ? 0 : 1) << gone_seen;
    EXPECT_EQ(l.last_outcome().refused_intrusion, !gone_seen) << gone_seen;
  }
}

// The apply-on-arrival decision: a command arriving between two ticks is
// applied at once only when the next tick is more than
// apply_on_arrival_min_wait_s away, at most once between two regular ticks,
// never before the first regular tick, never with the key off; it is taken
// as of the next regular tick; its record says its arrival and the wait it
// would have had; the ramp of the tick between and of the next one add up
// to one period.
TEST(ServoNode, ACommandIsAppliedBetweenTicksOnlyFarFromTheNextOneAndOnceBetweenTwo) {
  NodeLoop l;
  const double min_wait_ms = l.cfg().services.servo.apply_on_arrival_min_wait_s * 1e3;
  ASSERT_NEAR(min_wait_ms, 0.15, 1e-12);
  l.send(1, 100, 7, 0.0);
  EXPECT_EQ(l.wake(300 * kUs), nullptr) << "no regular tick yet: nothing between";
  l.tick();
  l.tick();
  // Arrives 0.3 ms after a tick: the next one is 0.7 ms away, applied now.
  l.send(1, 100, 7, 1.0);
  const int64_t next = l.next_tick();
  const servo::NodeOutput* o = l.wake(300 * kUs);
  ASSERT_NE(o, nullptr);
  ASSERT_TRUE(o->record);
  EXPECT_EQ(o->tick->applied.rx_mono_ns, next) << "taken (aged) as of the next regular tick";
  EXPECT_EQ(o->apply.receive_time_ns, l.rt()) << "its arrival";
  EXPECT_EQ(o->apply.tick_wait_ns, next - l.mono()) << "the wait it would have had: 0.7 ms";
  EXPECT_NEAR(o->period_fraction, 0.3, 1e-12);
  const double a5 = l.cfg().services.servo.accel_max_radps2[5];
  EXPECT_NEAR(l.node().core().output()[5], a5 * 1e-3 * 0.3, 1e-12) << "the ramp of 0.3 of a period";
  EXPECT_EQ(l.node().between_ticks(), 1u);
  // A second command before the same tick: left to the tick (at most one between two).
  l.send(1, 100, 7, 1.0);
  EXPECT_EQ(l.wake(500 * kUs), nullptr);
  const servo::NodeOutput& r = l.tick();
  EXPECT_NEAR(l.node().core().output()[5], a5 * 1e-3, 1e-12) << "the rest of the period's ramp: one period in all";
  ASSERT_TRUE(r.record) << "the second command, at its tick";
  EXPECT_EQ(r.apply.tick_wait_ns, 500 * kUs) << "its wait at the tick";
  EXPECT_EQ(r.apply.receive_time_ns, l.rt() - 500 * kUs) << "its arrival";
  // After that regular tick a wake-up may apply again, but not within the minimum wait of the next tick.
  l.send(1, 100, 7, 1.0);
  EXPECT_EQ(l.wake(1000 * kUs - 150 * kUs), nullptr) << "0.15 ms before the tick: left to it";
  EXPECT_NE(l.wake(1000 * kUs - 160 * kUs), nullptr) << "0.16 ms before: applied";
  // A wake-up without a taken command (a standby's) applies nothing and leaves the door open.
  l.tick();
  l.send(2, 50, 9, 0.3);
  EXPECT_EQ(l.wake(200 * kUs), nullptr);
  EXPECT_EQ(l.declined(), 2) << "the decision said yes, nothing was applied";
  l.send(1, 100, 7, 1.0);
  EXPECT_NE(l.wake(400 * kUs), nullptr) << "the same period: still one tick between left";
  // The key off: never between ticks.
  NodeLoop off(false);
  off.send(1, 100, 7);
  off.tick();
  off.send(1, 100, 7);
  EXPECT_EQ(off.wake(300 * kUs), nullptr);
  EXPECT_FALSE(off.node().apply_on_arrival());
}

// Refusals are recorded at once (take time = receive = apply, no tick wait);
// an applied command's record carries its arrival (the listener's stamp).
TEST(ServoNode, RefusalsAndStandbysGetARecordAtTheirTake) {
  NodeLoop l;
  l.send(1, 100, 7);
  const servo::NodeOutput& o = l.tick();
  ASSERT_TRUE(o.record);
  EXPECT_EQ(o.apply.result, servo::Verdict::kOk);
  EXPECT_EQ(o.apply.command_seq, 1u);
  EXPECT_EQ(o.apply.controller_id, 7u);
  EXPECT_GE(o.apply.tick_wait_ns, 1);
  l.send(2, 50, 8);
  l.tick();
  const servo::CommandOutcome& r = l.last_outcome();
  ASSERT_TRUE(r.record);
  EXPECT_EQ(r.apply.result, servo::Verdict::kStandby);
  EXPECT_EQ(r.apply.receive_time_ns, l.rt());
  EXPECT_EQ(r.apply.apply_time_ns, l.rt());
  EXPECT_EQ(r.apply.tick_wait_ns, 0);
}

// Joint state one in js_every regular ticks (5 ms / 1 ms), only with a
// state, never at a tick between; the shutdown ramp goes on decimating.
TEST(ServoNode, JointStateIsDecimatedOnRegularTicksWithAState) {
  NodeLoop l;
  ASSERT_EQ(l.node().js_every(), 5);
  int published = 0;
  for (int t = 1; t <= 20; ++t) {
    if (t == 3) l.send(1, 100, 7, 0.5);
    const servo::NodeOutput& o = l.tick(1, t <= 15);
    EXPECT_EQ(o.publish_state, t % 5 == 0 && t <= 15) << t;
    published += o.publish_state ? 1 : 0;
    if (t == 10) {
      EXPECT_EQ(o.state_mode, servo::Mode::kTracking);
      EXPECT_EQ(o.state_controller_id, 7u);
      EXPECT_EQ(o.state_command_seq, 1u);
    }
  }
  EXPECT_EQ(published, 3);
  l.send(1, 100, 7, 0.5);
  const servo::NodeOutput* b = l.wake(400 * kUs);
  ASSERT_NE(b, nullptr);
  EXPECT_FALSE(b->publish_state);
  // The shutdown ramp: ticks 21.. continue the count (25, 30, ...).
  int n = 0, shutdown_published = 0;
  const VecJ q = VecJ::Zero(l.n());
  while (!l.node().at_rest() && n < 1000) {
    const servo::ShutdownStep s = l.node().shutdown_tick(true, q);
    ++n;
    shutdown_published += s.publish_state ? 1 : 0;
    EXPECT_EQ(s.publish_state, (20 + n) % 5 == 0) << n;
  }
  EXPECT_TRUE(l.node().at_rest());
  EXPECT_EQ(l.node().final_health_text(), std::string("stopped"));
}

// The health: every second (the first at the first tick), and its text by
// what matters most: the intrusion, the board's fault, its silence, else the
// mode and the counters.
TEST(ServoNode, TheHealthTextSaysWhatMattersMostEverySecond) {
  NodeLoop l;
  int due = 0;
  for (int t = 0; t < 2500; ++t) due += l.tick().health_due ? 1 : 0;
  EXPECT_EQ(due, 3) << "at 0, 1 and 2 s";
  EXPECT_STREQ(l.node().health_text({}), "IDLE acc 0 stale 0 bad 0 stops 0 steps 0");
  l.send(1, 100, 7, 0.5);
  l.tick();
  EXPECT_STREQ(l.node().health_text({}), "TRACKING acc 1 stale 0 bad 0 stops 0 steps 0");
  servo::BackendHealth b;
  b.silent_ns = 120 * kMs;
  b.rejected = 3;
  b.peer = "board 127.0.0.1:47200";
  EXPECT_STREQ(l.node().health_text(b), "NO_BOARD_REPLY 120 ms rej 3 board 127.0.0.1:47200");
  b.fault = true;
  b.fault_text = "E-STOP";
  b.fault_code = 17;
  EXPECT_STREQ(l.node().health_text(b), "FAULT board E-STOP code 17 rej 3");
}

}  // namespace
}  // namespace gaze
