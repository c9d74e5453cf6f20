#pragma once
/// gaze_ros_bridge: the head's state as ROS 2 topics, on the same DDS domain,
/// with no ROS installed (rmw_cyclonedds's names and wire layout:
/// idl/ros2/ros2_msgs.idl; docs/ROS2.md). A process of its own, optional:
/// the control loop never depends on it.
///
/// Topics (namespace <ns> = the robot id, system.robot_id or GAZE_ROBOT_ID;
/// ROS QoS "default" = reliable, volatile, keep last 10; docs/ROS2.md):
///   reads  gaze/joint_state          ours                          5 ms  robot partition, keep last 16 (all forwarded)
///   reads  gaze/controller_status    ours                         30 ms  robot partition, the newest
///   reads  gaze/health               ours                          1 s   robot partition
///   writes rt/<ns>/joint_states      sensor_msgs/JointState        5 ms  one per joint state: the URDF's joint
///                                                                        names, position [rad], velocity [rad/s],
///                                                                        stamp = the sample's; default QoS
///   writes rt/<ns>/robot_description std_msgs/String               once  the URDF; reliable, transient local,
///                                                                        keep last 1 (robot_state_publisher's)
///   writes rt/tf                     tf2_msgs/TFMessage            5 ms  the moving joints, one message per joint
///                                                                        state, its stamp; keep last 100
///   writes rt/tf_static              tf2_msgs/TFMessage            once  the fixed joints and the cameras' optical
///                                                                        frames; reliable, transient local, keep last 1
///   writes rt/<ns>/target_point      geometry_msgs/PointStamped   30 ms  the controller's target estimate [m], frame
///                                                                        the base link, stamp the cycle's; default QoS
///   writes rt/<ns>/fixation_point    geometry_msgs/PointStamped   30 ms  where the gaze is [m], same frame and stamp
///   writes rt/diagnostics            diagnostic_msgs/DiagnosticArray 1 s  every service's health (RosDiagnostics)
///   reads  rt/<ns>/look_at           geometry_msgs/PointStamped    -     a LOOK_AT_POINT goal (look_at_goal's
///                                                                        frames), through the controller's checks
/// tf and tf_static are global names in ROS (not namespaced), like
/// /diagnostics; frame ids are the URDF's link names.
/// Failure reactions: a joint state with a joint count other than the URDF's,
/// or a stamp outside ROS's Time (negative, past 2038), is not forwarded and
/// is counted (rejected); a write that fails is counted; a look_at with a
/// coordinate that is not finite or in an unknown frame is refused, logged and
/// counted, and the head does not move. A robot id that is not a valid ROS
/// name token fails start-up with the reason (exit status 2).
#include "gaze/dds/dds.hpp"
#include "gaze/goal_types.hpp"
#include "gaze/head_model.hpp"
#include "gaze/urdf_tree.hpp"
#include "ros2_msgs.h"

#include <Eigen/Geometry>

#include <cstdint>
#include <deque>
#include <map>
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

/// A ROS quaternion (x, y, z, w) of a rotation.
geometry_msgs_msg_dds__Quaternion_ to_ros_quaternion(const Eigen::Matrix3d& r);

/// The head's transform tree as tf2_msgs/TFMessage, robot_state_publisher's
/// way: every fixed joint of the URDF (and an optical frame under each
/// camera link) once, on tf_static; every moving joint from each joint state,
/// on tf. Frame ids are the URDF's link names. Buffers sized once.
class RosTf {
 public:
  /// camera_links: the links that get a child "<link>_optical_frame"
  /// (ROS camera convention: z forward, x right, y down; our camera frames
  /// look along x with z up). Joints that move but are not in the head
  /// model's joint state are left out and listed in unpublished().
  RosTf(const std::vector<UrdfTreeJoint>& tree, const HeadModel& head, const std::vector<std::string>& camera_links);
  RosTf(const RosTf&) = delete;
  RosTf& operator=(const RosTf&) = delete;
  /// The static transforms, stamped stamp_ns (false: the stamp does not fit).
  bool fill_static(int64_t stamp_ns);
  const tf2_msgs_msg_dds__TFMessage_& static_msg() const { return static_msg_; }
  /// The moving joints' transforms at s (false: wrong joint count or stamp).
  bool fill(const gaze_msgs_JointState& s);
  const tf2_msgs_msg_dds__TFMessage_& msg() const { return msg_; }
  const std::vector<std::string>& unpublished() const { return unpublished_; }

 private:
  geometry_msgs_msg_dds__TransformStamped_ stamped(const std::string& parent, const std::string& child);
  std::deque<std::string> strings_;  ///< frame ids (a deque: the pointers into it stay valid)
  std::vector<geometry_msgs_msg_dds__TransformStamped_> static_, moving_;
  std::vector<const UrdfTreeJoint*> moving_joint_;
  std::vector<int> state_index_;  ///< of each moving joint in the joint state
  std::vector<std::string> unpublished_;
  tf2_msgs_msg_dds__TFMessage_ static_msg_{}, msg_{};
};

/// A geometry_msgs/PointStamped in one frame.
class RosPoint {
 public:
  explicit RosPoint(std::string frame_id);
  /// false: the stamp does not fit or a coordinate is not finite.
  bool fill(int64_t stamp_ns, const double point_m[3]);
  const geometry_msgs_msg_dds__PointStamped_& msg() const { return msg_; }

 private:
  std::string frame_id_;
  geometry_msgs_msg_dds__PointStamped_ msg_{};
};

/// diagnostic_msgs/DiagnosticStatus levels.
enum class DiagLevel : uint8_t { kOk = 0, kWarn = 1, kError = 2, kStale = 3 };

/// Each service's gaze/health as one DiagnosticStatus of a DiagnosticArray
/// (docs/ROS2.md "Diagnostics"): name "gaze/<service>[/<instance>]",
/// hardware_id the robot id, message the service's state, values its
/// counters. Level: ERROR when the state says INTRUSION, FAULT,
/// NO_BOARD_REPLY or STALLED, or a topic has incompatible QoS; WARN when a
/// deadline, liveliness, lost-sample or rejection counter grew since the
/// service's previous report, or the state says STOPPING, NO_, LOST, STALE or
/// waiting; STALE when its last report is older than stale_after_s or it said
/// it stopped; OK otherwise.
class RosDiagnostics {
 public:
  RosDiagnostics(std::string hardware_id, double stale_after_s);
  void update(const gaze_msgs_ServiceHealth& h, int64_t now_mono_ns);
  /// The array of every service seen so far (false: the stamp does not fit).
  bool fill(int64_t stamp_ns, int64_t now_mono_ns);
  const diagnostic_msgs_msg_dds__DiagnosticArray_& msg() const { return msg_; }
  /// The level of a service's report (the rules above, without staleness).
  static DiagLevel level_of(const std::string& state, bool counters_grew, bool incompatible_qos);

 private:
  struct Entry {
    gaze_msgs_ServiceHealth last{};
    int64_t receive_mono_ns = 0;
    bool counters_grew = false;
  };
  std::string hardware_id_;
  int64_t stale_after_ns_;
  std::map<std::string, Entry> entries_;
  // The message's storage, rebuilt by fill (once a second).
  std::deque<std::string> strings_;
  std::vector<diagnostic_msgs_msg_dds__DiagnosticStatus_> status_;
  std::vector<std::vector<diagnostic_msgs_msg_dds__KeyValue_>> values_;
  diagnostic_msgs_msg_dds__DiagnosticArray_ msg_{};
};

/// What a look_at point (geometry_msgs/PointStamped) becomes: a LOOK_AT_POINT
/// goal in the head base frame or the world frame, or a refusal with words.
struct LookAtGoal {
  bool ok = false;
  Eigen::Vector3d point_m = Eigen::Vector3d::Zero();
  GoalFrame frame = GoalFrame::kHeadBase;
  std::string why;  ///< the refusal
};

/// The frame rules of look_at: frame_id "" or the base link: frame B as it
/// is; "world": the world frame of gaze/base_motion (the controller refuses
/// it without a fresh stream); any other link of the URDF: carried into B
/// with the joint state q (names: the head model's joints). Anything else,
/// or a coordinate that is not finite, is refused. Where the point is (behind
/// the head, out of reach) is the controller's GoalChecker's to judge.
LookAtGoal look_at_goal(const geometry_msgs_msg_dds__PointStamped_& m, const std::vector<UrdfTreeJoint>& tree,
                        const std::string& base_link, const std::vector<std::string>& names, const std::vector<double>& q);

/// The QoS a ROS 2 topic kind has by default (docs/ROS2.md "QoS").
enum class RosQosKind {
  kDefault,         ///< rmw_qos_profile_default: reliable, volatile, keep last 10
  kLatchedLatest,   ///< robot_description (robot_state_publisher): reliable, transient local, keep last 1
  kTf,              ///< tf (tf2's TransformBroadcaster): reliable, volatile, keep last 100
};

/// The reader QoS of a ROS 2 topic we take (look_at): reliable, volatile,
/// keep last 10, no partition: ROS 2's default subscription. It matches a
/// publisher with ROS's default QoS (`ros2 topic pub`'s too), not a
/// best-effort one (the sensor-data profile).
dds_entity_t ros_reader(dds::Participant& p, const dds_topic_descriptor_t* desc, const std::string& dds_topic);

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
