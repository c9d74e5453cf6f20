// gaze_ros_bridge: the head as ROS 2 topics on the same DDS domain, with no
// ROS installed (topics, QoS and failure reactions: ros_bridge.hpp;
// docs/ROS2.md). Optional: the control loop never depends on it.
#include "foxglove_ws.hpp"
#include "point_head.hpp"
#include "ros2_schemas.hpp"
#include "ros_bridge.hpp"

#include "gaze/client.hpp"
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
#include <memory>
#include <sstream>

namespace {

namespace rb = gaze::ros_bridge;
using gaze::service::monotonic_ns;

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("model.urdf_path: cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Counts {
  uint64_t joint_states = 0, rejected = 0, statuses = 0, diagnostics = 0;
  uint64_t look_at_sent = 0, look_at_refused = 0, goals_accepted = 0, goals_rejected = 0;
};

// The bridge: every reader drained on each wake-up, diagnostics once a second.
class Bridge {
 public:
  Bridge(const gaze::GazeConfig& cfg, const std::string& ns, const std::string& urdf, gaze::dds::Participant& p,
         const std::string& foxglove_address)
      : cfg_(cfg),
        ns_(ns),
        tree_(gaze::urdf_tree_from_string(urdf, cfg.model.urdf_path)),
        js_reader_(p, gaze::dds::topic::kJointState, joint_state_qos(cfg)),
        status_reader_(p, gaze::dds::topic::kStatus, gaze::dds::system_qos(cfg).status),
        health_reader_(p, gaze::dds::topic::kHealth, gaze::dds::system_qos(cfg).health),
        look_at_reader_(rb::ros_reader(p, &geometry_msgs_msg_dds__PointStamped__desc, rb::dds_topic_name(ns, "look_at"))),
        js_(p, &sensor_msgs_msg_dds__JointState__desc, rb::dds_topic_name(ns, "joint_states"), rb::RosQosKind::kDefault),
        rd_(p, &std_msgs_msg_dds__String__desc, rb::dds_topic_name(ns, "robot_description"),
            rb::RosQosKind::kLatchedLatest),
        tf_(p, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf", rb::RosQosKind::kTf),
        tf_static_(p, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf_static", rb::RosQosKind::kLatchedLatest),
        target_(p, &geometry_msgs_msg_dds__PointStamped__desc, rb::dds_topic_name(ns, "target_point"),
                rb::RosQosKind::kDefault),
        fixation_(p, &geometry_msgs_msg_dds__PointStamped__desc, rb::dds_topic_name(ns, "fixation_point"),
                  rb::RosQosKind::kDefault),
        diag_(p, &diagnostic_msgs_msg_dds__DiagnosticArray__desc, "rt/diagnostics", rb::RosQosKind::kDefault),
        js_msg_(*cfg.head),
        tf_msg_(tree_, *cfg.head, {cfg.model.camera_link, cfg.model.second_camera_link}),
        target_msg_(cfg.model.base_link),
        fixation_msg_(cfg.model.base_link),
        diagnostics_(ns, 3.0),
        client_(cfg),
        point_head_(p, ns, cfg, tree_, client_) {
    for (const gaze::Joint& j : cfg.head->joints()) names_.push_back(j.name);
    q_rad_.assign(names_.size(), 0.0);
    std_msgs_msg_dds__String_ description{};
    description.data = const_cast<char*>(urdf.c_str());  // read only by dds_write
    if (!rd_.write(&description)) throw gaze::dds::DdsError("dds_write robot_description failed");
    if (!tf_msg_.fill_static(gaze::dds::now_ns()) || !tf_static_.write(&tf_msg_.static_msg())) {
      throw gaze::dds::DdsError("dds_write rt/tf_static failed");
    }
    for (const std::string& j : tf_msg_.unpublished()) {
      spdlog::warn("URDF joint '{}' moves but is not in the joint state: its transform is not published", j);
    }
    client_.on_event([this](const gaze::Event& e) { on_event(e); });
    if (foxglove_address != "off") {
      foxglove_ = std::make_unique<rb::FoxgloveServer>(p, foxglove_address, foxglove_channels(ns));
      spdlog::info("Foxglove WebSocket {} (foxglove.websocket.v1, read-only): open it in Foxglove or Lichtblick",
                   foxglove_->url());
    }
    spdlog::info("ROS 2 namespace /{}: joint_states ({} joints), robot_description ({} bytes), target_point, "
                 "fixation_point (frame {}), look_at in, point_head action; /tf ({} moving), /tf_static ({} fixed and "
                 "optical), /diagnostics; goals as client {}",
                 ns, cfg.head->dof(), urdf.size(), cfg.model.base_link, tf_msg_.msg().transforms._length,
                 tf_msg_.static_msg().transforms._length, client_.client_id());
  }

  Counts run(gaze::dds::ShutdownSignal& shutdown, gaze::dds::Participant& p, int64_t end_mono_ns) {
    const dds_entity_t ws = gaze::dds::check(dds_create_waitset(p.id()), "dds_create_waitset");
    for (dds_entity_t c : {js_reader_.read_condition(), status_reader_.read_condition(), health_reader_.read_condition(),
                           shutdown.guard()}) {
      gaze::dds::check(dds_waitset_attach(ws, c, 0), "dds_waitset_attach");
    }
    const dds_entity_t look_at_cond = dds_create_readcondition(look_at_reader_, DDS_ANY_STATE);
    gaze::dds::check(dds_waitset_attach(ws, look_at_cond, 0), "dds_waitset_attach");
    point_head_.attach(ws);
    if (foxglove_) foxglove_->attach(ws);
    int64_t next_diag_ns = monotonic_ns() + 1'000'000'000;
    while (!shutdown.requested() && monotonic_ns() < end_mono_ns) {
      dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(100));
      forward_joint_states();
      forward_status();
      take_health();
      take_look_at();
      point_head_.poll(q_rad_, monotonic_ns());
      if (foxglove_) foxglove_->pump();
      client_.poll(0.0);
      if (monotonic_ns() >= next_diag_ns) {
        next_diag_ns += 1'000'000'000;
        if (diagnostics_.fill(gaze::dds::now_ns(), monotonic_ns()) && diag_.write(&diagnostics_.msg())) ++c_.diagnostics;
      }
    }
    dds_delete(ws);
    return c_;
  }

  const rb::PointHeadServer::Counts& point_head_counts() const { return point_head_.counts(); }
  rb::FoxgloveCounts foxglove_counts() const { return foxglove_ ? foxglove_->counts() : rb::FoxgloveCounts{}; }

  uint64_t writes_failed() const {
    return js_.failed() + tf_.failed() + target_.failed() + fixation_.failed() + diag_.failed();
  }

 private:
  // What Foxglove sees: the bridge's own ROS topics, read back as CDR.
  static std::vector<rb::FoxgloveChannel> foxglove_channels(const std::string& ns) {
    namespace s = rb::schema;
    return {
        {"/" + ns + "/joint_states", "rt/" + ns + "/joint_states", "sensor_msgs/msg/JointState", s::kJointState,
         &sensor_msgs_msg_dds__JointState__desc, false},
        {"/" + ns + "/robot_description", "rt/" + ns + "/robot_description", "std_msgs/msg/String", s::kString,
         &std_msgs_msg_dds__String__desc, true},
        {"/tf", "rt/tf", "tf2_msgs/msg/TFMessage", s::kTFMessage, &tf2_msgs_msg_dds__TFMessage__desc, false},
        {"/tf_static", "rt/tf_static", "tf2_msgs/msg/TFMessage", s::kTFMessage, &tf2_msgs_msg_dds__TFMessage__desc, true},
        {"/" + ns + "/target_point", "rt/" + ns + "/target_point", "geometry_msgs/msg/PointStamped", s::kPointStamped,
         &geometry_msgs_msg_dds__PointStamped__desc, false},
        {"/" + ns + "/fixation_point", "rt/" + ns + "/fixation_point", "geometry_msgs/msg/PointStamped", s::kPointStamped,
         &geometry_msgs_msg_dds__PointStamped__desc, false},
        {"/diagnostics", "rt/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", s::kDiagnosticArray,
         &diagnostic_msgs_msg_dds__DiagnosticArray__desc, false},
    };
  }

  static gaze::dds::QosSpec joint_state_qos(const gaze::GazeConfig& cfg) {
    gaze::dds::QosSpec q = gaze::dds::system_qos(cfg).joint_state;
    q.history_depth = 16;  // every sample forwarded, not only the newest
    return q;
  }

  void forward_joint_states() {
    gaze_msgs_JointState s[16];
    dds_sample_info_t si[16];
    for (int n = 16; n == 16;) {
      n = js_reader_.take(s, si, 16);
      for (int i = 0; i < n; ++i) {
        if (!js_msg_.fill(s[i]) || !tf_msg_.fill(s[i])) {
          ++c_.rejected;
          js_reader_.counters().rejected.fetch_add(1);
          if (limiter_.allow(gaze::dds::now_ns()))
            spdlog::warn("gaze/joint_state seq {} not forwarded: {} joints (expected {}), stamp {} ns ({} so far)",
                         s[i].seq, s[i].n_joints, names_.size(), s[i].stamp_ns, c_.rejected);
          continue;
        }
        for (size_t k = 0; k < q_rad_.size(); ++k) q_rad_[k] = s[i].position_rad[k];
        if (js_.write(&js_msg_.msg())) ++c_.joint_states;
        tf_.write(&tf_msg_.msg());
      }
    }
  }

  void forward_status() {
    gaze_msgs_ControllerStatus s[4];
    dds_sample_info_t si[4];
    for (int n = 4; n == 4;) {
      n = status_reader_.take(s, si, 4);
      for (int i = 0; i < n; ++i) {
        ++c_.statuses;
        point_head_.on_status(s[i]);
        if (s[i].observations_accepted > 0 && target_msg_.fill(s[i].cycle_time_ns, s[i].estimate_m)) {
          target_.write(&target_msg_.msg());
        }
        const double* f = s[i].fixation_point_m;
        if ((f[0] != 0.0 || f[1] != 0.0 || f[2] != 0.0) && fixation_msg_.fill(s[i].cycle_time_ns, f)) {
          fixation_.write(&fixation_msg_.msg());
        }
      }
    }
  }

  void take_health() {
    gaze_msgs_ServiceHealth h[4];
    dds_sample_info_t si[4];
    for (int n = 4; n == 4;) {
      n = health_reader_.take(h, si, 4);
      for (int i = 0; i < n; ++i) diagnostics_.update(h[i], monotonic_ns());
    }
  }

  void take_look_at() {
    for (;;) {
      void* ptrs[1] = {nullptr};
      dds_sample_info_t si;
      if (dds_take(look_at_reader_, ptrs, &si, 1, 1) <= 0) return;
      const auto* m = static_cast<const geometry_msgs_msg_dds__PointStamped_*>(ptrs[0]);
      if (si.valid_data) look_at(*m);
      dds_return_loan(look_at_reader_, ptrs, 1);
    }
  }

  void look_at(const geometry_msgs_msg_dds__PointStamped_& m) {
    const rb::LookAtGoal g = rb::look_at_goal(m, tree_, cfg_.model.base_link, names_, q_rad_);
    if (!g.ok) {
      ++c_.look_at_refused;
      spdlog::warn("/{}/look_at refused: {} (the head does not move; {} refused so far)", ns_, g.why, c_.look_at_refused);
      return;
    }
    const uint64_t seq = client_.look_at(g.point_m, {}, g.frame);
    if (seq == 0) {
      ++c_.look_at_refused;
      spdlog::warn("/{}/look_at not sent: {}", ns_, client_.error());
      return;
    }
    ++c_.look_at_sent;
    spdlog::info("/{}/look_at ({:.3f}, {:.3f}, {:.3f}) m in '{}' -> goal {} LOOK_AT_POINT ({:.3f}, {:.3f}, {:.3f}) m in {}",
                 ns_, m.point.x, m.point.y, m.point.z, m.header.frame_id != nullptr ? m.header.frame_id : "", seq,
                 g.point_m.x(), g.point_m.y(), g.point_m.z(),
                 g.frame == gaze::GoalFrame::kWorld ? "world" : cfg_.model.base_link);
  }

  void on_event(const gaze::Event& e) {
    point_head_.on_event(e, monotonic_ns());
    if (!e.is_mine()) return;
    if (e.type == gaze::GazeEventType::kGoalAccepted) {
      ++c_.goals_accepted;
      spdlog::info("goal {} accepted by the controller", e.goal_seq);
    } else if (e.type == gaze::GazeEventType::kGoalRejected) {
      ++c_.goals_rejected;
      spdlog::warn("goal {} refused by the controller: {} (the head does not move)", e.goal_seq, e.text);
    }
  }

  const gaze::GazeConfig& cfg_;
  std::string ns_;
  std::vector<gaze::UrdfTreeJoint> tree_;
  gaze::dds::Reader<gaze_msgs_JointState> js_reader_;
  gaze::dds::Reader<gaze_msgs_ControllerStatus> status_reader_;
  gaze::dds::Reader<gaze_msgs_ServiceHealth> health_reader_;
  dds_entity_t look_at_reader_;
  rb::RosWriter js_, rd_, tf_, tf_static_, target_, fixation_, diag_;
  rb::RosJointState js_msg_;
  rb::RosTf tf_msg_;
  rb::RosPoint target_msg_, fixation_msg_;
  rb::RosDiagnostics diagnostics_;
  gaze::Client client_;
  rb::PointHeadServer point_head_;
  std::unique_ptr<rb::FoxgloveServer> foxglove_;
  std::vector<std::string> names_;
  std::vector<double> q_rad_;
  gaze::service::LogLimiter limiter_;
  Counts c_;
};

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"gaze_ros_bridge: the head as ROS 2 topics on the same DDS domain (/<robot id>/joint_states, "
               "robot_description, target_point, fixation_point, look_at; /tf, /tf_static, /diagnostics); "
               "docs/ROS2.md"};
  app.set_version_flag("--version", gaze::version_line("gaze_ros_bridge"));
  gaze::service::LoopOptions opt;
  opt.config_path = gaze::default_config_path();
  gaze::service::add_loop_options(app, opt);
  std::string foxglove = "127.0.0.1:8765";
  app.add_option("--foxglove", foxglove,
                 "Foxglove WebSocket server HOST:PORT (port 0: a free one; the URL is logged), or off")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("gaze_ros_bridge", opt.log_level);
  const gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.config_path, opt.model);
  std::string ns;  // the robot id as a ROS namespace: a bad one is a configuration error (status 2)
  try {
    ns = rb::ros_namespace(gaze::dds::effective_robot_id(cfg.robot_id));
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 2;
  }
  try {
    const std::string urdf = read_text(cfg.model.urdf_path);
    gaze::dds::Participant participant("gaze_ros_bridge", cfg.services.dds.domain_id, ns);
    Bridge bridge(cfg, ns, urdf, participant, foxglove);
    gaze::dds::ShutdownSignal shutdown(participant);
    const int64_t end_mono = opt.duration_s > 0 ? monotonic_ns() + gaze::dds::seconds_to_ns(opt.duration_s) : INT64_MAX;
    const Counts c = bridge.run(shutdown, participant, end_mono);
    const rb::PointHeadServer::Counts& a = bridge.point_head_counts();
    spdlog::info("{} joint states forwarded, {} rejected; {} statuses, {} diagnostics; look_at: {} sent, {} refused "
                 "here; gaze goals of the bridge: {} accepted and {} refused by the controller; point_head: {} goals, {} accepted, {} refused, "
                 "{} succeeded, {} aborted, {} canceled, {} feedback; {} writes failed",
                 c.joint_states, c.rejected, c.statuses, c.diagnostics, c.look_at_sent, c.look_at_refused,
                 c.goals_accepted, c.goals_rejected, a.goals, a.accepted, a.refused, a.succeeded, a.aborted, a.canceled,
                 a.feedback, bridge.writes_failed());
    const rb::FoxgloveCounts f = bridge.foxglove_counts();
    spdlog::info("Foxglove WebSocket: {} connections ({} refused), {} messages sent, {} dropped for slow clients, "
                 "{} bad requests",
                 f.connections, f.refused_connections, f.messages_sent, f.dropped, f.bad_requests);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return 0;
}
