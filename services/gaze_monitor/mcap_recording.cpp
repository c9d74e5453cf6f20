#include "mcap_recording.hpp"

#include "gaze_msgs_idl_text.hpp"  // generated from idl/gaze_msgs.idl (CMakeLists.txt)

#include "gaze/dds/service.hpp"

#include <dds/dds.h>
#include <dds/ddsi/ddsi_cdrstream.h>

#include <algorithm>
#include <cstring>

namespace gaze::monitor {
namespace {

constexpr uint32_t kXcdr1 = 1;  // CDR_ENC_VERSION_1: plain CDR, what Cyclone writes for @final types
// RTPS SerializedPayload header: representation identifier CDR_LE (0x0001, big-endian on the wire), options 0.
constexpr uint8_t kCdrLe[4] = {0x00, 0x01, 0x00, 0x00};

// sensor_msgs/msg/JointState and what it uses, ROS 2's own .msg definitions
// (comments left out), delimited as ros2msg schemas are (mcap.dev registry:
// the ros1msg layout): the root first, then "MSG: pkg/Type" sections.
constexpr const char* kJointStateMsg =
    "std_msgs/Header header\n"
    "\n"
    "string[] name\n"
    "float64[] position\n"
    "float64[] velocity\n"
    "float64[] effort\n"
    "\n"
    "================================================================================\n"
    "MSG: std_msgs/Header\n"
    "builtin_interfaces/Time stamp\n"
    "string frame_id\n"
    "\n"
    "================================================================================\n"
    "MSG: builtin_interfaces/Time\n"
    "int32 sec\n"
    "uint32 nanosec\n";

constexpr const char* kStringMsg = "string data\n";

struct ChannelDef {
  const char* topic;
  const char* type;  // gaze_msgs::T
};
// In the order of McapRecording::Ch (the gaze channels; the ROS mirror last).
constexpr ChannelDef kGazeChannels[] = {
    {"gaze/controller_status", "gaze_msgs::ControllerStatus"},
    {"gaze/servo_apply", "gaze_msgs::ServoApply"},
    {"gaze/target_truth", "gaze_msgs::TargetTruth"},
    {"gaze/target_observation", "gaze_msgs::TargetObservation"},
    {"gaze/joint_state", "gaze_msgs::JointState"},
    {"gaze/base_motion", "gaze_msgs::BaseMotion"},
    {"gaze/health", "gaze_msgs::ServiceHealth"},
    {"gaze/gaze_goal", "gaze_msgs::GazeGoal"},
    {"gaze/gaze_event", "gaze_msgs::GazeEvent"},
};

uint64_t time_or_zero(int64_t ns) { return ns > 0 ? static_cast<uint64_t>(ns) : 0; }

// XCDR1 little-endian, written by hand for the one ROS type of the recording
// (the monitor does not link the bridge's ros2_msgs: scripts/check-deps.sh):
// alignment relative to the start of the stream (after the encapsulation
// header), 4 for 32-bit values and lengths, 8 for doubles; a string is its
// length with the terminating NUL, the characters and the NUL.
class CdrOut {
 public:
  explicit CdrOut(std::vector<uint8_t>& b) : b_(b) { b_.clear(); }
  void u32(uint32_t v) {
    align(4);
    for (int i = 0; i < 4; ++i) b_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void f64(double v) {
    align(8);
    uint64_t u = 0;
    std::memcpy(&u, &v, sizeof u);
    for (int i = 0; i < 8; ++i) b_.push_back(static_cast<uint8_t>(u >> (8 * i)));
  }
  void str(const std::string& s) {
    u32(static_cast<uint32_t>(s.size() + 1));
    b_.insert(b_.end(), s.begin(), s.end());
    b_.push_back(0);
  }
  void f64_seq(const double* v, uint32_t n) {
    u32(n);
    for (uint32_t i = 0; i < n; ++i) f64(v[i]);
  }

 private:
  void align(size_t n) {
    while (b_.size() % n != 0) b_.push_back(0);
  }
  std::vector<uint8_t>& b_;
};

}  // namespace

const char* gaze_msgs_idl_text() { return kGazeMsgsIdl; }
const char* ros2_joint_state_msg_text() { return kJointStateMsg; }
const char* ros2_string_msg_text() { return kStringMsg; }

// One Cyclone output stream (little-endian, XCDR1), grown to the largest sample and reused.
struct McapRecording::Stream {
  dds_ostreamLE_t os{};
  Stream() { dds_ostreamLE_init(&os, 16 * 1024, kXcdr1); }
  ~Stream() { dds_ostreamLE_fini(&os); }
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;
};

McapRecording::McapRecording(const std::string& path, const Options& options)
    : writer_(path, options.writer), stream_(std::make_unique<Stream>()), names_(options.joint_names) {
  static_assert(std::size(kGazeChannels) == kRosJointStates);
  const std::string idl = kGazeMsgsIdl;
  for (size_t i = 0; i < std::size(kGazeChannels); ++i) {
    const uint16_t schema = writer_.add_schema(kGazeChannels[i].type, "omgidl", idl);
    channel_[i] = writer_.add_channel(schema, kGazeChannels[i].topic, "cdr");
  }
  const uint16_t js = writer_.add_schema("sensor_msgs/msg/JointState", "ros2msg", kJointStateMsg);
  channel_[kRosJointStates] = writer_.add_channel(js, "/" + options.ros_namespace + "/joint_states", "cdr",
                                                  {{"mirror_of", "gaze/joint_state"}});
  ros_buf_.reserve(4096);
  if (!options.robot_description.empty()) {
    // The URDF, once, as gaze_ros_bridge publishes it (std_msgs/msg/String, transient local there).
    const uint16_t schema = writer_.add_schema("std_msgs/msg/String", "ros2msg", kStringMsg);
    const uint16_t ch = writer_.add_channel(schema, "/" + options.ros_namespace + "/robot_description", "cdr",
                                            {{"mirror_of", "model.urdf_path"}});
    CdrOut o(ros_buf_);
    o.str(options.robot_description);
    const uint64_t now = time_or_zero(dds_time());
    writer_.message(ch, 0, now, now, std::span<const uint8_t>(kCdrLe), std::span<const uint8_t>(ros_buf_),
                    service::monotonic_ns());
  }
}

McapRecording::~McapRecording() = default;

void McapRecording::write(Ch ch, const void* sample, const dds_topic_descriptor_t& desc, int64_t log_ns,
                          int64_t publish_ns) {
  dds_ostream_t& os = stream_->os.x;
  os.m_index = 0;  // alignment is relative to the start of the stream, after the encapsulation header
  if (!dds_stream_writeLE(&stream_->os, static_cast<const char*>(sample), desc.m_ops)) {
    throw McapError(std::string("mcap: cannot serialize a sample of ") + desc.m_typename);
  }
  writer_.message(channel_[ch], sequence_[ch]++, time_or_zero(log_ns),
                  time_or_zero(publish_ns > 0 ? publish_ns : log_ns), std::span<const uint8_t>(kCdrLe),
                  std::span<const uint8_t>(os.m_buffer, os.m_index), service::monotonic_ns());
}

void McapRecording::status(const gaze_msgs_ControllerStatus& s, int64_t log_ns) {
  write(kStatus, &s, gaze_msgs_ControllerStatus_desc, log_ns, s.command_publish_time_ns);
}
void McapRecording::servo_apply(const gaze_msgs_ServoApply& a, int64_t log_ns) {
  write(kApply, &a, gaze_msgs_ServoApply_desc, log_ns, a.apply_time_ns > 0 ? a.apply_time_ns : a.receive_time_ns);
}
void McapRecording::truth(const gaze_msgs_TargetTruth& t, int64_t log_ns) {
  write(kTruth, &t, gaze_msgs_TargetTruth_desc, log_ns, t.stamp_ns);
}
void McapRecording::observation(const gaze_msgs_TargetObservation& o, int64_t log_ns) {
  write(kObservation, &o, gaze_msgs_TargetObservation_desc, log_ns, o.publish_time_ns);
}
void McapRecording::base_motion(const gaze_msgs_BaseMotion& b, int64_t log_ns) {
  write(kBaseMotion, &b, gaze_msgs_BaseMotion_desc, log_ns, b.stamp_ns);
}
void McapRecording::health(const gaze_msgs_ServiceHealth& h, int64_t log_ns) {
  write(kHealth, &h, gaze_msgs_ServiceHealth_desc, log_ns, h.stamp_ns);
}
void McapRecording::goal(const gaze_msgs_GazeGoal& g, int64_t log_ns) {
  write(kGoal, &g, gaze_msgs_GazeGoal_desc, log_ns, g.stamp_ns);
}
void McapRecording::gaze_event(const gaze_msgs_GazeEvent& e, int64_t log_ns) {
  write(kEvent, &e, gaze_msgs_GazeEvent_desc, log_ns, e.stamp_ns);
}

void McapRecording::joint_state(const gaze_msgs_JointState& js, int64_t log_ns) {
  write(kJointState, &js, gaze_msgs_JointState_desc, log_ns, js.stamp_ns);
  // The ROS mirror, sensor_msgs/msg/JointState as rmw_cyclonedds lays it out
  // (idl/ros2/ros2_msgs.idl): header {stamp {int32 sec, uint32 nanosec},
  // string frame_id ""}, string[] name, float64[] position, velocity, effort
  // (empty: no effort measured, as gaze_ros_bridge sends it).
  const int64_t stamp = std::max<int64_t>(js.stamp_ns, 0);
  const uint32_t n = std::min<uint32_t>({js.n_joints, static_cast<uint32_t>(gaze_msgs_MAX_JOINTS),
                                         static_cast<uint32_t>(names_.size())});
  CdrOut o(ros_buf_);
  o.u32(static_cast<uint32_t>(static_cast<int32_t>(stamp / 1000000000LL)));
  o.u32(static_cast<uint32_t>(stamp % 1000000000LL));
  o.str(std::string());
  o.u32(n);
  for (uint32_t i = 0; i < n; ++i) o.str(names_[i]);
  o.f64_seq(js.position_rad, n);
  o.f64_seq(js.velocity_rad_s, n);
  o.f64_seq(nullptr, 0);
  writer_.message(channel_[kRosJointStates], sequence_[kRosJointStates]++, time_or_zero(log_ns), time_or_zero(stamp),
                  std::span<const uint8_t>(kCdrLe), std::span<const uint8_t>(ros_buf_), service::monotonic_ns());
}

void McapRecording::close(const std::map<std::string, std::string>& meta) {
  if (!writer_.is_open()) return;
  writer_.metadata("gaze_monitor", meta);
  writer_.close();
}

}  // namespace gaze::monitor
