// The estimation-and-control service's policy (gaze::ControllerNode), cycle
// by cycle on synthetic clocks: what services/gaze_controller decides, with
// no DDS and no process. The multi-process suites (tests/gaze_controller_
// service_test.cpp, isolation_test.cpp, fault_test.cpp) keep what only they
// can show: the wiring, the QoS, the real clocks.
#include "gaze/controller_node.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace gaze {
namespace {

constexpr int64_t kMs = 1000000;
constexpr int64_t kUs = 1000;

struct CapturedLog : LogSink {
  std::vector<std::pair<LogLevel, std::string>> lines;
  void write(LogLevel level, const char* line) override { lines.emplace_back(level, line); }
  bool has(const std::string& text, LogLevel level) const {
    for (const auto& [l, s] : lines) {
      if (l == level && s.find(text) != std::string::npos) return true;
    }
    return false;
  }
};

// One controller node, its clocks (the realtime clock 1.7e9 s ahead of the
// monotonic one) and a servo gateway and a vision source that feed it: the
// head at rest at zero, a static target off the camera axis.
class Rig {
 public:
  explicit Rig(void (*edit)(GazeConfig&) = nullptr)
      : cfg_(load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml")) {
    if (edit) edit(cfg_);
    node_ = std::make_unique<ControllerNode>(*cfg_.head, cfg_.controller, controller_node_params(cfg_, 7), mono_, &log_);
  }
  ControllerNode& node() { return *node_; }
  const CapturedLog& log() const { return log_; }
  int64_t mono() const { return mono_; }
  int64_t rt(int64_t mono) const { return mono + kRtOffset; }

  /// Offers one joint state of `writer`, sampled 1 ms ago, arrived 0.5 ms ago.
  bool joint_state(uint64_t writer = 21, int32_t alive = 1) {
    const JointStateSample s{writer, ++js_seq_, static_cast<uint32_t>(cfg_.head->dof()), q_.data(), qd_.data(),
                             rt(wake_ - 1 * kMs), 0};
    const bool ok = node_->offer_joint_state(s, wake_ - kMs / 2, rt(wake_ - kMs / 2));
    node_->set_joint_state_writers_alive(alive);
    return ok;
  }
  /// Offers an observation of `writer`: captured on_camera_ns before its
  /// publication, transit_ns on the network, taken 0.1 ms after the wake-up.
  bool observation(uint64_t writer = 11, int64_t on_camera_ns = 20 * kMs, int64_t transit_ns = 2 * kMs,
                   uint32_t frame_id = 0, double x_m = 1.5) {
    ObservationSample o;
    o.writer = writer;
    o.seq = ++obs_seq_;
    o.frame_id = frame_id;
    o.rx_mono_ns = wake_ + 100 * kUs;
    o.rx_rt_ns = rt(o.rx_mono_ns);
    o.publish_time_ns = o.rx_rt_ns - transit_ns;
    o.capture_time_ns = o.publish_time_ns - on_camera_ns;
    o.position_m = {x_m, 0.2, 0.1};
    return node_->offer_observation(o);
  }
  /// Starts the next 30 ms cycle (woken 50 us late).
  void begin() {
    mono_ += 30 * kMs;
    wake_ = mono_ + 50 * kUs;
    node_->begin_cycle(mono_, wake_, rt(wake_), wake_ + 1 * kUs);
  }
  /// The rest of the cycle after the inputs; returns the report.
  const CycleReport& end() {
    node_->step();
    node_->stamp_command(wake_ + 300 * kUs, rt(wake_ + 300 * kUs), wake_ + 301 * kUs);
    node_->phase_shift_ns();
    return node_->finish_cycle(rt(wake_ + 250 * kUs), 0);
  }
  /// A whole cycle with a joint state and (every other cycle) an observation.
  const CycleReport& cycle(bool js = true, bool obs = true) {
    begin();
    if (js) joint_state();
    if (obs && (++n_cycles_ % 2 == 0)) observation();
    return end();
  }
  std::vector<GazeEvent> events() {
    std::vector<GazeEvent> out;
    GazeEvent e;
    int64_t stamp = 0;
    while (node_->pop_event(e, stamp)) out.push_back(e);
    return out;
  }

 private:
  static constexpr int64_t kRtOffset = 1'700'000'000'000 * kMs;
  GazeConfig cfg_;
  CapturedLog log_;
  int64_t mono_ = 5000 * kMs, wake_ = 5000 * kMs;
  std::unique_ptr<ControllerNode> node_;
  std::array<double, kMaxWireJoints> q_{}, qd_{};
  uint64_t js_seq_ = 0, obs_seq_ = 0, n_cycles_ = 0;
};

double max_abs(const std::array<double, kMaxWireJoints>& v) {
  double m = 0.0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

TEST(ControllerNode, NoJointStateNoMotionThenTracksTheTarget) {
  Rig rig;
  for (int k = 1; k <= 5; ++k) {
    const CycleReport& r = rig.cycle(false, true);
    EXPECT_EQ(r.command.seq, static_cast<uint64_t>(k));
    EXPECT_EQ(r.command.controller_id, 7u);
    EXPECT_EQ(r.status.status, static_cast<uint32_t>(GazeStatus::kNoJointState));
    EXPECT_EQ(max_abs(r.command.velocity_radps), 0.0);
  }
  double peak = 0.0;
  for (int k = 0; k < 20; ++k) peak = std::max(peak, max_abs(rig.cycle().command.velocity_radps));
  const CycleReport& r = rig.cycle();
  EXPECT_EQ(r.status.status, static_cast<uint32_t>(GazeStatus::kTracking));
  EXPECT_GT(peak, 0.05);  // the target is 8 deg off the camera axis: the head turns toward it
  EXPECT_EQ(r.status.cycle, r.command.seq);
  EXPECT_EQ(r.status.n_joints, r.command.n_joints);
  EXPECT_EQ(r.status.observation_seq, r.command.observation_seq);
  EXPECT_GT(r.status.observations_accepted, 5u);
  EXPECT_EQ(r.status.observations_rejected, 0u);
  EXPECT_STREQ(r.status.status_text, "TRACKING");
  EXPECT_TRUE(rig.log().has("status NO_JOINT_STATE -> TRACKING", LogLevel::kInfo) ||
              rig.log().has("-> TRACKING", LogLevel::kInfo));
}

TEST(ControllerNode, CaptureInstantIsArrivalMinusCameraTimeMinusTransit) {
  Rig rig;
  for (int k = 0; k < 10; ++k) rig.cycle();
  rig.begin();
  rig.joint_state();
  // 20 ms on the vision computer, 2 ms on the wire (the floor), taken 0.1 ms
  // after the wake-up: 21.9 ms old at the cycle instant.
  ASSERT_TRUE(rig.observation(11, 20 * kMs, 2 * kMs));
  const CycleReport& r = rig.end();
  EXPECT_TRUE(r.status.observation_is_new);
  EXPECT_NEAR(r.status.observation_age_s, 0.0219, 1e-9);
  // The realtime stamps go out as they came.
  EXPECT_EQ(r.status.observation_capture_time_ns, r.status.observation_publish_time_ns - 20 * kMs);
  EXPECT_EQ(r.status.observation_receive_time_ns - r.status.observation_publish_time_ns, 2 * kMs);
}

TEST(ControllerNode, TheTransitAboveItsFloorIsCountedAtMostObservationMaxTransit) {
  // With the floor at 2 ms, 60 ms on the wire is 58 ms above it (accepted,
  // within observation_transit_excess_max_s 100 ms); counted at most 30 ms here.
  Rig rig([](GazeConfig& c) { c.services.controller.observation_max_transit_s = 0.030; });
  for (int k = 0; k < 10; ++k) rig.cycle();
  rig.begin();
  rig.joint_state();
  ASSERT_TRUE(rig.observation(11, 20 * kMs, 60 * kMs));
  EXPECT_NEAR(rig.end().status.observation_age_s, 0.0499, 1e-9);  // 20 + 30 - 0.1 ms
}

// A vision computer whose clock is 5 s off this one's from the start (not
// synchronised yet; or this controller restarted after its computer's clock
// was stepped, with no step to see): the transit above its floor is counted,
// not observation_max_transit_s on every observation (which kept the status
// COASTING for good: found by scripts/chaos.sh), and it is said.
TEST(ControllerNode, AVisionClockOffOursFromTheStartStillTracks) {
  for (const int64_t offset_ns : {int64_t{5000} * kMs, int64_t{-5000} * kMs}) {
    SCOPED_TRACE(offset_ns);
    Rig rig;
    GazeStatus last = GazeStatus::kWaitingForTarget;
    for (int k = 0; k < 20; ++k) {
      rig.begin();
      rig.joint_state();
      ASSERT_TRUE(rig.observation(11, 20 * kMs, 2 * kMs + offset_ns));
      last = static_cast<GazeStatus>(rig.end().status.status);
    }
    EXPECT_EQ(last, GazeStatus::kTracking);
    // 60 ms on the wire instead of 2: 58 ms above the floor, counted (two
    // cycles without one first: it was captured after its predecessor).
    rig.cycle(true, false);
    rig.cycle(true, false);
    rig.begin();
    rig.joint_state();
    ASSERT_TRUE(rig.observation(11, 20 * kMs, 60 * kMs + offset_ns));
    const CycleReport& r = rig.end();
    // 20 + 58 - 0.1 ms, less the floor's slow rise (forgotten, 1e-3 s/s); not 100 ms more, not 58 ms less
    EXPECT_NEAR(r.status.observation_age_s, 0.0779, 5e-4);
    EXPECT_EQ(rig.node().observation_clock_offsets(), 1u);
    EXPECT_TRUE(rig.log().has("s off this computer's clock", LogLevel::kWarn));
  }
  // Clocks that agree: no warning.
  Rig rig;
  for (int k = 0; k < 10; ++k) rig.cycle();
  EXPECT_EQ(rig.node().observation_clock_offsets(), 0u);
  EXPECT_FALSE(rig.log().has("s off this computer's clock", LogLevel::kWarn));
}

TEST(ControllerNode, BadObservationsAreRefusedCountedAndLogged) {
  Rig rig;
  for (int k = 0; k < 10; ++k) rig.cycle();
  const uint64_t accepted = rig.node().observations_accepted();
  rig.begin();
  rig.joint_state();
  EXPECT_FALSE(rig.observation(11, 20 * kMs, 2 * kMs, /*frame_id=*/3));
  EXPECT_FALSE(rig.observation(11, -5 * kMs));            // captured after it was published
  EXPECT_FALSE(rig.observation(11, 1500 * kMs));          // 1.5 s on the vision computer
  EXPECT_FALSE(rig.observation(11, 20 * kMs, 150 * kMs)); // 148 ms above its transit floor: late
  EXPECT_FALSE(rig.observation(11, 20 * kMs, 2 * kMs, 0, std::numeric_limits<double>::quiet_NaN()));
  EXPECT_TRUE(rig.observation(11));
  const CycleReport& r = rig.end();
  EXPECT_EQ(r.status.observations_rejected, 5u);
  EXPECT_EQ(r.status.observations_accepted, accepted + 1);
  EXPECT_TRUE(rig.log().has("unknown frame_id (expected 0, head base)", LogLevel::kWarn));
  // One line per second: the other four were held back.
  rig.begin();
  rig.joint_state();
  EXPECT_FALSE(rig.observation(11, 20 * kMs, 2 * kMs, 3));
  rig.end();
}

TEST(ControllerNode, TheCaptureToPublishBoundIsTheConfigurationsOne) {
  Rig strict([](GazeConfig& c) { c.services.controller.observation_max_capture_to_publish_s = 0.010; });
  Rig shipped;
  for (Rig* r : {&strict, &shipped}) {
    r->begin();
    r->joint_state();
  }
  EXPECT_FALSE(strict.observation(11, 20 * kMs));
  EXPECT_TRUE(shipped.observation(11, 20 * kMs));
  EXPECT_TRUE(strict.log().has("observation_max_capture_to_publish_s", LogLevel::kWarn));
}

TEST(ControllerNode, ASecondVisionSourceIsAnIntrusionThatStopsTheHeadAndExits) {
  Rig rig;
  for (int k = 0; k < 20; ++k) rig.cycle();
  rig.begin();
  rig.joint_state();
  ASSERT_TRUE(rig.observation(11));
  EXPECT_FALSE(rig.observation(12));  // a second writer within two camera periods
  GazeEvent e;
  int64_t stamp = 0;
  ASSERT_TRUE(rig.node().pop_intrusion_event(e, stamp));
  EXPECT_EQ(e.type, GazeEventType::kSuspended);
  EXPECT_NE(std::string(e.text.data()).find("INTRUSION: a second vision source"), std::string::npos);
  EXPECT_FALSE(rig.node().pop_intrusion_event(e, stamp));
  EXPECT_TRUE(rig.log().has("robot id head0", LogLevel::kError));
  const CycleReport& r = rig.end();
  EXPECT_EQ(max_abs(r.command.velocity_radps), 0.0);
  EXPECT_STREQ(r.status.status_text, "INTRUSION");
  EXPECT_TRUE(r.health_due);  // at once
  EXPECT_STREQ(r.health_text, "INTRUSION second vision source, refused 1");
  EXPECT_FALSE(r.exit_requested);
  // Zero commands for intrusion_exit_after_s (0.5 s), then the exit request.
  int cycles = 1;
  while (!rig.cycle().exit_requested) {
    EXPECT_EQ(max_abs(rig.node().stamp_command(0, 0, 0).velocity_radps), 0.0);
    ASSERT_LT(++cycles, 100);
  }
  EXPECT_EQ(cycles, 17);  // 17 x 30 ms > 0.5 s
  EXPECT_EQ(rig.node().finish_cycle(0, 0).exit_code, 4);
}

TEST(ControllerNode, ASecondServoGatewayIsAnIntrusionExitingAfterTheConfiguredTime) {
  Rig rig([](GazeConfig& c) { c.services.controller.intrusion_exit_after_s = 0.1; });
  for (int k = 0; k < 10; ++k) rig.cycle();
  rig.begin();
  EXPECT_TRUE(rig.joint_state(21));
  EXPECT_FALSE(rig.joint_state(22));
  const CycleReport& r = rig.end();
  EXPECT_EQ(r.status.status, static_cast<uint32_t>(GazeStatus::kNoJointState));
  EXPECT_STREQ(r.health_text, "INTRUSION second servo gateway, refused 1");
  EXPECT_EQ(r.status.joint_states_rejected, 1u);
  int cycles = 1;
  while (!rig.cycle().exit_requested) ASSERT_LT(++cycles, 100);
  EXPECT_EQ(cycles, 4);  // 4 x 30 ms > 0.1 s
}

TEST(ControllerNode, AJointStateMustBeFreshAndItsWriterAlive) {
  Rig rig;
  for (int k = 0; k < 20; ++k) rig.cycle();
  EXPECT_EQ(rig.cycle().status.status, static_cast<uint32_t>(GazeStatus::kTracking));
  // The writer's liveliness lost (DDS): no motion at once.
  rig.begin();
  rig.joint_state(21, /*alive=*/0);
  EXPECT_EQ(rig.end().status.status, static_cast<uint32_t>(GazeStatus::kNoJointState));
  // Alive again; then no sample for two cycles (60 ms > joint_state_max_age_s 45 ms).
  EXPECT_EQ(rig.cycle().status.status, static_cast<uint32_t>(GazeStatus::kTracking));
  rig.cycle(false);
  const CycleReport& r = rig.cycle(false);
  EXPECT_EQ(r.status.status, static_cast<uint32_t>(GazeStatus::kNoJointState));
  EXPECT_EQ(max_abs(r.command.velocity_radps), 0.0);
  // A sample with the wrong joint count is refused and counted.
  rig.begin();
  const double q[kMaxWireJoints] = {};
  EXPECT_FALSE(rig.node().offer_joint_state(JointStateSample{21, 1000, 3, q, q, 0, 0}, rig.mono(), rig.rt(rig.mono())));
  EXPECT_EQ(rig.end().status.joint_states_rejected, 1u);
}

TEST(ControllerNode, TheServosApplyRecordsSteerTheCyclesPhase) {
  Rig rig;
  rig.cycle();
  // This controller's commands wait 0.6 ms for the servo tick (target 0.1 ms):
  // the next cycle runs later by the error, at most 0.25 ms a cycle.
  for (int k = 0; k < 5; ++k) rig.node().offer_servo_apply(ServoApplySample{7, 0, 1000, 1600, 600 * kUs});
  // Another controller's, and refused ones, do not count.
  for (int k = 0; k < 5; ++k) rig.node().offer_servo_apply(ServoApplySample{8, 0, 1000, 1100, 100 * kUs});
  for (int k = 0; k < 5; ++k) rig.node().offer_servo_apply(ServoApplySample{7, 2, 1000, 1100, 100 * kUs});
  EXPECT_EQ(rig.node().phase_shift_ns(), 250 * kUs);
  EXPECT_EQ(rig.node().phase_shift_ns(), 0);  // nothing new since
  // At the target: no shift, and a line saying so (once).
  for (int k = 0; k < 5; ++k) rig.node().offer_servo_apply(ServoApplySample{7, 1, 1000, 1100, 110 * kUs});
  EXPECT_EQ(rig.node().phase_shift_ns(), 0);
  EXPECT_TRUE(rig.log().has("servo phase: commands wait 0.11 ms", LogLevel::kInfo));
}

TEST(ControllerNode, GoalsAreAnsweredByEventsAndTheGoalInForceIsInTheStatus) {
  Rig rig;
  for (int k = 0; k < 10; ++k) rig.cycle();
  rig.events();  // the default goal's so far (TARGET_ACQUIRED, ...)
  rig.begin();
  rig.joint_state();
  GazeGoal bad;
  bad.client_id = 3;
  bad.goal_seq = 1;
  bad.mode = GoalMode::kLookAtPoint;
  bad.point_m = Eigen::Vector3d(std::nan(""), 0.0, 0.0);
  EXPECT_FALSE(rig.node().offer_goal(bad));
  GazeGoal good = bad;
  good.goal_seq = 2;
  good.point_m = Eigen::Vector3d(1.0, -0.2, 0.1);
  EXPECT_TRUE(rig.node().offer_goal(good));
  rig.end();
  const std::vector<GazeEvent> ev = rig.events();
  ASSERT_GE(ev.size(), 2u);
  EXPECT_EQ(ev[0].type, GazeEventType::kGoalRejected);
  EXPECT_EQ(ev[0].reason, GoalRejectReason::kNotFinite);
  EXPECT_EQ(ev[1].type, GazeEventType::kGoalAccepted);
  const CycleReport& r = rig.cycle();
  EXPECT_EQ(r.status.goal_client_id, 3u);
  EXPECT_EQ(r.status.goal_seq, 2u);
  EXPECT_EQ(r.status.goal_mode, static_cast<uint32_t>(GoalMode::kLookAtPoint));
  EXPECT_EQ(r.status.goals_accepted, 1u);
  EXPECT_EQ(r.status.goals_rejected, 1u);
}

TEST(ControllerNode, HealthOnceASecondWithTheStateInWords) {
  Rig rig;
  int due = 0;
  std::string first;
  for (int k = 0; k < 100; ++k) {  // 3 s
    const CycleReport& r = rig.cycle(k >= 50);
    if (r.health_due) {
      if (due++ == 0) first = r.health_text;
    }
  }
  EXPECT_EQ(due, 3);  // cycles 1, 35, 69 (34 x 30 ms >= 1 s)
  EXPECT_EQ(first.rfind("NO_JOINT_STATE cycle 1 skipped 0 steps 0 loop 0ms kp ", 0), 0u) << first;
}

TEST(ControllerNode, BaseMotionSwitchesTheEgomotionStateAndIsCounted) {
  Rig rig;
  for (int k = 0; k < 5; ++k) rig.cycle();
  uint64_t seq = 0;
  for (int k = 0; k < 5; ++k) {
    rig.begin();
    rig.joint_state();
    BaseMotionSample b;
    b.seq = ++seq;
    b.orientation_wb = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    b.rx_mono_ns = rig.mono() + 100 * kUs;
    b.rx_rt_ns = rig.rt(b.rx_mono_ns);
    b.stamp_rt_ns = b.rx_rt_ns - 5 * kMs;
    EXPECT_TRUE(rig.node().offer_base_motion(b));
    BaseMotionSample nan = b;
    nan.seq = ++seq;
    nan.position_m[0] = std::nan("");
    EXPECT_FALSE(rig.node().offer_base_motion(nan));
    rig.end();
  }
  const CycleReport& r = rig.cycle();
  EXPECT_EQ(r.status.egomotion_state, static_cast<uint32_t>(EgomotionState::kCompensating));
  EXPECT_EQ(r.status.base_motion_accepted, 5u);
  EXPECT_EQ(r.status.base_motion_rejected, 5u);
  EXPECT_TRUE(rig.log().has("egomotion OFF -> COMPENSATING", LogLevel::kInfo));
}

TEST(ControllerNode, TheLastWordIsAZeroCommand) {
  Rig rig;
  for (int k = 0; k < 20; ++k) rig.cycle();
  const uint64_t seq = rig.node().cycles();
  const CommandReport& c = rig.node().final_command(123);
  EXPECT_EQ(c.seq, seq + 1);
  EXPECT_EQ(c.stamp_rt_ns, 123);
  EXPECT_EQ(c.status, static_cast<uint32_t>(GazeStatus::kTargetLost));
  EXPECT_EQ(max_abs(c.velocity_radps), 0.0);
  rig.node().log_summary(0);
  EXPECT_TRUE(rig.log().has("stopped after 20 cycles (0 skipped ticks)", LogLevel::kInfo));
}

}  // namespace
}  // namespace gaze
