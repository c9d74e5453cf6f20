#include "ros_bridge.hpp"

#include "gaze/dds/net_security.hpp"

#include <climits>
#include <cmath>
#include <cstring>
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

geometry_msgs_msg_dds__Quaternion_ to_ros_quaternion(const Eigen::Matrix3d& r) {
  const Eigen::Quaterniond q(r);
  geometry_msgs_msg_dds__Quaternion_ out{};
  out.x = q.x();
  out.y = q.y();
  out.z = q.z();
  out.w = q.w();
  return out;
}

namespace {

void set_transform(geometry_msgs_msg_dds__TransformStamped_& t, const Eigen::Isometry3d& x) {
  t.transform.translation.x = x.translation().x();
  t.transform.translation.y = x.translation().y();
  t.transform.translation.z = x.translation().z();
  t.transform.rotation = to_ros_quaternion(x.linear());
}

template <typename Seq, typename T>
void point_sequence(Seq& seq, std::vector<T>& v) {
  seq._buffer = v.empty() ? nullptr : v.data();
  seq._length = seq._maximum = static_cast<uint32_t>(v.size());
  seq._release = false;
}

}  // namespace

geometry_msgs_msg_dds__TransformStamped_ RosTf::stamped(const std::string& parent, const std::string& child) {
  geometry_msgs_msg_dds__TransformStamped_ t{};
  t.header.frame_id = strings_.emplace_back(parent).data();
  t.child_frame_id = strings_.emplace_back(child).data();
  t.transform.rotation.w = 1.0;
  return t;
}

RosTf::RosTf(const std::vector<UrdfTreeJoint>& tree, const HeadModel& head, const std::vector<std::string>& camera_links) {
  for (const UrdfTreeJoint& j : tree) {
    if (j.type == UrdfTreeJoint::Type::kFixed) {
      static_.push_back(stamped(j.parent_link, j.child_link));
      set_transform(static_.back(), j.origin);
      continue;
    }
    int index = -1;
    for (int i = 0; i < head.dof(); ++i) {
      if (head.joint(i).name == j.name) index = i;
    }
    if (index < 0) {
      unpublished_.push_back(j.name);
      continue;
    }
    moving_.push_back(stamped(j.parent_link, j.child_link));
    moving_joint_.push_back(&j);
    state_index_.push_back(index);
  }
  // Camera link (x forward, y left, z up) -> optical frame (z forward, x
  // right, y down): columns = the optical axes in the camera link's frame.
  Eigen::Isometry3d optical = Eigen::Isometry3d::Identity();
  optical.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  for (const std::string& cam : camera_links) {
    if (cam.empty()) continue;
    static_.push_back(stamped(cam, cam + "_optical_frame"));
    set_transform(static_.back(), optical);
  }
  point_sequence(static_msg_.transforms, static_);
  point_sequence(msg_.transforms, moving_);
}

bool RosTf::fill_static(int64_t stamp_ns) {
  builtin_interfaces_msg_dds__Time_ t{};
  if (!to_ros_time(stamp_ns, t)) return false;
  for (auto& x : static_) x.header.stamp = t;
  return true;
}

bool RosTf::fill(const gaze_msgs_JointState& s) {
  constexpr size_t kMax = sizeof(s.position_rad) / sizeof(s.position_rad[0]);
  builtin_interfaces_msg_dds__Time_ t{};
  if (!to_ros_time(s.stamp_ns, t) || s.n_joints > kMax) return false;
  for (size_t k = 0; k < moving_.size(); ++k) {
    const int i = state_index_[k];
    if (static_cast<uint32_t>(i) >= s.n_joints) return false;
    moving_[k].header.stamp = t;
    set_transform(moving_[k], moving_joint_[k]->transform(s.position_rad[i]));
  }
  return true;
}

RosPoint::RosPoint(std::string frame_id) : frame_id_(std::move(frame_id)) { msg_.header.frame_id = frame_id_.data(); }

bool RosPoint::fill(int64_t stamp_ns, const double point_m[3]) {
  builtin_interfaces_msg_dds__Time_ t{};
  if (!to_ros_time(stamp_ns, t)) return false;
  if (!(std::isfinite(point_m[0]) && std::isfinite(point_m[1]) && std::isfinite(point_m[2]))) return false;
  msg_.header.stamp = t;
  msg_.point.x = point_m[0];
  msg_.point.y = point_m[1];
  msg_.point.z = point_m[2];
  return true;
}

RosDiagnostics::RosDiagnostics(std::string hardware_id, double stale_after_s)
    : hardware_id_(std::move(hardware_id)), stale_after_ns_(static_cast<int64_t>(stale_after_s * 1e9)) {}

DiagLevel RosDiagnostics::level_of(const std::string& state, bool counters_grew, bool incompatible_qos) {
  auto says = [&state](const char* w) { return state.find(w) != std::string::npos; };
  if (incompatible_qos || says("INTRUSION") || says("FAULT") || says("NO_BOARD_REPLY") || says("STALLED")) {
    return DiagLevel::kError;
  }
  const std::string_view said = dds::without_security_notice(state);  // after "PLAIN NETWORK; " etc.
  if (said.ends_with("stopped") || said.starts_with("stopped")) return DiagLevel::kStale;
  if (says("PLAIN NETWORK") || says("CERT EXPIRES")) return DiagLevel::kWarn;  // docs/SECURITY.md
  if (counters_grew || says("STOPPING") || says("NO_") || says("LOST") || says("STALE") || says("waiting")) {
    return DiagLevel::kWarn;
  }
  return DiagLevel::kOk;
}

namespace {

uint64_t trouble(const gaze_msgs_ServiceHealth& h) {
  uint64_t n = 0;
  for (uint32_t i = 0; i < h.n_topics && i < gaze_msgs_MAX_HEALTH_TOPICS; ++i) {
    const gaze_msgs_TopicHealth& t = h.topics[i];
    n += t.deadline_missed + t.liveliness_lost + t.sample_lost + t.rejected;
  }
  return n;
}

std::string bounded(const char* s, size_t size) { return std::string(s, strnlen(s, size)); }

}  // namespace

void RosDiagnostics::update(const gaze_msgs_ServiceHealth& h, int64_t now_mono_ns) {
  std::string key = bounded(h.service, sizeof h.service);
  if (h.instance_id != 0) key += "/" + std::to_string(h.instance_id);
  auto [it, fresh] = entries_.try_emplace(key);
  Entry& e = it->second;
  e.counters_grew = !fresh && trouble(h) > trouble(e.last);
  e.last = h;
  e.receive_mono_ns = now_mono_ns;
}

bool RosDiagnostics::fill(int64_t stamp_ns, int64_t now_mono_ns) {
  builtin_interfaces_msg_dds__Time_ t{};
  if (!to_ros_time(stamp_ns, t)) return false;
  strings_.clear();
  status_.assign(entries_.size(), diagnostic_msgs_msg_dds__DiagnosticStatus_{});
  values_.assign(entries_.size(), {});
  size_t k = 0;
  for (const auto& [key, e] : entries_) {
    const gaze_msgs_ServiceHealth& h = e.last;
    const std::string state = bounded(h.state, sizeof h.state);
    bool incompatible = false;
    auto& kv = values_[k];
    auto add = [&](const std::string& name, const std::string& value) {
      diagnostic_msgs_msg_dds__KeyValue_ v{};
      v.key = strings_.emplace_back(name).data();
      v.value = strings_.emplace_back(value).data();
      kv.push_back(v);
    };
    const double age_s = static_cast<double>(now_mono_ns - e.receive_mono_ns) * 1e-9;
    char age[32];
    std::snprintf(age, sizeof age, "%.1f", age_s);
    add("state", state);
    add("report age [s]", age);
    for (uint32_t i = 0; i < h.n_topics && i < gaze_msgs_MAX_HEALTH_TOPICS; ++i) {
      const gaze_msgs_TopicHealth& th = h.topics[i];
      const std::string topic = bounded(th.topic, sizeof th.topic);
      incompatible = incompatible || th.incompatible_qos > 0;
      add(topic + " samples", std::to_string(th.samples));
      add(topic + " deadline missed", std::to_string(th.deadline_missed));
      add(topic + " liveliness lost", std::to_string(th.liveliness_lost));
      add(topic + " samples lost", std::to_string(th.sample_lost));
      add(topic + " rejected", std::to_string(th.rejected));
      add(topic + " incompatible QoS", std::to_string(th.incompatible_qos));
    }
    DiagLevel level = level_of(state, e.counters_grew, incompatible);
    std::string message = state;
    if (now_mono_ns - e.receive_mono_ns > stale_after_ns_) {
      level = DiagLevel::kStale;
      message = "no report for " + std::string(age) + " s; last: " + state;
    }
    diagnostic_msgs_msg_dds__DiagnosticStatus_& st = status_[k];
    st.level = static_cast<uint8_t>(level);
    st.name = strings_.emplace_back("gaze/" + key).data();
    st.message = strings_.emplace_back(message).data();
    st.hardware_id = strings_.emplace_back(hardware_id_).data();
    point_sequence(st.values, kv);
    ++k;
  }
  msg_.header.stamp = t;
  msg_.header.frame_id = const_cast<char*>("");
  point_sequence(msg_.status, status_);
  return true;
}

LookAtGoal look_at_goal(const geometry_msgs_msg_dds__PointStamped_& m, const std::vector<UrdfTreeJoint>& tree,
                        const std::string& base_link, const std::vector<std::string>& names, const std::vector<double>& q) {
  LookAtGoal g;
  const Eigen::Vector3d p(m.point.x, m.point.y, m.point.z);
  const std::string frame = m.header.frame_id != nullptr ? m.header.frame_id : "";
  if (!p.allFinite()) {
    g.why = "point (" + std::to_string(p.x()) + ", " + std::to_string(p.y()) + ", " + std::to_string(p.z()) +
            ") is not finite";
    return g;
  }
  if (frame.empty() || frame == base_link) {
    g.point_m = p;
  } else if (frame == "world") {
    g.point_m = p;
    g.frame = GoalFrame::kWorld;
  } else {
    Eigen::Isometry3d t;
    if (!urdf_tree_pose(tree, base_link, frame, names, q, t)) {
      g.why = "unknown frame '" + frame + "': expected '" + base_link + "', 'world' or a link of the URDF below '" +
              base_link + "'";
      return g;
    }
    g.point_m = t * p;
  }
  g.ok = true;
  return g;
}

dds_entity_t ros_reader(dds::Participant& p, const dds_topic_descriptor_t* desc, const std::string& dds_topic) {
  dds::QosSpec spec;
  spec.reliable = true;
  spec.history_depth = 10;
  dds_qos_t* qos = dds::make_qos(spec);
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos, 1, xcdr1);
  const dds_entity_t r = dds_create_reader(p.id(), p.topic(desc, dds_topic.c_str()), qos, nullptr);
  dds_delete_qos(qos);
  return dds::check(r, ("dds_create_reader " + dds_topic).c_str());
}

RosWriter::RosWriter(dds::Participant& p, const dds_topic_descriptor_t* desc, const std::string& dds_topic,
                     RosQosKind kind) {
  dds::QosSpec spec;
  spec.reliable = true;
  spec.history_depth = kind == RosQosKind::kDefault ? 10 : kind == RosQosKind::kTf ? 100 : 1;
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
