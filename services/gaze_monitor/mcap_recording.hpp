#pragma once
// The MCAP side of the monitor's recording (docs/MONITORING.md, "MCAP
// recordings"): one McapWriter on DIR/recording.mcap (a segment of its own
// beside each SQLite segment), its schemas and channels, and the CDR
// serialization of every sample the Recorder writes to SQLite, so that a
// channel holds exactly the samples of its table (the same 1 in N joint
// states and base motions, target 0's truth, the finished cycles).
//
// Channels (message encoding "cdr": the 4-byte encapsulation header CDR_LE,
// then XCDR1, the layout Cyclone writes for our @final types):
//   gaze/controller_status, gaze/servo_apply, gaze/target_truth,
//   gaze/target_observation, gaze/joint_state, gaze/base_motion, gaze/health,
//   gaze/gaze_goal, gaze/gaze_event
//       schema encoding "omgidl": idl/gaze_msgs.idl as it is, name gaze_msgs::T;
//   /<robot_id>/joint_states
//       schema encoding "ros2msg", sensor_msgs/msg/JointState (ROS's own .msg
//       text with its dependencies): the ROS mirror of gaze/joint_state, as
//       gaze_ros_bridge publishes it (URDF joint names, stamp from the sample,
//       empty effort), so Foxglove / Lichtblick plot it natively;
//   /<robot_id>/robot_description
//       schema encoding "ros2msg", std_msgs/msg/String: the URDF, one message
//       at the start of each segment (the bridge's transient-local topic).
// Serialization: our types with Cyclone's own (dds_stream_writeLE with the
// idlc descriptors' ops) into one reused output stream; the ROS mirror by
// hand (CdrOut: the monitor links no ROS types, scripts/check-deps.sh) into a
// reused buffer: no allocation per sample once they have grown to the largest.
#include "mcap_writer.hpp"

#include "gaze_msgs.h"

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace gaze::monitor {

/// idl/gaze_msgs.idl, the text of the omgidl schemas (embedded at build time).
const char* gaze_msgs_idl_text();
/// sensor_msgs/msg/JointState as a ros2msg schema: JointState.msg, then Header and Time, delimited.
const char* ros2_joint_state_msg_text();
/// std_msgs/msg/String as a ros2msg schema.
const char* ros2_string_msg_text();

class McapRecording {
 public:
  struct Options {
    McapWriter::Options writer;
    std::vector<std::string> joint_names;  ///< the URDF's joints, in the model's order: JointState.name
    std::string ros_namespace = "head0";   ///< the mirrors' topics /<ros_namespace>/joint_states, robot_description
    std::string robot_description;         ///< the URDF text; "": no robot_description channel
  };
  /// Creates path (truncating it) with every schema and channel. Throws McapError.
  McapRecording(const std::string& path, const Options& options);
  ~McapRecording();
  McapRecording(const McapRecording&) = delete;
  McapRecording& operator=(const McapRecording&) = delete;

  // log_ns: when the monitor received it (or wrote it, where the Recorder has no receive time) [ns, realtime].
  void status(const gaze_msgs_ControllerStatus& s, int64_t log_ns);
  void servo_apply(const gaze_msgs_ServoApply& a, int64_t log_ns);
  void truth(const gaze_msgs_TargetTruth& t, int64_t log_ns);
  void observation(const gaze_msgs_TargetObservation& o, int64_t log_ns);
  /// gaze/joint_state and its ROS mirror.
  void joint_state(const gaze_msgs_JointState& js, int64_t log_ns);
  void base_motion(const gaze_msgs_BaseMotion& b, int64_t log_ns);
  void health(const gaze_msgs_ServiceHealth& h, int64_t log_ns);
  void goal(const gaze_msgs_GazeGoal& g, int64_t log_ns);
  void gaze_event(const gaze_msgs_GazeEvent& e, int64_t log_ns);

  void poll(int64_t now_mono_ns) { writer_.poll(now_mono_ns); }
  /// The recording's meta rows as a Metadata record "gaze_monitor", then the summary and footer.
  void close(const std::map<std::string, std::string>& meta);
  uint64_t bytes() const { return writer_.bytes_written(); }
  const McapWriter& writer() const { return writer_; }

 private:
  enum Ch : size_t { kStatus, kApply, kTruth, kObservation, kJointState, kBaseMotion, kHealth, kGoal, kEvent,
                     kRosJointStates, kChannels };
  void write(Ch ch, const void* sample, const dds_topic_descriptor_t& desc, int64_t log_ns, int64_t publish_ns);
  McapWriter writer_;
  std::array<uint16_t, kChannels> channel_{};
  std::array<uint32_t, kChannels> sequence_{};
  struct Stream;
  std::unique_ptr<Stream> stream_;
  std::vector<std::string> names_;
  std::vector<uint8_t> ros_buf_;  ///< the mirror's CDR stream, reserved, reused
};

}  // namespace gaze::monitor
