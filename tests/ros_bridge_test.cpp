// The bridge's conversions alone (services/gaze_ros_bridge/ros_bridge.hpp):
// the ROS namespace of a robot id, ROS Time from our stamps, the JointState
// message from our sample and its counted refusals. No DDS traffic.
#include "ros_bridge.hpp"

#include "gaze/config.hpp"
#include "gaze/kinematics.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>

#include <climits>
#include <cmath>
#include <cstring>

namespace gaze::ros_bridge {
namespace {

TEST(RosBridge, NamespaceIsTheRobotIdWhenItIsAValidRosToken) {
  EXPECT_EQ(ros_namespace("head0"), "head0");
  EXPECT_EQ(ros_namespace("_h"), "_h");
  EXPECT_EQ(dds_topic_name("head0", "joint_states"), "rt/head0/joint_states");
  for (const char* bad : {"", "0head", "head-0", "a/b", "h.0"}) {
    try {
      ros_namespace(bad);
      ADD_FAILURE() << "'" << bad << "' accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("is not a ROS 2 namespace"), std::string::npos) << e.what();
    }
  }
}

TEST(RosBridge, RosTimeSplitsNanosecondsAndRefusesWhatDoesNotFit) {
  builtin_interfaces_msg_dds__Time_ t{};
  ASSERT_TRUE(to_ros_time(1766527200123456789LL, t));
  EXPECT_EQ(t.sec, 1766527200);
  EXPECT_EQ(t.nanosec, 123456789u);
  ASSERT_TRUE(to_ros_time(0, t));
  EXPECT_EQ(t.sec, 0);
  EXPECT_EQ(t.nanosec, 0u);
  ASSERT_TRUE(to_ros_time(int64_t{INT32_MAX} * 1000000000LL + 999999999LL, t));
  EXPECT_EQ(t.sec, INT32_MAX);
  EXPECT_FALSE(to_ros_time(-1, t));
  EXPECT_FALSE(to_ros_time((int64_t{INT32_MAX} + 1) * 1000000000LL, t));
}

TEST(RosBridge, JointStateCarriesTheUrdfNamesAndTheSampleAndRefusesAWrongJointCount) {
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const HeadModel& head = *cfg.head;
  RosJointState m(head);
  const int n = head.dof();
  ASSERT_EQ(m.msg().name._length, static_cast<uint32_t>(n));
  for (int i = 0; i < n; ++i) EXPECT_STREQ(m.msg().name._buffer[i], head.joint(i).name.c_str());
  gaze_msgs_JointState s{};
  s.stamp_ns = 5000000007LL;
  s.n_joints = static_cast<uint32_t>(n);
  for (int i = 0; i < n; ++i) {
    s.position_rad[i] = 0.1 * i;
    s.velocity_rad_s[i] = -0.01 * i;
  }
  ASSERT_TRUE(m.fill(s));
  EXPECT_EQ(m.msg().header.stamp.sec, 5);
  EXPECT_EQ(m.msg().header.stamp.nanosec, 7u);
  EXPECT_STREQ(m.msg().header.frame_id, "");
  ASSERT_EQ(m.msg().position._length, static_cast<uint32_t>(n));
  ASSERT_EQ(m.msg().velocity._length, static_cast<uint32_t>(n));
  EXPECT_EQ(m.msg().effort._length, 0u);
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(m.msg().position._buffer[i], 0.1 * i);
    EXPECT_EQ(m.msg().velocity._buffer[i], -0.01 * i);
  }
  s.n_joints = static_cast<uint32_t>(n - 1);
  EXPECT_FALSE(m.fill(s)) << "a joint count other than the URDF's";
  s.n_joints = 99;
  EXPECT_FALSE(m.fill(s));
  s.n_joints = static_cast<uint32_t>(n);
  s.stamp_ns = -5;
  EXPECT_FALSE(m.fill(s)) << "a stamp before 1970";
}

TEST(RosBridge, DiagnosticLevelsFollowTheDocumentedRules) {
  using L = DiagLevel;
  EXPECT_EQ(RosDiagnostics::level_of("TRACKING acc 530 stale 0", false, false), L::kOk);
  EXPECT_EQ(RosDiagnostics::level_of("FIXATING cycle 511 skipped 0", false, false), L::kOk);
  EXPECT_EQ(RosDiagnostics::level_of("FIXATING cycle 511 skipped 0", true, false), L::kWarn) << "a counter grew";
  EXPECT_EQ(RosDiagnostics::level_of("TRACKING", false, true), L::kError) << "incompatible QoS";
  EXPECT_EQ(RosDiagnostics::level_of("STOPPING acc 1", false, false), L::kWarn);
  EXPECT_EQ(RosDiagnostics::level_of("NO_TARGET cycle 3", false, false), L::kWarn);
  EXPECT_EQ(RosDiagnostics::level_of("INTRUSION second controller", false, false), L::kError);
  EXPECT_EQ(RosDiagnostics::level_of("FAULT board overcurrent code 3", false, false), L::kError);
  EXPECT_EQ(RosDiagnostics::level_of("sim static t 11.0 s, 220 obs, stopped", false, false), L::kStale);
}

TEST(RosBridge, DiagnosticsGoStaleWithoutReportsAndWarnWhenACounterGrows) {
  RosDiagnostics d("head0", 3.0);
  gaze_msgs_ServiceHealth h{};
  std::strcpy(h.service, "servo_gateway");
  std::strcpy(h.state, "TRACKING acc 1");
  h.n_topics = 1;
  std::strcpy(h.topics[0].topic, "gaze/joint_command");
  d.update(h, 0);
  ASSERT_TRUE(d.fill(1000000000LL, 1'000'000'000));
  ASSERT_EQ(d.msg().status._length, 1u);
  EXPECT_EQ(d.msg().status._buffer[0].level, 0);
  EXPECT_STREQ(d.msg().status._buffer[0].name, "gaze/servo_gateway");
  EXPECT_STREQ(d.msg().status._buffer[0].hardware_id, "head0");
  h.topics[0].deadline_missed = 1;
  d.update(h, 1'000'000'000);
  ASSERT_TRUE(d.fill(2000000000LL, 1'500'000'000));
  EXPECT_EQ(d.msg().status._buffer[0].level, 1) << "deadline_missed grew";
  ASSERT_TRUE(d.fill(6000000000LL, 4'100'000'000));
  EXPECT_EQ(d.msg().status._buffer[0].level, 3) << "no report for 3.1 s";
  EXPECT_EQ(std::string(d.msg().status._buffer[0].message).rfind("no report for 3.1 s", 0), 0u)
      << d.msg().status._buffer[0].message;
}

TEST(RosBridge, LookAtFramesBaseWorldAndUrdfLinksOthersRefused) {
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const auto tree = urdf_tree_from_file(cfg.model.urdf_path);
  std::vector<std::string> names;
  for (const Joint& j : cfg.head->joints()) names.push_back(j.name);
  std::vector<double> q(names.size(), 0.0);
  q[0] = 0.2;  // neck pitch
  geometry_msgs_msg_dds__PointStamped_ m{};
  m.point.x = 1.0;
  m.point.y = 0.1;
  m.point.z = 0.2;
  std::string frame = cfg.model.base_link;
  m.header.frame_id = frame.data();
  LookAtGoal g = look_at_goal(m, tree, cfg.model.base_link, names, q);
  ASSERT_TRUE(g.ok) << g.why;
  EXPECT_EQ(g.frame, GoalFrame::kHeadBase);
  EXPECT_EQ(g.point_m, Eigen::Vector3d(1.0, 0.1, 0.2));
  frame = "world";
  m.header.frame_id = frame.data();
  g = look_at_goal(m, tree, cfg.model.base_link, names, q);
  ASSERT_TRUE(g.ok);
  EXPECT_EQ(g.frame, GoalFrame::kWorld);
  // A camera-frame point: carried into B by the core's forward kinematics.
  frame = cfg.model.camera_link;
  m.header.frame_id = frame.data();
  g = look_at_goal(m, tree, cfg.model.base_link, names, q);
  ASSERT_TRUE(g.ok) << g.why;
  VecJ qq = VecJ::Zero(cfg.head->dof());
  qq[0] = 0.2;
  KinematicsData k;
  forward_kinematics(*cfg.head, qq, k);
  EXPECT_LT((g.point_m - k.T_base_cam * Eigen::Vector3d(1.0, 0.1, 0.2)).norm(), 1e-12);
  frame = "map";
  m.header.frame_id = frame.data();
  g = look_at_goal(m, tree, cfg.model.base_link, names, q);
  EXPECT_FALSE(g.ok);
  EXPECT_NE(g.why.find("unknown frame 'map'"), std::string::npos) << g.why;
  frame = cfg.model.base_link;
  m.header.frame_id = frame.data();
  m.point.y = std::nan("");
  g = look_at_goal(m, tree, cfg.model.base_link, names, q);
  EXPECT_FALSE(g.ok);
  EXPECT_NE(g.why.find("not finite"), std::string::npos) << g.why;
}

}  // namespace
}  // namespace gaze::ros_bridge
