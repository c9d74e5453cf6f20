// gaze_controller as a process: the test plays the servo gateway (joint
// state at 5 ms) and the vision gateway (observations at 50 ms) over DDS and
// reads the controller's commands and status through each supervision state:
// no joint state, waiting, tracking, coasting, target lost, bad input.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/gaze_controller.hpp"
#include "support/process.hpp"
#include "support/wait.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using dds::now_ns;
using testing::max_abs;

class ControllerRig {
 public:
  explicit ControllerRig(int domain) {
    testing::use_loopback_domain(domain);
    cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
    const dds::SystemQos q = dds::system_qos(cfg);
    p = std::make_unique<dds::Participant>("test", domain);
    js = std::make_unique<dds::Writer<gaze_msgs_JointState>>(*p, dds::topic::kJointState, q.joint_state);
    obs = std::make_unique<dds::Writer<gaze_msgs_TargetObservation>>(*p, dds::topic::kObservation, q.observation);
    cmd = std::make_unique<dds::Reader<gaze_msgs_JointCommand>>(*p, dds::topic::kJointCommand, q.command);
    status = std::make_unique<dds::Reader<gaze_msgs_ControllerStatus>>(*p, dds::topic::kStatus, q.status);
    n = cfg.head->dof();
  }
  ~ControllerRig() { stop_joint_state(); }

  void start_joint_state() {
    run_js = true;
    js_thread = std::thread([this] {
      uint64_t seq = 0;
      while (run_js) {
        gaze_msgs_JointState s{};
        s.stamp_ns = now_ns();
        s.seq = ++seq;
        s.n_joints = static_cast<uint32_t>(n);
        for (int i = 0; i < n; ++i) s.position_rad[i] = cfg.head->joint(i).centre_rad();
        js->write(s);
        std::this_thread::sleep_for(5ms);
      }
    });
  }
  void stop_joint_state() {
    run_js = false;
    if (js_thread.joinable()) js_thread.join();
  }
  void send_obs(double y_m, int64_t capture_offset_ns = -40000000, double x_m = 1.1, uint64_t force_seq = 0) {
    gaze_msgs_TargetObservation o{};
    o.seq = force_seq ? force_seq : ++obs_seq;
    o.capture_time_ns = now_ns() + capture_offset_ns;
    o.publish_time_ns = now_ns();
    o.position_m[0] = x_m;
    o.position_m[1] = y_m;
    o.position_m[2] = 0.15;
    o.source = gaze_msgs_SOURCE_SIM;
    obs->write(o);
  }
  /// The newest status after draining for `for_ms`.
  gaze_msgs_ControllerStatus newest_status(std::chrono::milliseconds d) {
    gaze_msgs_ControllerStatus s{}, last{};
    const auto end = std::chrono::steady_clock::now() + d;
    while (std::chrono::steady_clock::now() < end) {
      while (status->take_newest(s)) last = s;
      std::this_thread::sleep_for(5ms);
    }
    return last;
  }
  bool wait_status(uint32_t code, std::chrono::milliseconds timeout, gaze_msgs_ControllerStatus& out,
                   const std::function<void()>& each = {}) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (each) each();
      // Every status sample, not only the newest: a short state (coasting
      // lasts six cycles) must not be skipped when this process is slow.
      gaze_msgs_ControllerStatus buf[16];
      dds_sample_info_t info[16];
      for (int k; (k = status->take(buf, info, 16)) > 0;) {
        for (int i = 0; i < k; ++i) {
          if (buf[i].status == code) {
            out = buf[i];
            return true;
          }
        }
      }
      std::this_thread::sleep_for(10ms);
    }
    return false;
  }
  /// Waits for a command sample the controller published with status `code`
  /// (each sample carries the cycle's status); false on timeout, `out` untouched.
  bool wait_command(uint32_t code, std::chrono::milliseconds timeout, gaze_msgs_JointCommand& out) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      gaze_msgs_JointCommand buf[16];
      dds_sample_info_t info[16];
      for (int k; (k = cmd->take(buf, info, 16)) > 0;) {
        for (int i = 0; i < k; ++i) {
          if (buf[i].status == code && buf[i].seq > 0) {
            out = buf[i];
            return true;
          }
        }
      }
      std::this_thread::sleep_for(5ms);
    }
    return false;
  }

  GazeConfig cfg;
  std::unique_ptr<dds::Participant> p;
  std::unique_ptr<dds::Writer<gaze_msgs_JointState>> js;
  std::unique_ptr<dds::Writer<gaze_msgs_TargetObservation>> obs;
  std::unique_ptr<dds::Reader<gaze_msgs_JointCommand>> cmd;
  std::unique_ptr<dds::Reader<gaze_msgs_ControllerStatus>> status;
  int n = 0;
  uint64_t obs_seq = 0;
  std::atomic<bool> run_js{false};
  std::thread js_thread;
};

TEST(GazeControllerService, GoesThroughEverySupervisionState) {
  ControllerRig rig(54);
  testing::ProcessGroup procs;
  const std::string dir = testing::test_dir("controller_states");
  procs.start("gaze_controller", {GAZE_CONTROLLER, "--no-realtime"}, dir + "/controller.log");
  gaze_msgs_ControllerStatus st{};
  const auto no_js = static_cast<uint32_t>(GazeStatus::kNoJointState);
  ASSERT_TRUE(rig.wait_status(no_js, 10s, st)) << testing::ProcessGroup::read_file(dir + "/controller.log");
  // A command the controller really published in that state (not a
  // zero-initialised sample: its n_joints and seq are the controller's).
  gaze_msgs_JointCommand c{};
  ASSERT_TRUE(rig.wait_command(no_js, 1s, c)) << "no command published with NO_JOINT_STATE";
  EXPECT_EQ(c.n_joints, static_cast<uint32_t>(rig.n));
  EXPECT_EQ(max_abs(c.velocity_rad_s, rig.n), 0.0) << "no joint state: no motion";

  rig.start_joint_state();
  const auto waiting = static_cast<uint32_t>(GazeStatus::kWaitingForTarget);
  ASSERT_TRUE(rig.wait_status(waiting, 3s, st));
  const uint64_t seq_no_js = c.seq;
  ASSERT_TRUE(rig.wait_command(waiting, 1s, c)) << "no command published with WAITING_FOR_TARGET";
  EXPECT_GT(c.seq, seq_no_js);
  EXPECT_EQ(c.n_joints, static_cast<uint32_t>(rig.n));
  EXPECT_EQ(max_abs(c.velocity_rad_s, rig.n), 0.0) << "no target yet: no motion";

  // A static target 0.3 m to the left: tracking, the head turns left (pan up).
  int64_t next = 0;
  auto feed = [&] {
    if (now_ns() > next) {
      rig.send_obs(0.3);
      next = now_ns() + 50000000;
    }
  };
  ASSERT_TRUE(rig.wait_status(static_cast<uint32_t>(GazeStatus::kTracking), 3s, st, feed));
  for (int i = 0; i < 20; ++i) {
    feed();
    std::this_thread::sleep_for(10ms);
  }
  while (rig.status->take_newest(st)) {
  }
  EXPECT_EQ(st.status, static_cast<uint32_t>(GazeStatus::kTracking));
  EXPECT_GT(st.dtheta_rad[0], 0.05) << "target on the left: positive pan error";
  EXPECT_GT(max_abs(st.qd_cmd_rad_s, rig.n), 0.01) << "tracking: the head moves";
  EXPECT_NEAR(st.estimate_m[1], 0.3, 0.05);
  EXPECT_GT(st.observations_accepted, 3u);
  EXPECT_GT(st.compute_time_us, 0.0);
  EXPECT_NE(st.observation_receive_time_ns, 0);
  EXPECT_GE(st.observation_receive_time_ns, st.observation_publish_time_ns);
  EXPECT_GE(st.command_publish_time_ns, st.wake_time_ns);

  // Bad observations: rejected and counted, never fused. (The last valid one
  // is fused first, so that the repeated sequence number is a duplicate.)
  std::this_thread::sleep_for(100ms);
  const uint64_t rejected_before = rig.newest_status(40ms).observations_rejected;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  rig.send_obs(0.3, -40000000, 1.1, rig.obs_seq);          // repeated sequence number
  rig.send_obs(nan);
  rig.send_obs(0.3, 5000000000LL);                          // 5 s in the future
  rig.send_obs(0.3, -5000000000LL);                         // 5 s old

  // Observations stop: coasting on the prediction, then target lost with a zero command.
  ASSERT_TRUE(rig.wait_status(static_cast<uint32_t>(GazeStatus::kCoasting), 1s, st));
  EXPECT_NEAR(st.estimate_m[1], 0.3, 0.05) << "bad observations leave the estimate alone";
  ASSERT_TRUE(rig.wait_status(static_cast<uint32_t>(GazeStatus::kTargetLost), 1s, st));
  EXPECT_EQ(st.observations_rejected, rejected_before + 4);
  EXPECT_EQ(max_abs(st.qd_cmd_rad_s, rig.n), 0.0) << "target lost: gaze held";
  EXPECT_GT(st.observation_age_s, rig.cfg.controller.supervisor.coast_s);

  // Joint state stops: no motion within the joint-state max age (plus a cycle).
  feed();
  rig.stop_joint_state();
  const int64_t t_stop = now_ns();
  ASSERT_TRUE(rig.wait_status(no_js, 1s, st, feed));
  EXPECT_LT(static_cast<double>(st.wake_time_ns - t_stop) * 1e-9,
            rig.cfg.services.controller.joint_state_max_age_s + 2 * rig.cfg.control_period_s + 0.02);
  EXPECT_EQ(max_abs(st.qd_cmd_rad_s, rig.n), 0.0);

  // Clean shutdown: SIGTERM, exit status 0, and a last zero command.
  const int ws = procs.stop(0, 5s);
  EXPECT_TRUE(WIFEXITED(ws) && WEXITSTATUS(ws) == 0) << testing::ProcessGroup::read_file(dir + "/controller.log");
  const std::string log = testing::ProcessGroup::read_file(dir + "/controller.log");
  EXPECT_NE(log.find("rejected"), std::string::npos);
  EXPECT_NE(log.find("stopped after"), std::string::npos);
}

TEST(GazeControllerService, BadConfigurationIsAClearErrorAtStartUp) {
  const std::string dir = testing::test_dir("controller_badcfg");
  testing::use_loopback_domain(55);
  std::ofstream(dir + "/bad.yaml") << "model:\n  urdf: " << testing::source_dir()
                                   << "/config/armar3_head_6dof.urdf\ncontroller_service:\n  ownership_strength: -5\n";
  testing::ProcessGroup procs;
  procs.start("gaze_controller", {GAZE_CONTROLLER, "--config", dir + "/bad.yaml"}, dir + "/controller.log");
  const int ws = procs.wait(0, 10s);
  ASSERT_NE(ws, -1);
  EXPECT_TRUE(WIFEXITED(ws) && WEXITSTATUS(ws) == 2);
  const std::string log = testing::ProcessGroup::read_file(dir + "/controller.log");
  EXPECT_NE(log.find("controller_service.ownership_strength"), std::string::npos) << log;
  EXPECT_NE(log.find("bad.yaml"), std::string::npos) << log;
}

}  // namespace
}  // namespace gaze

namespace gaze {
namespace {

// Hostile joint state: every bad sample is rejected and counted, and the
// joint state in use stays the last good one.
TEST(GazeControllerService, RejectsBadJointStates) {
  ControllerRig rig(56);
  testing::ProcessGroup procs;
  const std::string dir = testing::test_dir("controller_bad_js");
  procs.start("gaze_controller", {GAZE_CONTROLLER, "--no-realtime"}, dir + "/controller.log");
  gaze_msgs_ControllerStatus st{};
  ASSERT_TRUE(rig.wait_status(static_cast<uint32_t>(GazeStatus::kNoJointState), 10s, st));
  rig.start_joint_state();
  ASSERT_TRUE(rig.wait_status(static_cast<uint32_t>(GazeStatus::kWaitingForTarget), 3s, st));
  rig.stop_joint_state();
  const uint64_t before = rig.newest_status(60ms).joint_states_rejected;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto good = [&](uint64_t seq, int64_t stamp) {
    gaze_msgs_JointState s{};
    s.stamp_ns = stamp;
    s.seq = seq;
    s.n_joints = static_cast<uint32_t>(rig.n);
    for (int i = 0; i < rig.n; ++i) s.position_rad[i] = rig.cfg.head->joint(i).centre_rad();
    return s;
  };
  const int64_t now = now_ns();
  gaze_msgs_JointState ok = good(1000000, now);
  rig.js->write(ok);
  std::this_thread::sleep_for(60ms);
  std::vector<gaze_msgs_JointState> bad;
  bad.push_back(good(1000001, now_ns()));
  bad.back().position_rad[2] = nan;                       // not finite
  bad.push_back(good(1000002, now_ns()));
  bad.back().velocity_rad_s[0] = std::numeric_limits<double>::infinity();
  bad.push_back(good(1000003, now_ns()));
  bad.back().n_joints = 3;                                // wrong joint count
  bad.push_back(good(1000004, now_ns()));
  bad.back().n_joints = 200;                              // absurd joint count
  bad.push_back(good(999999, now_ns()));                  // sequence going back
  // (A stamp behind or ahead of this computer's clock is not refused: the
  // stamp is the servo computer's realtime, and freshness is judged on this
  // process's monotonic clock from the arrival: gaze::JointStateGate.)
  // One at a time, each after the previous one was counted: the joint-state
  // reader keeps the last sample only, and this machine can stall the
  // controller for longer than a cycle.
  uint64_t expected = before;
  for (const auto& b : bad) {
    rig.js->write(b);
    ++expected;
    const auto end = std::chrono::steady_clock::now() + 2s;
    while (std::chrono::steady_clock::now() < end) {
      gaze_msgs_ControllerStatus x{};
      bool done = false;
      while (rig.status->take_newest(x)) done = done || x.joint_states_rejected >= expected;
      if (done) break;
      std::this_thread::sleep_for(5ms);
    }
  }
  st = rig.newest_status(100ms);
  EXPECT_EQ(st.joint_states_rejected, before + bad.size());
  EXPECT_EQ(st.joint_state_stamp_ns, ok.stamp_ns) << "the last good joint state stays in use";
  for (int i = 0; i < rig.n; ++i) EXPECT_TRUE(std::isfinite(st.q_rad[i]));
  procs.stop_all(5s);
}


// The controller started and tracking a static target (joint state and
// observations from the rig), for the intrusion tests. feed() keeps the
// observations coming (every 50 ms when called often).
struct Tracking {
  Tracking(ControllerRig& r, const std::string& name) : rig(r), dir(testing::test_dir(name)) {
    procs.start("gaze_controller", {GAZE_CONTROLLER, "--no-realtime"}, dir + "/controller.log");
    rig.start_joint_state();
  }
  void feed() {
    if (now_ns() > next) {
      rig.send_obs(0.3);
      next = now_ns() + 50000000;
    }
  }
  bool start() {
    gaze_msgs_ControllerStatus st{};
    return rig.wait_status(static_cast<uint32_t>(GazeStatus::kTracking), 10s, st, [this] { feed(); });
  }
  std::string log() const { return testing::ProcessGroup::read_file(dir + "/controller.log"); }
  ControllerRig& rig;
  std::string dir;
  testing::ProcessGroup procs;
  int64_t next = 0;
};

// A second servo gateway for the same head (a second joint-state writer while
// the first one is live): refused from its first sample, the head stopped
// (zero command, status text INTRUSION), a SUSPENDED event, an error line,
// and the controller exits by itself with status 4.
TEST(GazeControllerService, ASecondServoGatewayIsAnIntrusion) {
  ControllerRig rig(86);
  dds::Reader<gaze_msgs_GazeEvent> events(*rig.p, dds::topic::kEvent, dds::system_qos(rig.cfg).event);
  Tracking t(rig, "controller_intrusion");
  ASSERT_TRUE(t.start()) << t.log();
  testing::ProcessGroup& procs = t.procs;
  auto feed = [&t] { t.feed(); };
  // The intruder, in a participant of its own, says the head is elsewhere.
  dds::Participant other("intruder", 86);
  dds::Writer<gaze_msgs_JointState> js2(other, dds::topic::kJointState, dds::system_qos(rig.cfg).joint_state);
  bool seen_intruder = false, intrusion_status = false, moved_after = false;
  const auto end = std::chrono::steady_clock::now() + 5s;
  uint64_t seq = 0;
  while (std::chrono::steady_clock::now() < end && procs.alive(0)) {
    feed();
    gaze_msgs_JointState s{};
    s.stamp_ns = now_ns();
    s.seq = ++seq;
    s.n_joints = static_cast<uint32_t>(rig.n);
    s.position_rad[0] = 0.3;  // not the centre the first writer sends
    js2.write(s);
    gaze_msgs_ControllerStatus buf[16];
    dds_sample_info_t info[16];
    for (int k; (k = rig.status->take(buf, info, 16)) > 0;) {
      for (int i = 0; i < k; ++i) {
        seen_intruder = seen_intruder || std::abs(buf[i].q_rad[0] - 0.3) < 1e-9;
        if (std::string(buf[i].status_text) == "INTRUSION") {
          intrusion_status = true;
          moved_after = moved_after || max_abs(buf[i].qd_cmd_rad_s, rig.n) > 0.0;
        }
      }
    }
    std::this_thread::sleep_for(5ms);
  }
  const int ws = procs.wait(0, 3s);
  const std::string log = t.log();
  EXPECT_TRUE(ws != -1 && WIFEXITED(ws) && WEXITSTATUS(ws) == 4) << "status " << ws << "\n" << log;
  EXPECT_FALSE(seen_intruder) << "the second writer's joint state was used";
  EXPECT_TRUE(intrusion_status) << "no status said INTRUSION";
  EXPECT_FALSE(moved_after) << "a command with motion after the intrusion";
  EXPECT_NE(log.find("[error] INTRUSION: a second servo gateway writes gaze/joint_state"), std::string::npos) << log;
  bool event = false;
  gaze_msgs_GazeEvent ev[16];
  dds_sample_info_t ei[16];
  for (int k; (k = events.take(ev, ei, 16)) > 0;) {
    for (int i = 0; i < k; ++i) {
      event = event || (ev[i].type == gaze_msgs_EVENT_SUSPENDED && std::string(ev[i].text).find("INTRUSION") == 0);
    }
  }
  EXPECT_TRUE(event) << "no SUSPENDED event";
}


// A second vision source for the same head: its observations refused from the
// first one, the head stopped, and the controller exits with status 4.
TEST(GazeControllerService, ASecondVisionSourceIsAnIntrusion) {
  ControllerRig rig(84);
  Tracking t(rig, "controller_vision_intrusion");
  ASSERT_TRUE(t.start()) << t.log();
  testing::ProcessGroup& procs = t.procs;
  auto feed = [&t] { t.feed(); };
  dds::Participant other("second_camera", 84);
  dds::Writer<gaze_msgs_TargetObservation> obs2(other, dds::topic::kObservation, dds::system_qos(rig.cfg).observation);
  const auto end = std::chrono::steady_clock::now() + 5s;
  uint64_t seq = 0;
  bool moved_after = false, fused_other = false;
  while (std::chrono::steady_clock::now() < end && procs.alive(0)) {
    feed();
    gaze_msgs_TargetObservation o{};
    o.seq = ++seq;
    o.capture_time_ns = now_ns() - 40000000;
    o.publish_time_ns = now_ns();
    o.position_m[0] = 1.1;
    o.position_m[1] = -0.4;  // another target, on the right
    o.position_m[2] = 0.15;
    o.source = gaze_msgs_SOURCE_SIM;
    obs2.write(o);
    gaze_msgs_ControllerStatus buf[16];
    dds_sample_info_t info[16];
    for (int k; (k = rig.status->take(buf, info, 16)) > 0;) {
      for (int i = 0; i < k; ++i) {
        fused_other = fused_other || buf[i].estimate_m[1] < 0.0;
        if (std::string(buf[i].status_text) == "INTRUSION") moved_after = moved_after || max_abs(buf[i].qd_cmd_rad_s, rig.n) > 0.0;
      }
    }
    std::this_thread::sleep_for(20ms);
  }
  const int ws = procs.wait(0, 3s);
  const std::string log = t.log();
  EXPECT_TRUE(ws != -1 && WIFEXITED(ws) && WEXITSTATUS(ws) == 4) << "status " << ws << "\n" << log;
  EXPECT_FALSE(fused_other) << "the second source's target was fused";
  EXPECT_FALSE(moved_after);
  EXPECT_NE(log.find("[error] INTRUSION: a second vision source writes gaze/target_observation"), std::string::npos) << log;
}

}  // namespace
}  // namespace gaze
