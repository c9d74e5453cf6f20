// gaze_ros_bridge on the wire, judged by an independent ROS 2 decoder: the
// real servo_gateway and gaze_ros_bridge on DDS domain 95 (loopback); the test
// moves the head (eye pan commands) and takes
//   - gaze/joint_state as our own reader sees it (the reference),
//   - the serialized CDR payloads of rt/<ns>/joint_states and (late-joining,
//     transient local) rt/<ns>/robot_description, through raw readers with no
//     partition (dds_takecdr),
//   - what DDS discovery announces (the builtin DCPSPublication topic): topic
//     and type names, partition, data representation;
// then tests/ros2_wire/decode.js decodes the payloads with npm's
// @foxglove/rosmsg2-serialization and ROS's definitions from
// @foxglove/rosmsg-msgs-common and compares names, stamps and positions.
// Skipped (with the reason) only where node or the npm modules are missing.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/dds/topics.hpp"
#include "ros2_msgs.h"
#include "support/process.hpp"
#include "support/ros2_raw.hpp"

#include <dds/ddsi/ddsi_serdata.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using testing::missing_tools;
using testing::ProcessGroup;
using testing::ros_reader;
using testing::ros_writer;
using testing::take_cdr;
using testing::write_file;
using testing::write_payloads;

constexpr int kDomain = 95;



struct Announced {
  std::string type;
  std::vector<std::string> partitions;
  std::vector<int16_t> representations;
};

// The publications discovery announces on topics starting with "rt/".
std::map<std::string, Announced> ros_publications(dds_entity_t builtin_reader) {
  std::map<std::string, Announced> out;
  void* ptrs[32] = {};
  dds_sample_info_t si[32];
  const dds_return_t n = dds_read(builtin_reader, ptrs, si, 32, 32);
  for (int i = 0; i < n; ++i) {
    if (!si[i].valid_data) continue;
    const auto* e = static_cast<const dds_builtintopic_endpoint_t*>(ptrs[i]);
    if (std::string(e->topic_name).rfind("rt/", 0) != 0) continue;
    Announced a;
    a.type = e->type_name;
    uint32_t np = 0;
    char** ps = nullptr;
    if (dds_qget_partition(e->qos, &np, &ps)) {
      for (uint32_t k = 0; k < np; ++k) a.partitions.emplace_back(ps[k]), dds_free(ps[k]);
      dds_free(ps);
    }
    uint32_t nr = 0;
    dds_data_representation_id_t* rs = nullptr;
    if (dds_qget_data_representation(e->qos, &nr, &rs)) {
      for (uint32_t k = 0; k < nr; ++k) a.representations.push_back(rs[k]);
      dds_free(rs);
    }
    out[e->topic_name] = a;
  }
  if (n > 0) dds_return_loan(builtin_reader, ptrs, n);
  return out;
}


TEST(RosBridge, JointStatesAndRobotDescriptionDecodeWithTheFoxgloveRos2Decoder) {
  if (const std::string why = missing_tools(); !why.empty()) GTEST_SKIP() << why;
  testing::use_loopback_domain(kDomain);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const dds::SystemQos qos = dds::system_qos(cfg);
  dds::Participant participant("test", kDomain);
  dds::QosSpec js_qos = qos.joint_state;
  js_qos.history_depth = 64;
  dds::Reader<gaze_msgs_JointState> ours(participant, dds::topic::kJointState, js_qos);
  dds::Writer<gaze_msgs_JointCommand> cmd(participant, dds::topic::kJointCommand, qos.command);
  const std::string ns = cfg.robot_id;
  const std::string js_topic = "rt/" + ns + "/joint_states", rd_topic = "rt/" + ns + "/robot_description";
  const dds_entity_t ros_js = ros_reader(participant, &sensor_msgs_msg_dds__JointState__desc, js_topic.c_str(), false, 4096);
  ASSERT_GT(ros_js, 0) << dds_strretcode(ros_js);
  const dds_entity_t pubs = dds_create_reader(participant.id(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
  ASSERT_GT(pubs, 0) << dds_strretcode(pubs);

  ProcessGroup procs;
  const std::string dir = testing::test_dir("ros2_wire");
  procs.start("servo_gateway", {GAZE_BIN_DIR "/servo_gateway", "--no-realtime"}, dir + "/servo.log");
  procs.start("gaze_ros_bridge", {GAZE_BIN_DIR "/gaze_ros_bridge", "--no-realtime", "--foxglove", "off"}, dir + "/bridge.log");
  dds_subscription_matched_status_t m{};
  for (int i = 0; i < 1000 && m.current_count < 1; ++i) {
    std::this_thread::sleep_for(10ms);
    dds_get_subscription_matched_status(ros_js, &m);
  }
  ASSERT_EQ(m.current_count, 1u) << "rt/" << ns << "/joint_states not matched\n" << ProcessGroup::read_file(dir + "/bridge.log");
  for (int i = 0; i < 500 && cmd.matched() < 1; ++i) std::this_thread::sleep_for(10ms);

  // 1.5 s of eye pan at 0.5 rad/s (commands every 30 ms), then the stop ramp.
  std::vector<std::vector<unsigned char>> js_cdr;
  nlohmann::json reference = nlohmann::json::array();
  gaze_msgs_JointState s[16];
  dds_sample_info_t si[16];
  const int n = cfg.head->dof(), moving = 5;
  gaze_msgs_JointCommand c{};
  c.controller_id = 7;
  c.n_joints = static_cast<uint32_t>(n);
  for (int k = 0; k < 60; ++k) {
    c.seq = static_cast<uint64_t>(k + 1);
    c.velocity_rad_s[moving] = k < 50 ? 0.5 : 0.0;
    c.stamp_ns = dds::now_ns();
    cmd.write(c);
    for (int w = 0; w < 6; ++w) {
      std::this_thread::sleep_for(5ms);
      for (int got = 16; got == 16;) {
        got = ours.take(s, si, 16);
        for (int i = 0; i < got; ++i) {
          reference.push_back({{"stamp_ns", std::to_string(s[i].stamp_ns)},
                               {"position", std::vector<double>(s[i].position_rad, s[i].position_rad + n)},
                               {"velocity", std::vector<double>(s[i].velocity_rad_s, s[i].velocity_rad_s + n)}});
        }
      }
      take_cdr(ros_js, js_cdr);
    }
  }
  // Late joiner: the URDF must still be there (transient local, keep last 1).
  const dds_entity_t ros_rd = ros_reader(participant, &std_msgs_msg_dds__String__desc, rd_topic.c_str(), true, 1);
  std::vector<std::vector<unsigned char>> rd_cdr;
  for (int i = 0; i < 300 && rd_cdr.empty(); ++i) {
    std::this_thread::sleep_for(10ms);
    take_cdr(ros_rd, rd_cdr);
  }
  const auto announced = ros_publications(pubs);
  procs.stop_all(3s);
  ASSERT_EQ(rd_cdr.size(), 1u) << "no robot_description for a late joiner";
  ASSERT_GE(js_cdr.size(), 200u);

  // What discovery announces: ROS 2's names, no partition, XCDR1.
  const std::map<std::string, std::string> expected_types = {
      {js_topic, "sensor_msgs::msg::dds_::JointState_"},
      {rd_topic, "std_msgs::msg::dds_::String_"},
      {"rt/tf", "tf2_msgs::msg::dds_::TFMessage_"},
      {"rt/tf_static", "tf2_msgs::msg::dds_::TFMessage_"},
      {"rt/" + ns + "/target_point", "geometry_msgs::msg::dds_::PointStamped_"},
      {"rt/" + ns + "/fixation_point", "geometry_msgs::msg::dds_::PointStamped_"},
      {"rt/diagnostics", "diagnostic_msgs::msg::dds_::DiagnosticArray_"},
      {"rt/" + ns + "/point_head/_action/feedback", "control_msgs::action::dds_::PointHead_FeedbackMessage_"},
      {"rt/" + ns + "/point_head/_action/status", "action_msgs::msg::dds_::GoalStatusArray_"}};
  ASSERT_EQ(announced.size(), expected_types.size()) << "publications on rt/: exactly the bridge's topics";
  for (const auto& [topic, type] : expected_types) {
    ASSERT_EQ(announced.count(topic), 1u) << topic << " not announced";
    EXPECT_EQ(announced.at(topic).type, type) << topic;
  }
  for (const auto& [topic, a] : announced) {
    EXPECT_TRUE(a.partitions.empty() || (a.partitions.size() == 1 && a.partitions[0].empty()))
        << topic << ": in a partition (ROS 2 uses none)";
    EXPECT_EQ(a.representations, std::vector<int16_t>{DDS_DATA_REPRESENTATION_XCDR1})
        << topic << ": data representations: expected XCDR1 only (what ROS 2 writes and reads)";
  }

  // The payloads and the reference for the independent decoder.
  for (size_t i = 0; i < js_cdr.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/js_%05zu.cdr", i);
    write_file(dir + name, js_cdr[i].data(), js_cdr[i].size());
  }
  write_file(dir + "/rd.cdr", rd_cdr[0].data(), rd_cdr[0].size());
  const std::string ref = reference.dump();
  write_file(dir + "/reference.json", ref.data(), ref.size());
  nlohmann::json expect;
  std::vector<std::string> names;
  for (const Joint& j : cfg.head->joints()) names.push_back(j.name);
  expect["names"] = names;
  std::ifstream urdf(cfg.model.urdf_path);
  expect["urdf"] = std::string(std::istreambuf_iterator<char>(urdf), {});
  expect["min_samples"] = 200;
  expect["moving_joint"] = moving;
  expect["min_travel_rad"] = 0.3;  // 0.5 rad/s for 1.5 s, less the ramps
  const std::string ex = expect.dump();
  write_file(dir + "/expect.json", ex.data(), ex.size());

  const std::string out = dir + "/decode.out";
  const std::string command = "cd " + testing::source_dir() + "/tests/ros2_wire && timeout 60 node decode.js " + dir +
                              " > " + out + " 2>&1";
  const int rc = std::system(command.c_str());
  EXPECT_EQ(rc, 0) << ProcessGroup::read_file(out);
  std::cout << ProcessGroup::read_file(out);
}



double angle_to(const HeadModel& head, const std::vector<double>& q, const Eigen::Vector3d& p_m) {
  VecJ qq = VecJ::Zero(head.dof());
  for (int i = 0; i < head.dof(); ++i) qq[i] = q[static_cast<size_t>(i)];
  KinematicsData k;
  forward_kinematics(head, qq, k);
  const Eigen::Vector3d d = p_m - k.p_m;
  return std::atan2(k.n.cross(d).norm(), k.n.dot(d));
}

// The whole system (simulated camera and head) with the bridge: tf and
// tf_static composed by the independent decoder must give the core's
// forward kinematics at each joint state; target_point and fixation_point
// carry the controller's figures and the target is where the truth is;
// /diagnostics names every service, OK while it runs and STALE after a
// kill -9; look_at points move the head there (judged by forward kinematics
// of the servo's joint state), and a NaN, an unknown frame and a point
// behind the head are refused with the head left where it was.
TEST(RosBridge, TfPointsDiagnosticsAndLookAtOnTheWholeSystem) {
  if (const std::string why = missing_tools(); !why.empty()) GTEST_SKIP() << why;
  constexpr int kSystemDomain = 96;
  testing::use_loopback_domain(kSystemDomain);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const HeadModel& head = *cfg.head;
  const int n = head.dof();
  const dds::SystemQos qos = dds::system_qos(cfg);
  dds::Participant participant("test", kSystemDomain);
  dds::QosSpec js_qos = qos.joint_state;
  js_qos.history_depth = 64;
  js_qos.deadline_s = 0.0;
  dds::Reader<gaze_msgs_JointState> ours(participant, dds::topic::kJointState, js_qos);
  dds::QosSpec st_qos = qos.status;
  st_qos.deadline_s = 0.0;
  dds::Reader<gaze_msgs_ControllerStatus> status(participant, dds::topic::kStatus, st_qos);
  dds::Reader<gaze_msgs_TargetTruth> truth(participant, dds::topic::kTruth, qos.truth);
  const std::string ns = cfg.robot_id;
  const dds_entity_t tf = ros_reader(participant, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf", false, 4096);
  const dds_entity_t target = ros_reader(participant, &geometry_msgs_msg_dds__PointStamped__desc,
                                         ("rt/" + ns + "/target_point").c_str(), false, 1024);
  const dds_entity_t fixation = ros_reader(participant, &geometry_msgs_msg_dds__PointStamped__desc,
                                           ("rt/" + ns + "/fixation_point").c_str(), false, 1024);
  const dds_entity_t diag = ros_reader(participant, &diagnostic_msgs_msg_dds__DiagnosticArray__desc, "rt/diagnostics",
                                       false, 256);
  const dds_entity_t look_at = ros_writer(participant, &geometry_msgs_msg_dds__PointStamped__desc,
                                          ("rt/" + ns + "/look_at").c_str());
  ASSERT_GT(look_at, 0) << dds_strretcode(look_at);

  ProcessGroup procs;
  const std::string dir = testing::test_dir("ros2_system");
  procs.start("servo_gateway", {GAZE_BIN_DIR "/servo_gateway"}, dir + "/servo.log");
  procs.start("gaze_controller", {GAZE_BIN_DIR "/gaze_controller"}, dir + "/controller.log");
  const size_t vision = procs.start("vision_gateway", {GAZE_BIN_DIR "/vision_gateway", "--source", "sim", "--trajectory",
                                                       "static", "--min-readers", "1"},
                                    dir + "/vision.log");
  procs.start("gaze_ros_bridge", {GAZE_BIN_DIR "/gaze_ros_bridge", "--no-realtime", "--foxglove", "off"}, dir + "/bridge.log");
  auto logs = [&] {
    std::string s;
    for (const char* f : {"bridge", "controller", "servo", "vision"}) {
      s += std::string("---- ") + f + "\n" + ProcessGroup::read_file(dir + "/" + f + ".log");
    }
    return s;
  };
  dds_publication_matched_status_t pm{};
  for (int i = 0; i < 1000 && pm.current_count < 1; ++i) {
    std::this_thread::sleep_for(10ms);
    dds_get_publication_matched_status(look_at, &pm);
  }
  ASSERT_EQ(pm.current_count, 1u) << "rt/" << ns << "/look_at has no reader\n" << logs();

  std::vector<std::vector<unsigned char>> tf_cdr, target_cdr, fixation_cdr, diag_cdr;
  nlohmann::json js_ref = nlohmann::json::array(), st_ref = nlohmann::json::array();
  std::vector<double> q_now(static_cast<size_t>(n), 0.0);
  Eigen::Vector3d truth_m = Eigen::Vector3d::Constant(std::nan(""));
  auto pump = [&](std::chrono::milliseconds for_ms) {
    const auto end = std::chrono::steady_clock::now() + for_ms;
    while (std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(5ms);
      gaze_msgs_JointState s[16];
      dds_sample_info_t si[16];
      for (int got = 16; got == 16;) {
        got = ours.take(s, si, 16);
        for (int i = 0; i < got; ++i) {
          VecJ q = VecJ::Zero(n);
          for (int k = 0; k < n; ++k) q[k] = q_now[static_cast<size_t>(k)] = s[i].position_rad[k];
          KinematicsData kin;
          forward_kinematics(head, q, kin);
          const Eigen::Quaterniond r(kin.T_base_cam.linear());
          const Eigen::Vector3d t = kin.T_base_cam.translation();
          js_ref.push_back({{"stamp_ns", std::to_string(s[i].stamp_ns)},
                            {"t", {t.x(), t.y(), t.z()}},
                            {"q", {r.x(), r.y(), r.z(), r.w()}}});
        }
      }
      gaze_msgs_ControllerStatus st[8];
      dds_sample_info_t sti[8];
      for (int got = 8; got == 8;) {
        got = status.take(st, sti, 8);
        for (int i = 0; i < got; ++i) {
          st_ref.push_back({{"stamp_ns", std::to_string(st[i].cycle_time_ns)},
                            {"estimate", std::vector<double>(st[i].estimate_m, st[i].estimate_m + 3)},
                            {"fixation", std::vector<double>(st[i].fixation_point_m, st[i].fixation_point_m + 3)}});
        }
      }
      gaze_msgs_TargetTruth tr{};
      if (truth.take_newest(tr)) truth_m = Eigen::Vector3d(tr.position_m[0], tr.position_m[1], tr.position_m[2]);
      take_cdr(tf, tf_cdr);
      take_cdr(target, target_cdr);
      take_cdr(fixation, fixation_cdr);
      take_cdr(diag, diag_cdr);
    }
  };
  auto send = [&](const char* frame, double x, double y, double z) {
    geometry_msgs_msg_dds__PointStamped_ m{};
    m.header.frame_id = const_cast<char*>(frame);
    m.header.stamp.sec = static_cast<int32_t>(dds::now_ns() / 1000000000LL);
    m.point.x = x;
    m.point.y = y;
    m.point.z = z;
    return dds_write(look_at, &m);
  };
  // How far the gaze turned between two joint states [rad] (the null-space
  // self-motion may still move the joints without turning it).
  auto gaze_turn_rad = [&](const std::vector<double>& a, const std::vector<double>& b) {
    VecJ qa = VecJ::Zero(n), qb = VecJ::Zero(n);
    for (int k = 0; k < n; ++k) qa[k] = a[static_cast<size_t>(k)], qb[k] = b[static_cast<size_t>(k)];
    KinematicsData ka, kb;
    forward_kinematics(head, qa, ka);
    forward_kinematics(head, qb, kb);
    return std::atan2(ka.n.cross(kb.n).norm(), ka.n.dot(kb.n));
  };

  pump(5000ms);  // tracking the static target
  const size_t diag_running = diag_cdr.size();
  ASSERT_TRUE(truth_m.allFinite()) << logs();

  // look_at in the base frame: the head goes there (forward kinematics of the servo's state).
  const Eigen::Vector3d p1(1.2, 0.35, 0.15);
  ASSERT_EQ(send(cfg.model.base_link.c_str(), p1.x(), p1.y(), p1.z()), 0);
  pump(2500ms);
  const double err1 = angle_to(head, q_now, p1) * 180.0 / M_PI;
  EXPECT_LT(err1, 1.0) << "look_at in " << cfg.model.base_link << "\n" << logs();

  // look_at in the camera's own frame: 1.5 m ahead, 0.3 m left, 0.2 m up of where it looks now.
  VecJ q_send = VecJ::Zero(n);
  for (int k = 0; k < n; ++k) q_send[k] = q_now[static_cast<size_t>(k)];
  KinematicsData kin;
  forward_kinematics(head, q_send, kin);
  const Eigen::Vector3d p_cam(1.5, 0.3, 0.2), p2 = kin.T_base_cam * p_cam;
  ASSERT_EQ(send(cfg.model.camera_link.c_str(), p_cam.x(), p_cam.y(), p_cam.z()), 0);
  pump(2500ms);
  const double err2 = angle_to(head, q_now, p2) * 180.0 / M_PI;
  EXPECT_LT(err2, 1.0) << "look_at in " << cfg.model.camera_link << "\n" << logs();

  // Refused: not finite, an unknown frame, behind the head. The head stays.
  const std::vector<double> q_before = q_now;
  ASSERT_EQ(send(cfg.model.base_link.c_str(), std::nan(""), 0.0, 1.0), 0);
  ASSERT_EQ(send("map", 1.0, 0.0, 0.0), 0);
  ASSERT_EQ(send(cfg.model.base_link.c_str(), -1.5, 0.0, 0.0), 0);
  pump(1500ms);
  // Still on p2 (judged by the angle to it: the null-space motion may move
  // the camera and turn the direction to p2 a little).
  const double turn_deg = gaze_turn_rad(q_before, q_now) * 180.0 / M_PI, still2 = angle_to(head, q_now, p2) * 180.0 / M_PI;
  EXPECT_LT(still2, 1.0) << "the head left its goal for a refused look_at\n" << logs();
  std::printf("look_at: base frame %.3f deg, camera frame %.3f deg off after 2.5 s; after the refused ones %.3f deg off "
              "(gaze turned %.3f deg)\n",
              err1, err2, still2, turn_deg);

  // kill -9 of the vision gateway: its diagnostics go STALE.
  procs.signal(vision, SIGKILL);
  const size_t diag_killed = diag_cdr.size();
  pump(5000ms);
  // tf_static for a late joiner (transient local, keep last 1).
  const dds_entity_t tf_static = ros_reader(participant, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf_static", true, 1);
  std::vector<std::vector<unsigned char>> static_cdr;
  for (int i = 0; i < 300 && static_cdr.empty(); ++i) {
    std::this_thread::sleep_for(10ms);
    take_cdr(tf_static, static_cdr);
  }
  const std::string bridge_log = ProcessGroup::read_file(dir + "/bridge.log");
  procs.stop_all(3s);
  ASSERT_EQ(static_cdr.size(), 1u) << "no tf_static for a late joiner\n" << bridge_log;

  EXPECT_NE(bridge_log.find("look_at refused: point (nan"), std::string::npos) << bridge_log;
  EXPECT_NE(bridge_log.find("look_at refused: unknown frame 'map'"), std::string::npos) << bridge_log;
  EXPECT_NE(bridge_log.find("refused by the controller"), std::string::npos) << bridge_log;
  ASSERT_GE(tf_cdr.size(), 1000u);
  ASSERT_GE(target_cdr.size(), 200u);

  // The independent decoder.
  write_payloads(dir + "/tf_static.bin", static_cdr);
  write_payloads(dir + "/tf.bin", tf_cdr);
  write_payloads(dir + "/target.bin", target_cdr);
  write_payloads(dir + "/fixation.bin", fixation_cdr);
  write_payloads(dir + "/diag.bin", diag_cdr);
  nlohmann::json expect;
  expect["base_link"] = cfg.model.base_link;
  expect["camera_link"] = cfg.model.camera_link;
  expect["joint_states"] = js_ref;
  expect["statuses"] = st_ref;
  expect["truth"] = {truth_m.x(), truth_m.y(), truth_m.z()};
  expect["diag_running_index"] = diag_running;
  expect["diag_killed_index"] = diag_killed;
  expect["services"] = {"gaze/gaze_controller", "gaze/servo_gateway", "gaze/vision_gateway"};
  const std::string ex = expect.dump();
  write_file(dir + "/expect_system.json", ex.data(), ex.size());
  const std::string out = dir + "/decode_system.out";
  const std::string command = "cd " + testing::source_dir() + "/tests/ros2_wire && timeout 120 node decode_system.js " +
                              dir + " > " + out + " 2>&1";
  const int rc = std::system(command.c_str());
  EXPECT_EQ(rc, 0) << ProcessGroup::read_file(out);
  std::cout << ProcessGroup::read_file(out);
}

}  // namespace
}  // namespace gaze
