// Application goals against the running system (docs/GOALS.md): the real
// servo_gateway (simulated head), gaze_controller and vision_gateway
// (simulated camera, two targets) as processes on the loopback configuration,
// steered with gaze::Client and with the gazectl executable. Every result is
// judged on the servo gateway's joint state, read by this test's own reader
// (the head's applied state), against the true geometry of the goal.
#include "gaze/base_motion_sim.hpp"
#include "gaze/config.hpp"
#include "gaze/dds/client.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/kinematics.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sstream>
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
  /// model: the services' --model (empty: the configuration's); vision_args: more for the vision gateway.
  GoalRig(int domain, const std::string& name, const std::string& trajectory = "static",
          const std::vector<std::string>& extra_targets = {}, const std::string& model = "",
          const std::vector<std::string>& vision_args = {}) {
    testing::use_loopback_domain(domain);
    dir = testing::test_dir(name);
    cfg = load_config(testing::source_dir() + "/config/gaze.yaml", model);
    std::vector<std::string> model_arg;
    if (!model.empty()) model_arg = {"--model", model};
    auto with_model = [&](std::vector<std::string> argv) {
      argv.insert(argv.end(), model_arg.begin(), model_arg.end());
      return argv;
    };
    // Real-time scheduling as deployed (the tests run as root, like CI):
    // SCHED_OTHER on a loaded machine ages the joint state out now and then.
    procs.start("servo_gateway", with_model({bin("servo_gateway")}), dir + "/servo_gateway.log");
    procs.start("gaze_controller", with_model({bin("gaze_controller")}), dir + "/gaze_controller.log");
    std::vector<std::string> vis =
        with_model({bin("vision_gateway"), "--source", "sim", "--trajectory", trajectory, "--min-readers", "1"});
    for (const std::string& e : extra_targets) {
      vis.push_back("--extra-target");
      vis.push_back(e);
    }
    vis.insert(vis.end(), vision_args.begin(), vision_args.end());
    procs.start("vision_gateway", vis, dir + "/vision_gateway.log");
    participant = std::make_unique<dds::Participant>("goals_test", domain);
    dds::QosSpec q = dds::system_qos(cfg).joint_state;
    q.deadline_s = 0.0;
    js = std::make_unique<dds::Reader<gaze_msgs_JointState>>(*participant, dds::topic::kJointState, q);
    client = std::make_unique<Client>(cfg, 77);
  }

  std::string logs() {
    std::string s;
    for (const char* f : {"gaze_controller", "servo_gateway", "vision_gateway", "gaze_sim_base"}) {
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

// gazectl against the 7-joint head (issue 23, part 6), the controller and
// servos on --model 7dof, gazectl without --model (the file's model has 6
// joints): a --lock is resolved on the controller's head and the reply names
// the joints locked; global options after the subcommand; --domain; the
// exit status of configuration errors; the texts. Domain 89 (99: nothing).
// Catches: locks resolved on gazectl's own 6-joint model (eye_right_pan
// unknown, exit 2; --lock eyes naming eye_pan), options after the
// subcommand refused, --domain ignored (the controller on 89 would answer),
// GAZE_DDS_DOMAIN=999 exiting 4, "behind the head" for a point above it,
// event texts that repeat their type.
TEST(GoalsSystem, GazectlResolvesLocksOnTheControllersHeadAndTakesGlobalOptionsAnywhere) {
  GoalRig rig(89, "goals_gazectl_7dof", "static", {}, "7dof");
  ASSERT_EQ(rig.cfg.head->dof(), 7);
  ASSERT_TRUE(rig.client->wait_for_controller(15.0)) << rig.logs();
  const uint64_t r = rig.client->relax();
  ASSERT_EQ(rig.client->wait_accepted(r, 3.0).outcome, Client::Outcome::kAccepted) << rig.logs();
  std::this_thread::sleep_for(300ms);
  const VecJ q0 = rig.q();
  ASSERT_EQ(q0.size(), 7);
  const std::string config = testing::source_dir() + "/config/gaze.yaml";
  // A joint only the 7-joint head has, global options after the subcommand.
  const Eigen::Vector3d p(1.0, 0.2, 0.1);
  EXPECT_EQ(rig.gazectl({"look-at", "1.0", "0.2", "0.1", "--lock", "eye_right_pan", "--wait", "--timeout", "8",
                         "--connect-timeout", "5", "--config", config}),
            0)
      << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("locked eye_right_pan (6) (models.7dof, the controller's 7 joints)"), std::string::npos)
      << rig.last_gazectl;
  const VecJ q1 = rig.q();
  EXPECT_NEAR(q1[6], q0[6], 2e-3) << "the locked right eye pan moved (the servo's joint state)";
  EXPECT_GT((q1 - q0).norm(), 0.1) << "nothing moved";
  EXPECT_LT(rig.error_to(q1, p), 1.5 * rig.cfg.controller.goals.tolerance_rad);
  // --lock eyes: the three eye joints of this head, named (accepted or out of reach alike).
  const int eyes = rig.gazectl({"look-at", "1.0", "-0.1", "0.1", "--lock", "eyes"});
  EXPECT_TRUE(eyes == 0 || eyes == 1) << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("locked eye_tilt (4), eye_left_pan (5), eye_right_pan (6)"), std::string::npos)
      << rig.last_gazectl;
  // Straight above: "above the head", not "behind".
  EXPECT_EQ(rig.gazectl({"look-at", "0", "0", "1"}), 1) << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("above the head"), std::string::npos) << rig.last_gazectl;
  EXPECT_EQ(rig.last_gazectl.find("behind"), std::string::npos) << rig.last_gazectl;
  // Every event says more than its type (the history of the goals above).
  EXPECT_EQ(rig.gazectl({"events", "--json", "--count", "10", "--duration", "3"}), 0) << rig.last_gazectl;
  std::istringstream lines(rig.last_gazectl);
  int n = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] != '{') continue;
    const nlohmann::json e = nlohmann::json::parse(line);
    const std::string type = e["type"], text = e["text"];
    ++n;
    EXPECT_GT(text.size(), 10u) << line;
    EXPECT_EQ(text.find(type), std::string::npos) << "the text repeats the type: " << line;
  }
  EXPECT_GE(n, 5) << rig.last_gazectl;
  // --domain after the subcommand: nothing on 99 (the controller on 89 would answer), within the 0.5 s asked for.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(rig.gazectl({"home", "--domain", "99", "--connect-timeout", "0.5"}), 4) << rig.last_gazectl;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.5);
  EXPECT_NE(rig.last_gazectl.find("no gaze controller found on DDS domain 99 within 0.5 s"), std::string::npos)
      << rig.last_gazectl;
  // Configuration errors: 2.
  setenv("GAZE_DDS_DOMAIN", "999", 1);
  EXPECT_EQ(rig.gazectl({"status"}), 2) << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("GAZE_DDS_DOMAIN: expected an integer in [0, 230], got '999'"), std::string::npos)
      << rig.last_gazectl;
  setenv("GAZE_DDS_DOMAIN", "89", 1);
  EXPECT_EQ(rig.gazectl({"status", "--domain", "231"}), 2) << rig.last_gazectl;
  EXPECT_EQ(rig.gazectl({"status", "--model", "9dof"}), 2) << rig.last_gazectl;
  EXPECT_EQ(rig.gazectl({"look-at", "1", "0", "0", "--lock", "no_such_joint"}), 2) << rig.last_gazectl;
  // ... and the model chosen against the controller's: refused, not half-applied.
  EXPECT_EQ(rig.gazectl({"look-at", "1", "0", "0", "--lock", "eyes", "--model", "6dof"}), 2) << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("the controller's head has 7 joints"), std::string::npos) << rig.last_gazectl;
  // Defaults in the help.
  EXPECT_EQ(rig.gazectl({"look-at", "--help"}), 0);
  EXPECT_NE(rig.last_gazectl.find("--timeout FLOAT:FLOAT in [0 - 3600]=10"), std::string::npos) << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("before or after the subcommand"), std::string::npos) << rig.last_gazectl;
  EXPECT_EQ(rig.gazectl({"--help"}), 0);
  EXPECT_NE(rig.last_gazectl.find("--connect-timeout FLOAT:FLOAT in [0.1 - 60]=3"), std::string::npos) << rig.last_gazectl;
  EXPECT_NE(rig.last_gazectl.find("--domain"), std::string::npos) << rig.last_gazectl;
}

/// The head's applied joint states (stamp, q) for about duration.
std::vector<std::pair<int64_t, VecJ>> joint_states_for(GoalRig& rig, std::chrono::milliseconds duration) {
  std::vector<std::pair<int64_t, VecJ>> out;
  const auto end = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < end) {
    gaze_msgs_JointState s{};
    if (rig.js->take_newest(s)) {
      VecJ q = VecJ::Zero(rig.cfg.head->dof());
      for (int i = 0; i < rig.cfg.head->dof(); ++i) q[i] = s.position_rad[i];
      out.emplace_back(s.stamp_ns, q);
    }
    std::this_thread::sleep_for(20ms);
  }
  return out;
}

// LOOK_AT_POINT in the world frame across the services (issue 23, part 5):
// the simulated torso yawing +-20 deg at 0.5 Hz under the head (gaze_sim_base
// on gaze/base_motion, the camera on the same base), on domain 90. Judged on
// the servo's applied joint state and the simulator's true base pose at each
// state's instant (the torso-yaw function of gaze_simulator on the base's
// time origin, not the samples the controller had): the gaze stays on the
// world point; the same numbers as a head-base-frame goal do not. Also: a
// world goal before any base motion is refused with its reason.
// Catches: a world point taken as a B point (the base-frame figure), the
// mapping done once at acceptance, a sign error of the pose, a world frame
// accepted without a stream.
TEST(GoalsSystem, AWorldPointStaysFixatedWhileTheTorsoYaws) {
  GoalRig rig(90, "goals_world_frame", "static", {}, "", {"--base-motion", "torso-yaw"});
  ASSERT_TRUE(rig.client->wait_for_controller(15.0)) << rig.logs();
  const Eigen::Vector3d p_w(1.2, 0.15, 0.2);
  const uint64_t early = rig.client->look_at(p_w, {}, GoalFrame::kWorld);
  const Client::Result re = rig.client->wait_accepted(early, 3.0);
  EXPECT_EQ(re.outcome, Client::Outcome::kRejected);
  EXPECT_EQ(re.reason, GoalRejectReason::kUnknownFrame);
  EXPECT_NE(re.text.find("frame world needs a fresh base-motion stream"), std::string::npos) << re.text;
  EXPECT_EQ(rig.gazectl({"look-at", "1.2", "0.15", "0.2", "--frame", "world"}), 1) << rig.last_gazectl;

  rig.procs.start("gaze_sim_base", {bin("gaze_sim_base"), "--base-motion", "torso-yaw"}, rig.dir + "/gaze_sim_base.log");
  // The base's time origin: stamp minus trajectory time of its samples.
  dds::Reader<gaze_msgs_BaseMotion> bm(*rig.participant, dds::topic::kBaseMotion, dds::system_qos(rig.cfg).base_motion);
  gaze_msgs_BaseMotion b{};
  const auto end = std::chrono::steady_clock::now() + 15s;
  bool got = false;
  while (!got && std::chrono::steady_clock::now() < end) {
    got = bm.take_newest(b);
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(got) << "no gaze/base_motion" << rig.logs();
  const int64_t origin_ns = b.stamp_ns - static_cast<int64_t>(std::llround(b.trajectory_time_s * 1e9));
  const std::unique_ptr<BaseMotionSource> truth = make_base_motion("torso-yaw");
  auto worst_off = [&](const std::vector<std::pair<int64_t, VecJ>>& states, double& swing) {
    double worst = 0.0;
    swing = 0.0;
    for (const auto& [stamp, q] : states) {
      const BaseMotion base = truth->at(static_cast<double>(stamp - origin_ns) * 1e-9);
      const Eigen::Vector3d p_b = to_base(base, p_w);
      worst = std::max(worst, rig.error_to(q, p_b));
      swing = std::max(swing, std::atan2(p_b.cross(p_w).norm(), p_b.dot(p_w)));
    }
    return worst;
  };

  // The world goal, with gazectl: reached, then held for 6 s (3 torso periods).
  int rc = -1;
  for (int i = 0; i < 10 && rc != 0; ++i) {  // until the controller compensates (its first fresh samples)
    rc = rig.gazectl({"look-at", "1.2", "0.15", "0.2", "--frame", "world", "--wait", "--timeout", "8"});
    if (rc != 0) std::this_thread::sleep_for(300ms);
  }
  ASSERT_EQ(rc, 0) << rig.last_gazectl << rig.logs();
  EXPECT_NE(rig.last_gazectl.find("motion done"), std::string::npos) << rig.last_gazectl;
  double swing_w = 0.0, swing_b = 0.0;
  const double world_err = worst_off(joint_states_for(rig, 6000ms), swing_w);
  // The same numbers in the head base frame: carried with the torso.
  const uint64_t g = rig.client->look_at(p_w);
  ASSERT_EQ(rig.client->wait_accepted(g, 3.0).outcome, Client::Outcome::kAccepted);
  std::this_thread::sleep_for(1000ms);
  const double base_err = worst_off(joint_states_for(rig, 4000ms), swing_b);
  std::printf("distributed, torso-yaw: world goal %.2f deg max off the world point (it swung %.1f deg in B); "
              "head-base goal %.2f deg\n",
              world_err / kDeg, swing_w / kDeg, base_err / kDeg);
  EXPECT_GT(swing_w, 15.0 * kDeg) << "the torso did not yaw";
  EXPECT_LT(world_err, 2.0 * kDeg) << rig.logs();
  EXPECT_GT(base_err, 12.0 * kDeg);
}

}  // namespace
}  // namespace gaze
