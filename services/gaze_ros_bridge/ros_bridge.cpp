#include "ros_bridge.hpp"

#include <climits>
#include <stdexcept>

namespace gaze::ros_bridge {

std::string ros_namespace(const std::string& robot_id) {
  auto alpha = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_'; };
  auto digit = [](char c) { return c >= '0' && c <= '9'; };
  bool ok = !robot_id.empty() && alpha(robot_id[0]);
  for (char c : robot_id) ok = ok && (alpha(c) || digit(c));
  if (!ok) {
    throw std::invalid_argument("robot id '" + robot_id +
                                "' is not a ROS 2 namespace: expected letters, digits and '_', not starting with a digit "
                                "(system.robot_id or GAZE_ROBOT_ID; '-' is not allowed in ROS names)");
  }
  return robot_id;
}

std::string dds_topic_name(const std::string& ns, const std::string& name) { return "rt/" + ns + "/" + name; }

bool to_ros_time(int64_t stamp_ns, builtin_interfaces_msg_dds__Time_& out) {
  if (stamp_ns < 0) return false;
  const int64_t sec = stamp_ns / 1000000000LL;
  if (sec > INT32_MAX) return false;
  out.sec = static_cast<int32_t>(sec);
  out.nanosec = static_cast<uint32_t>(stamp_ns % 1000000000LL);
  return true;
}

RosJointState::RosJointState(const HeadModel& head) {
  const size_t n = static_cast<size_t>(head.dof());
  names_.reserve(n);
  for (const Joint& j : head.joints()) names_.push_back(j.name);
  for (std::string& s : names_) name_ptrs_.push_back(s.data());
  position_rad_.assign(n, 0.0);
  velocity_rad_s_.assign(n, 0.0);
  // The buffers stay ours (_release false): dds_write only reads them.
  msg_.header.frame_id = frame_id_.data();
  msg_.name._buffer = name_ptrs_.data();
  msg_.name._length = msg_.name._maximum = static_cast<uint32_t>(n);
  msg_.position._buffer = position_rad_.data();
  msg_.position._length = msg_.position._maximum = static_cast<uint32_t>(n);
  msg_.velocity._buffer = velocity_rad_s_.data();
  msg_.velocity._length = msg_.velocity._maximum = static_cast<uint32_t>(n);
  msg_.effort._buffer = nullptr;  // no effort measured: an empty array, as ROS allows
  msg_.effort._length = msg_.effort._maximum = 0;
}

bool RosJointState::fill(const gaze_msgs_JointState& s) {
  const size_t n = position_rad_.size();
  if (s.n_joints != n || n > sizeof(s.position_rad) / sizeof(s.position_rad[0])) return false;
  builtin_interfaces_msg_dds__Time_ t{};
  if (!to_ros_time(s.stamp_ns, t)) return false;
  msg_.header.stamp = t;
  for (size_t i = 0; i < n; ++i) {
    position_rad_[i] = s.position_rad[i];
    velocity_rad_s_[i] = s.velocity_rad_s[i];
  }
  return true;
}

RosWriter::RosWriter(dds::Participant& p, const dds_topic_descriptor_t* desc, const std::string& dds_topic,
                     RosQosKind kind) {
  dds::QosSpec spec;
  spec.reliable = true;
  spec.history_depth = kind == RosQosKind::kDefault ? 10 : 1;
  spec.transient_local = kind == RosQosKind::kLatchedLatest;
  dds_qos_t* qos = dds::make_qos(spec);
  // XCDR1 only, said explicitly: Cyclone would otherwise announce XCDR1 and
  // XCDR2 (it writes the first); a ROS 2 reader accepts XCDR1 (rmw_cyclonedds).
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos, 1, xcdr1);
  const dds_entity_t topic = p.topic(desc, dds_topic.c_str());
  // On the participant: its implicit publisher, with no partition (ROS 2's),
  // not the robot partition of the participant's own publisher.
  writer_ = dds_create_writer(p.id(), topic, qos, nullptr);
  dds_delete_qos(qos);
  dds::check(writer_, ("dds_create_writer " + dds_topic).c_str());
}

RosWriter::~RosWriter() {
  if (writer_ > 0) dds_delete(writer_);
}

bool RosWriter::write(const void* sample) {
  if (dds_write(writer_, sample) < 0) {
    ++failed_;
    return false;
  }
  ++written_;
  return true;
}

}  // namespace gaze::ros_bridge
