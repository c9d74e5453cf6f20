// gaze_ros_bridge: the head's joint state and its URDF as ROS 2 topics on the
// same DDS domain, with no ROS installed (topics, QoS and failure reactions:
// ros_bridge.hpp; docs/ROS2.md). Optional: the control loop never depends on it.
#include "ros_bridge.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <climits>
#include <fstream>
#include <sstream>

namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("model.urdf_path: cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Counts {
  uint64_t forwarded = 0, rejected = 0;
};

// Forwards every joint state taken (in order) until shutdown or the end time.
Counts forward_joint_states(gaze::dds::Reader<gaze_msgs_JointState>& reader, gaze::ros_bridge::RosJointState& msg,
                            gaze::ros_bridge::RosWriter& writer, gaze::dds::ShutdownSignal& shutdown,
                            gaze::dds::Participant& participant, int64_t end_mono_ns) {
  const dds_entity_t ws = gaze::dds::check(dds_create_waitset(participant.id()), "dds_create_waitset");
  gaze::dds::check(dds_waitset_attach(ws, reader.read_condition(), 0), "dds_waitset_attach");
  gaze::dds::check(dds_waitset_attach(ws, shutdown.guard(), 1), "dds_waitset_attach");
  Counts c;
  gaze::service::LogLimiter limiter;
  gaze_msgs_JointState samples[16];
  dds_sample_info_t infos[16];
  while (!shutdown.requested() && gaze::service::monotonic_ns() < end_mono_ns) {
    dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(100));
    for (int n = 16; n == 16;) {
      n = reader.take(samples, infos, 16);
      for (int i = 0; i < n; ++i) {
        if (!msg.fill(samples[i])) {
          ++c.rejected;
          reader.counters().rejected.fetch_add(1);
          if (limiter.allow(gaze::dds::now_ns()))
            spdlog::warn("gaze/joint_state seq {} not forwarded: {} joints (expected {}), stamp {} ns ({} so far)",
                         samples[i].seq, samples[i].n_joints, msg.msg().name._length, samples[i].stamp_ns, c.rejected);
          continue;
        }
        if (writer.write(&msg.msg())) ++c.forwarded;
      }
    }
  }
  dds_delete(ws);
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"gaze_ros_bridge: the head's joint state and URDF as ROS 2 topics (rt/<robot id>/joint_states, "
               "rt/<robot id>/robot_description) on the same DDS domain; docs/ROS2.md"};
  app.set_version_flag("--version", gaze::version_line("gaze_ros_bridge"));
  gaze::service::LoopOptions opt;
  opt.config_path = gaze::default_config_path();
  gaze::service::add_loop_options(app, opt);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("gaze_ros_bridge", opt.log_level);
  const gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.config_path, opt.model);
  std::string ns;  // the robot id as a ROS namespace: a bad one is a configuration error (status 2)
  try {
    ns = gaze::ros_bridge::ros_namespace(gaze::dds::effective_robot_id(cfg.robot_id));
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 2;
  }
  try {
    const std::string urdf = read_text(cfg.model.urdf_path);
    gaze::dds::Participant participant("gaze_ros_bridge", cfg.services.dds.domain_id, ns);
    gaze::dds::QosSpec js_qos = gaze::dds::system_qos(cfg).joint_state;
    js_qos.history_depth = 16;  // every sample forwarded, not only the newest
    gaze::dds::Reader<gaze_msgs_JointState> reader(participant, gaze::dds::topic::kJointState, js_qos);
    namespace rb = gaze::ros_bridge;
    const std::string js_topic = rb::dds_topic_name(ns, "joint_states");
    const std::string rd_topic = rb::dds_topic_name(ns, "robot_description");
    rb::RosWriter js_writer(participant, &sensor_msgs_msg_dds__JointState__desc, js_topic, rb::RosQosKind::kDefault);
    rb::RosWriter rd_writer(participant, &std_msgs_msg_dds__String__desc, rd_topic, rb::RosQosKind::kLatchedLatest);
    std_msgs_msg_dds__String_ description{};
    description.data = const_cast<char*>(urdf.c_str());  // read only by dds_write
    if (!rd_writer.write(&description)) throw gaze::dds::DdsError("dds_write " + rd_topic + " failed");
    rb::RosJointState msg(*cfg.head);
    gaze::dds::ShutdownSignal shutdown(participant);
    spdlog::info("ROS 2 namespace /{}: {} (sensor_msgs/JointState, {} joints, from {}) and {} (std_msgs/String, "
                 "{} bytes of URDF, transient local)",
                 ns, js_topic, cfg.head->dof(), gaze::dds::topic::kJointState, rd_topic, urdf.size());
    const int64_t end_mono =
        opt.duration_s > 0 ? gaze::service::monotonic_ns() + gaze::dds::seconds_to_ns(opt.duration_s) : INT64_MAX;
    const Counts c = forward_joint_states(reader, msg, js_writer, shutdown, participant, end_mono);
    spdlog::info("{} joint states forwarded, {} rejected, {} writes failed", c.forwarded, c.rejected,
                 js_writer.failed());
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return 0;
}
