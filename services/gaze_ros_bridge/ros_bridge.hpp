#pragma once
/// gaze_ros_bridge: the head's state as ROS 2 topics, on the same DDS domain,
/// with no ROS installed (rmw_cyclonedds's names and wire layout:
/// idl/ros2/ros2_msgs.idl; docs/ROS2.md). A process of its own, optional:
/// the control loop never depends on it.
///
/// Topics (namespace <ns> = the robot id, system.robot_id or GAZE_ROBOT_ID):
///   reads  gaze/joint_state        JointState (ours)       5 ms  in the robot's partition, best effort,
///                                                                keep last 16 (every sample forwarded)
///   writes rt/<ns>/joint_states    sensor_msgs/JointState  5 ms  one per sample read: the URDF's joint
///                                                                names, position and velocity [rad, rad/s],
///                                                                stamp = the sample's stamp_ns; no partition;
///                                                                ROS 2 default QoS: reliable, volatile,
///                                                                keep last 10
///   writes rt/<ns>/robot_description std_msgs/String       once  the URDF text; reliable, transient
///                                                                local, keep last 1 (robot_state_publisher's)
/// Failure reactions: a joint state with a joint count other than the URDF's,
/// or a stamp outside ROS's Time (negative, past 2038), is not forwarded and
/// is counted (rejected); a write that fails is counted. A robot id that is
/// not a valid ROS name token fails start-up with the reason (exit status 2).
#include "gaze/dds/dds.hpp"
#include "gaze/head_model.hpp"
#include "ros2_msgs.h"

#include <cstdint>
#include <string>
#include <vector>

namespace gaze::ros_bridge {

/// The ROS 2 namespace of a robot id: the id itself when it is a valid ROS
/// name token (letters, digits, '_', not starting with a digit); else throws
/// std::invalid_argument naming the id and the rule.
std::string ros_namespace(const std::string& robot_id);

/// DDS topic name of ROS topic /<ns>/<name> (rmw_cyclonedds: prefix "rt").
std::string dds_topic_name(const std::string& ns, const std::string& name);

/// ROS Time of a realtime stamp [ns]; false when it does not fit
/// (negative, or seconds beyond int32).
bool to_ros_time(int64_t stamp_ns, builtin_interfaces_msg_dds__Time_& out);

/// A sensor_msgs/JointState sample whose buffers belong to this object,
/// sized once from the head model (no allocation per sample).
class RosJointState {
 public:
  explicit RosJointState(const HeadModel& head);
  RosJointState(const RosJointState&) = delete;
  RosJointState& operator=(const RosJointState&) = delete;
  /// Fills the message from our sample; false (message unchanged in meaning)
  /// when the joint count differs from the model's or the stamp does not fit.
  bool fill(const gaze_msgs_JointState& s);
  const sensor_msgs_msg_dds__JointState_& msg() const { return msg_; }

 private:
  std::vector<std::string> names_;
  std::vector<char*> name_ptrs_;
  std::vector<double> position_rad_, velocity_rad_s_;
  std::string frame_id_;
  sensor_msgs_msg_dds__JointState_ msg_{};
};

/// The QoS a ROS 2 topic kind has by default (docs/ROS2.md "QoS").
enum class RosQosKind {
  kDefault,         ///< rmw_qos_profile_default: reliable, volatile, keep last 10
  kLatchedLatest,   ///< robot_description (robot_state_publisher): reliable, transient local, keep last 1
};

/// A writer of a ROS 2 topic on the participant's own publisher with no
/// partition (ROS 2 uses none), the QoS of its kind.
class RosWriter {
 public:
  RosWriter(dds::Participant& p, const dds_topic_descriptor_t* desc, const std::string& dds_topic, RosQosKind kind);
  ~RosWriter();
  RosWriter(const RosWriter&) = delete;
  RosWriter& operator=(const RosWriter&) = delete;
  /// dds_write with the current time; false (counted in failed()) on error.
  bool write(const void* sample);
  uint64_t written() const { return written_; }
  uint64_t failed() const { return failed_; }
  dds_entity_t id() const { return writer_; }

 private:
  dds_entity_t writer_ = 0;
  uint64_t written_ = 0, failed_ = 0;
};

}  // namespace gaze::ros_bridge
