// Application goals against the running system (docs/GOALS.md): the real
// servo_gateway (simulated head), gaze_controller and vision_gateway
// (simulated camera, two targets) as processes on the loopback configuration,
// steered with gaze::Client and with the gazectl executable. Every result is
// judged on the servo gateway's joint state, read by this test's own reader
// (the head's applied state), against the true geometry of the goal.
#include "gaze/config.hpp"
#include "gaze/dds/client.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/kinematics.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>

namespace gaze {
namespace {

using namespace std::chrono_literals;
constexpr double kDeg = std::numbers::pi / 180.0;

std::string bin(const std::string& name) { return std::string(GAZE_BIN_DIR) + "/" + name; }

/// The system on a domain of its own, and an independent reader of the joint state.
class GoalRig {
 public:
  GoalRig(int domain, const std::string& name, const std::string& trajectory = "static",
          const std::vector<std::string>& extra_targets = {}) {
    testing::use_loopback_domain(domain);
    dir = testing::test_dir(name);
    cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
    // Real-time scheduling as deployed (the tests run as root, like CI):
    // SCHED_OTHER on a loaded machine ages the joint state out now and then.
    procs.start("servo_gateway", {bin("servo_gateway")}, dir + "/servo_gateway.log");
    procs.start("gaze_controller", {bin("gaze_controller")}, dir + "/gaze_controller.log");
    std::vector<std::string> vis = {bin("vision_gateway"), "--source", "sim", "--trajectory", trajectory, "--min-readers", "1"};
    for (const std::string& e : extra_targets) {
      vis.push_back("--extra-target");
      vis.push_back(e);
    }
    procs.start("vision_gateway", vis, dir + "/vision_gateway.log");
    participant = std::make_unique<dds::Participant>("goals_test", domain);
    dds::QosSpec q = dds::system_qos(cfg).joint_state;
    q.deadline_s = 0.0;
    js = std::make_unique<dds::Reader<gaze_msgs_JointState>>(*participant, dds::topic::kJointState, q);
    client = std::make_unique<Client>(cfg, 77);
  }

  std::string logs() {
    std::string s;
    for (const char* f : {"gaze_controller", "servo_gateway", "vision_gateway"}) {
      s += std::string("---- ") + f + "\n" + testing::ProcessGroup::read_file(dir + "/" + f + ".log");
    }
    return s;
  }

  /// The newest joint state as the servo gateway applied it.
  VecJ q(std::chrono::milliseconds wait = 100ms) {
    gaze_msgs_JointState s{};
    const auto end = std::chrono::steady_clock::now() + wait;
    bool got = false;
    while (std::chrono::steady_clock::now() < end || !got) {
      if (js->take_newest(s)) got = true;
      if (std::chrono::steady_clock::now() > end + 2s) break;
      std::this_thread::sleep_for(5ms);
    }
    VecJ out = VecJ::Zero(cfg.head->dof());
    for (int i = 0; i < cfg.head->dof() && got; ++i) out[i] = s.position_rad[i];
    return out;
  }

  double error_to(const VecJ& qq, const Eigen::Vector3d& p) const {
    KinematicsData k;
    forward_kinematics(*cfg.head, qq, k);
    const Eigen::Vector3d d = p - k.p_m;
    return std::atan2(k.n.cross(d).norm(), k.n.dot(d));
  }

  /// gazectl's exit status (-1 if it did not end within the bound).
  int gazectl(const std::vector<std::string>& args, std::chrono::milliseconds bound = 20s) {
    std::vector<std::string> argv = {bin("gazectl")};
    argv.insert(argv.end(), args.begin(), args.end());
    const size_t i = procs.start("gazectl", argv, dir + "/gazectl.log");
    const int st = procs.wait(i, bound);
    procs.stop(i, 1000ms);
    last_gazectl = testing::ProcessGroup::read_file(dir + "/gazectl.log");
    return st >= 0 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  }

  std::string dir;
  GazeConfig cfg;
  testing::ProcessGroup procs;
  std::unique_ptr<dds::Participant> participant;
  std::unique_ptr<dds::Reader<gaze_msgs_JointState>> js;
  std::unique_ptr<Client> client;
  std::string last_gazectl;
};

TEST(GoalsSystem, LookAtReachesThePointWithTheClientAndWithGazectl) {
  GoalRig rig(91, "goals_look_at");
  ASSERT_TRUE(rig.client->wait_for_controller(15.0)) << rig.logs();
  const Eigen::Vector3d p(1.0, 0.3, 0.25);
  const uint64_t g = rig.client->look_at(p);
  const Client::Result acc = rig.client->wait_accepted(g, 3.0);
  ASSERT_EQ(acc.outcome, Client::Outcome::kAccepted) << acc.text;
  const Client::Result done = rig.client->wait_motion_done(g, 5.0);
  ASSERT_EQ(done.outcome, Client::Outcome::kDone) << done.text << rig.logs();
  EXPECT_LT(rig.error_to(rig.q(), p), 1.5 * rig.cfg.controller.goals.tolerance_rad);
  gaze_msgs_ControllerStatus st{};
  ASSERT_TRUE(rig.client->status(st, 2.0));
  EXPECT_EQ(st.goal_client_id, 77u);
  EXPECT_EQ(st.goal_seq, g);
  EXPECT_EQ(st.goal_mode, gaze_msgs_GOAL_LOOK_AT_POINT);
  EXPECT_EQ(st.goal_state, gaze_msgs_GOAL_STATE_REACHED);
  EXPECT_NEAR((Eigen::Vector3d(st.fixation_point_m[0], st.fixation_point_m[1], st.fixation_point_m[2]) - p).norm(), 0.0, 0.02);

  // gazectl, another process: 0 reached, and the head is on its point.
  const Eigen::Vector3d p2(1.2, -0.25, 0.1);
  EXPECT_EQ(rig.gazectl({"look-at", "1.2", "-0.25", "0.1", "--wait", "--timeout", "5"}), 0) << rig.last_gazectl;
  EXPECT_LT(rig.error_to(rig.q(), p2), 1.5 * rig.cfg.controller.goals.tolerance_rad);
  // 1 rejected, 2 bad arguments, 3 timed out.
  EXPECT_EQ(rig.gazectl({"look-at", "-1", "0", "0"}), 1) << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("behind the head"), std::string::npos) << rig.last_gazectl;
  EXPECT_EQ(rig.gazectl({"look-at", "1", "0"}), 2) << rig.last_gazectl;
  EXPECT_EQ(rig.gazectl({"spin"}), 2) << rig.last_gazectl;
  EXPECT_EQ(rig.gazectl({"look-at", "1.0", "0.5", "0.4", "--wait", "--timeout", "0.05"}), 3) << rig.last_gazectl;
  EXPECT_EQ(rig.gazectl({"status"}), 0);
  EXPECT_NE(rig.last_gazectl.find("FIXATING"), std::string::npos) << rig.last_gazectl;
  // HOME: the servo's joints at the lowest-H0 posture looking straight ahead
  // (the core's, computed here from the same configuration).
  EXPECT_EQ(rig.gazectl({"home", "--wait", "--timeout", "8"}), 0) << rig.last_gazectl;
  const GazeController reference(*rig.cfg.head, rig.cfg.controller);
  EXPECT_LT((rig.q() - reference.home_posture()).cwiseAbs().maxCoeff(),
            rig.cfg.controller.goals.home_joint_tolerance_rad + 2e-3);
}

TEST(GoalsSystem, GazectlWithoutAControllerSaysSo) {
  testing::use_loopback_domain(99);  // nothing runs there
  const std::string dir = testing::test_dir("goals_no_controller");
  testing::ProcessGroup procs;
  const size_t i = procs.start("gazectl", {bin("gazectl"), "--connect-timeout", "0.5", "home"}, dir + "/gazectl.log");
  const int st = procs.wait(i, 15s);
  ASSERT_TRUE(st >= 0 && WIFEXITED(st)) << "gazectl did not end";
  EXPECT_EQ(WEXITSTATUS(st), 4) << testing::ProcessGroup::read_file(dir + "/gazectl.log");
}

TEST(GoalsSystem, NeckBlockedMovesOnlyTheEyesAndPreemptionIsReported) {
  GoalRig rig(92, "goals_lock");
  ASSERT_TRUE(rig.client->wait_for_controller(15.0)) << rig.logs();
  // Relax first: the head comes to rest where it is.
  const uint64_t r = rig.client->relax();
  ASSERT_EQ(rig.client->wait_accepted(r, 3.0).outcome, Client::Outcome::kAccepted);
  std::this_thread::sleep_for(300ms);
  const VecJ q0 = rig.q();
  GoalOptions o;
  o.lock_mask = 0b001111;  // neck pitch, roll, yaw, head tilt
  const Eigen::Vector3d p(1.0, 0.4, 0.3);
  const uint64_t g = rig.client->look_at(p, o);
  ASSERT_EQ(rig.client->wait_motion_done(g, 5.0).outcome, Client::Outcome::kDone) << rig.logs();
  const VecJ q1 = rig.q();
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(q1[i], q0[i], 2e-3) << "neck joint " << i << " moved";
  EXPECT_GT((q1.tail(2) - q0.tail(2)).norm(), 0.1);
  EXPECT_LT(rig.error_to(q1, p), 1.5 * rig.cfg.controller.goals.tolerance_rad);
  // Out of the eyes' reach: rejected with its reason.
  const uint64_t far = rig.client->look_at({1.0, 1.2, 0.0}, o);
  const Client::Result rf = rig.client->wait_accepted(far, 3.0);
  EXPECT_EQ(rf.outcome, Client::Outcome::kRejected);
  EXPECT_EQ(rf.reason, GoalRejectReason::kOutOfReach) << rf.text;
  // A second goal preempts the first: GOAL_PREEMPTED for the first.
  const uint64_t a = rig.client->look_at({1.0, -0.3, 0.0});
  std::this_thread::sleep_for(60ms);
  const uint64_t b = rig.client->look_at({1.0, 0.2, 0.2});
  EXPECT_EQ(rig.client->wait_motion_done(a, 3.0).outcome, Client::Outcome::kPreempted);
  EXPECT_EQ(rig.client->wait_motion_done(b, 5.0).outcome, Client::Outcome::kDone);
}

TEST(GoalsSystem, HoldKeepsTheFixationWhileTheTargetMovesAndTrackSwitchesTargets) {
  GoalRig rig(93, "goals_hold_track", "paper", {"point:1.2,-0.4,0.3"});
  ASSERT_TRUE(rig.client->wait_for_controller(15.0)) << rig.logs();
  std::this_thread::sleep_for(1000ms);  // tracking target 0 at rest (lead-in of the paper's trajectory)
  const uint64_t h = rig.client->hold();
  ASSERT_EQ(rig.client->wait_accepted(h, 3.0).outcome, Client::Outcome::kAccepted);
  std::this_thread::sleep_for(300ms);
  KinematicsData k;
  forward_kinematics(*rig.cfg.head, rig.q(), k);
  const Eigen::Vector3d held = k.p_m + k.n * 1.1;  // the paper's plane
  double worst = 0.0;
  for (int i = 0; i < 30; ++i) {  // 3 s, while the target moves on the ellipse
    worst = std::max(worst, rig.error_to(rig.q(100ms), held));
  }
  EXPECT_LT(worst, 1.0 * kDeg);
  // Track target 1 (at rest at (1.2, -0.4, 0.3)), then back to target 0.
  const uint64_t t1 = rig.client->track(1);
  ASSERT_EQ(rig.client->wait_accepted(t1, 3.0).outcome, Client::Outcome::kAccepted) << rig.logs();
  ASSERT_EQ(rig.client->wait_motion_done(t1, 5.0).outcome, Client::Outcome::kDone);
  EXPECT_LT(rig.error_to(rig.q(), {1.2, -0.4, 0.3}), 1.0 * kDeg);
  const uint64_t t0 = rig.client->track(0);
  ASSERT_EQ(rig.client->wait_accepted(t0, 3.0).outcome, Client::Outcome::kAccepted);
  gaze_msgs_ControllerStatus st{};
  std::this_thread::sleep_for(500ms);
  ASSERT_TRUE(rig.client->status(st, 2.0));
  EXPECT_EQ(st.tracked_target_id, 0u);
  EXPECT_EQ(st.goal_mode, gaze_msgs_GOAL_TRACK_TARGET);
  // Unknown target: rejected.
  const uint64_t t9 = rig.client->track(9);
  EXPECT_EQ(rig.client->wait_accepted(t9, 3.0).reason, GoalRejectReason::kUnknownTarget);
}

TEST(GoalsSystem, HostileGoalsAreRejectedAndNeverMoveTheHead) {
  GoalRig rig(94, "goals_hostile");
  ASSERT_TRUE(rig.client->wait_for_controller(15.0)) << rig.logs();
  const uint64_t r = rig.client->relax();
  ASSERT_EQ(rig.client->wait_accepted(r, 3.0).outcome, Client::Outcome::kAccepted);
  std::this_thread::sleep_for(300ms);
  const VecJ q0 = rig.q();
  // Raw samples, as a broken or hostile application would write them.
  const dds::SystemQos qos = dds::system_qos(rig.cfg);
  dds::Writer<gaze_msgs_GazeGoal> w(*rig.participant, dds::topic::kGoal, qos.goal);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::pair<gaze_msgs_GazeGoal, GoalRejectReason>> cases;
  uint64_t seq = 100;
  auto base = [&](gaze_msgs_GoalMode m) {
    gaze_msgs_GazeGoal g{};
    g.client_id = 5;
    g.goal_seq = ++seq;
    g.mode = m;
    g.point_m[0] = 1.0;
    return g;
  };
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); g.point_m[1] = nan; cases.push_back({g, GoalRejectReason::kNotFinite}); }
  // Enum values outside the IDL's (C enums are int-sized on the wire).
  auto raw = [](auto& field, int v) { std::memcpy(&field, &v, sizeof v); };
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); raw(g.mode, 99); cases.push_back({g, GoalRejectReason::kUnknownMode}); }
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); raw(g.mode, 259); cases.push_back({g, GoalRejectReason::kUnknownMode}); }
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); g.point_m[0] = -0.3; cases.push_back({g, GoalRejectReason::kBehindHead}); }
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); raw(g.frame, 7); cases.push_back({g, GoalRejectReason::kUnknownFrame}); }
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); g.lock_mask = 0x3F; cases.push_back({g, GoalRejectReason::kAllJointsLocked}); }
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_PIXEL); g.pixel_px[0] = 5000; g.depth_m = 1; cases.push_back({g, GoalRejectReason::kPixelOutsideImage}); }
  { auto g = base(gaze_msgs_GOAL_TRACK_TARGET); g.target_id = 1234; cases.push_back({g, GoalRejectReason::kUnknownTarget}); }
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); g.client_id = 0; cases.push_back({g, GoalRejectReason::kBadIdentity}); }
  { auto g = base(gaze_msgs_GOAL_LOOK_AT_POINT); g.goal_seq = 3; cases.push_back({g, GoalRejectReason::kStaleSequence}); }
  for (auto& c : cases) {
    ASSERT_TRUE(w.write(c.first));
    std::this_thread::sleep_for(40ms);  // keep within the reader's history of 16
  }
  std::map<uint64_t, GoalRejectReason> got;
  gaze_msgs_GazeEvent e;
  const auto end = std::chrono::steady_clock::now() + 5s;
  while (got.size() < cases.size() - 3 && std::chrono::steady_clock::now() < end) {
    if (!rig.client->next_event(e, 0.2)) continue;
    if (e.type == gaze_msgs_EVENT_GOAL_REJECTED && (e.client_id == 5 || e.client_id == 0)) {
      got[e.goal_seq] = static_cast<GoalRejectReason>(e.reason);
    }
    // (The client's own events come too: its waits take none, docs/GOALS.md "Events".)
    if (e.client_id == 5 || e.client_id == 0) {
      ASSERT_NE(e.type, gaze_msgs_EVENT_GOAL_ACCEPTED) << "a hostile goal was accepted: " << e.text;
    }
  }
  for (auto& c : cases) {
    if (c.second == GoalRejectReason::kUnknownMode || c.second == GoalRejectReason::kUnknownFrame) {
      // Cyclone drops a sample whose enum is outside the IDL's at
      // deserialisation: it never reaches the controller (nothing to answer).
      EXPECT_EQ(got.count(c.first.goal_seq), 0u);
      continue;
    }
    ASSERT_EQ(got.count(c.first.goal_seq), 1u) << "no GOAL_REJECTED for seq " << c.first.goal_seq;
    EXPECT_EQ(got[c.first.goal_seq], c.second) << "seq " << c.first.goal_seq;
  }
  // The head did not move (the servo's own state).
  EXPECT_LT((rig.q() - q0).cwiseAbs().maxCoeff(), 1e-3);
}

}  // namespace
}  // namespace gaze
