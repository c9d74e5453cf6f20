// The bridge's conversions alone (services/gaze_ros_bridge/ros_bridge.hpp):
// the ROS namespace of a robot id, ROS Time from our stamps, the JointState
// message from our sample and its counted refusals. No DDS traffic.
#include "ros_bridge.hpp"

#include "gaze/config.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>

#include <climits>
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

}  // namespace
}  // namespace gaze::ros_bridge
