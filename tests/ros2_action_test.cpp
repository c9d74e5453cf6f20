// control_msgs/action/PointHead through gaze_ros_bridge, driven the way a ROS 2
// action client (rclcpp_action over rmw_cyclonedds) drives it: the real
// servo_gateway, gaze_controller, vision_gateway (simulated camera) and
// gaze_ros_bridge on DDS domain 119 (loopback). The test writes the three
// services' requests on rq/<ns>/point_head/_action/*Request with a request
// header of its own (guid, sequence number) and reads the replies on
// rr/.../*Reply, the feedback and the status topic. Judged:
//   - by forward kinematics of the servo gateway's joint state (the head
//     points at an accepted goal's target; refused goals leave the gaze where
//     it was; a canceled goal leaves the head holding);
//   - by the independent decoder (tests/ros2_wire/decode_action.js:
//     npm's @foxglove/rosmsg2-serialization with control_msgs's PointHead.action
//     and action_msgs's CancelGoal.srv as ROS ships them) on the raw payloads
//     of every request, reply, feedback and status sample on the wire;
//   - by discovery: each service's request reader and reply writer carry the
//     same "serviceid=" USER_DATA (what rmw_cyclonedds's clients pair them by).
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/kinematics.hpp"
#include "ros2_msgs.h"
#include "support/process.hpp"
#include "support/ros2_raw.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <map>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using testing::ProcessGroup;
constexpr int kDomain = 119;
constexpr uint64_t kGuid = 0x1122334455667788ULL;  // our "client's" request writer
constexpr double kDeg = M_PI / 180.0;

// One service as a ROS client sees it: a request writer, a reply reader, and
// raw readers of both topics for the decoder.
struct Service {
  dds_entity_t rq = 0, rr = 0, raw_rq = 0, raw_rr = 0;
  std::vector<std::vector<unsigned char>> rq_cdr, rr_cdr;
  Service(dds::Participant& p, const std::string& name, const dds_topic_descriptor_t* rq_desc,
          const dds_topic_descriptor_t* rr_desc) {
    const std::string q = "rq/head0/point_head/_action/" + name + "Request";
    const std::string r = "rr/head0/point_head/_action/" + name + "Reply";
    rq = testing::ros_writer(p, rq_desc, q.c_str());
    rr = testing::ros_reader(p, rr_desc, r.c_str(), false, 64);
    raw_rq = testing::ros_reader(p, rq_desc, q.c_str(), false, 64);
    raw_rr = testing::ros_reader(p, rr_desc, r.c_str(), false, 64);
  }
  void pump() {
    testing::take_cdr(raw_rq, rq_cdr);
    testing::take_cdr(raw_rr, rr_cdr);
  }
};

template <typename T>
bool take_reply(dds_entity_t reader, int64_t seq, T& out) {
  for (;;) {
    void* ptrs[1] = {nullptr};
    dds_sample_info_t si;
    if (dds_take(reader, ptrs, &si, 1, 1) <= 0) return false;
    const T* r = static_cast<const T*>(ptrs[0]);
    const bool mine = si.valid_data && r->request_guid == kGuid && r->request_seq == seq;
    if (mine) std::memcpy(&out, r, sizeof(T));
    dds_return_loan(reader, ptrs, 1);
    if (mine) return true;
  }
}

// The "serviceid=" of an endpoint's USER_DATA as discovery announces it ("" if none).
std::string serviceid_of(const dds_builtintopic_endpoint_t* e) {
  void* ud = nullptr;
  size_t n = 0;
  if (!dds_qget_userdata(e->qos, &ud, &n) || ud == nullptr) return "";
  const std::string s(static_cast<const char*>(ud), n);
  dds_free(ud);
  const size_t at = s.find("serviceid=");
  return at == std::string::npos ? "" : s.substr(at + 10, s.find(';', at) - at - 10);
}

std::map<std::string, std::string> serviceids(dds_entity_t builtin) {
  std::map<std::string, std::string> out;
  void* ptrs[64] = {};
  dds_sample_info_t si[64];
  const dds_return_t n = dds_read(builtin, ptrs, si, 64, 64);
  for (int i = 0; i < n; ++i) {
    if (!si[i].valid_data) continue;
    const auto* e = static_cast<const dds_builtintopic_endpoint_t*>(ptrs[i]);
    const std::string id = serviceid_of(e);
    if (!id.empty()) out[e->topic_name] = id;
  }
  if (n > 0) dds_return_loan(builtin, ptrs, n);
  return out;
}

TEST(RosBridge, PointHeadActionAsARosClientDrivesItAndIsRefusedCanceledAndPreempted) {
  if (const std::string why = testing::missing_tools(); !why.empty()) GTEST_SKIP() << why;
  testing::use_loopback_domain(kDomain);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const HeadModel& head = *cfg.head;
  const int n = head.dof();
  dds::Participant participant("test", kDomain);
  dds::QosSpec js_qos = dds::system_qos(cfg).joint_state;
  js_qos.deadline_s = 0.0;
  dds::Reader<gaze_msgs_JointState> js(participant, dds::topic::kJointState, js_qos);
  Service send(participant, "send_goal", &control_msgs_action_dds__PointHead_SendGoal_Request__desc,
               &control_msgs_action_dds__PointHead_SendGoal_Response__desc);
  Service cancel(participant, "cancel_goal", &action_msgs_srv_dds__CancelGoal_Request__desc,
                 &action_msgs_srv_dds__CancelGoal_Response__desc);
  Service result(participant, "get_result", &control_msgs_action_dds__PointHead_GetResult_Request__desc,
                 &control_msgs_action_dds__PointHead_GetResult_Response__desc);
  const dds_entity_t feedback = testing::ros_reader(participant, &control_msgs_action_dds__PointHead_FeedbackMessage__desc,
                                                    "rt/head0/point_head/_action/feedback", false, 4096);
  const dds_entity_t status = testing::ros_reader(participant, &action_msgs_msg_dds__GoalStatusArray__desc,
                                                  "rt/head0/point_head/_action/status", true, 256);
  const dds_entity_t subs = dds_create_reader(participant.id(), DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION, nullptr, nullptr);
  const dds_entity_t pubs = dds_create_reader(participant.id(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);

  ProcessGroup procs;
  const std::string dir = testing::test_dir("ros2_action");
  procs.start("servo_gateway", {GAZE_BIN_DIR "/servo_gateway"}, dir + "/servo.log");
  procs.start("gaze_controller", {GAZE_BIN_DIR "/gaze_controller"}, dir + "/controller.log");
  procs.start("vision_gateway", {GAZE_BIN_DIR "/vision_gateway", "--source", "sim", "--trajectory", "static",
                                 "--min-readers", "1"},
              dir + "/vision.log");
  procs.start("gaze_ros_bridge", {GAZE_BIN_DIR "/gaze_ros_bridge", "--no-realtime", "--foxglove", "off"}, dir + "/bridge.log");
  auto logs = [&] {
    std::string s;
    for (const char* f : {"bridge", "controller"}) s += std::string("---- ") + f + "\n" + ProcessGroup::read_file(dir + "/" + f + ".log");
    return s;
  };
  for (Service* s : {&send, &cancel, &result}) {
    dds_publication_matched_status_t pm{};
    dds_subscription_matched_status_t sm{};
    // (the request writer also matches our own raw reader of its topic)
    for (int i = 0; i < 1000 && (pm.current_count < 2 || sm.current_count < 1); ++i) {
      std::this_thread::sleep_for(10ms);
      dds_get_publication_matched_status(s->rq, &pm);
      dds_get_subscription_matched_status(s->rr, &sm);
    }
    ASSERT_EQ(pm.current_count, 2u) << logs();
    ASSERT_EQ(sm.current_count, 1u) << logs();
  }

  std::vector<double> q(static_cast<size_t>(n), 0.0);
  std::vector<std::vector<unsigned char>> feedback_cdr, status_cdr;
  auto pump = [&](std::chrono::milliseconds d) {
    const auto end = std::chrono::steady_clock::now() + d;
    while (std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(5ms);
      gaze_msgs_JointState s{};
      if (js.take_newest(s)) {
        for (int k = 0; k < n; ++k) q[static_cast<size_t>(k)] = s.position_rad[k];
      }
      for (Service* sv : {&send, &cancel, &result}) sv->pump();
      testing::take_cdr(feedback, feedback_cdr);
      testing::take_cdr(status, status_cdr);
    }
  };
  auto gaze_of = [&](const std::vector<double>& qv) {
    VecJ qq = VecJ::Zero(n);
    for (int k = 0; k < n; ++k) qq[k] = qv[static_cast<size_t>(k)];
    KinematicsData k;
    forward_kinematics(head, qq, k);
    return k;
  };
  auto error_deg = [&](const Eigen::Vector3d& p) {
    const KinematicsData k = gaze_of(q);
    const Eigen::Vector3d d = p - k.p_m;
    return std::atan2(k.n.cross(d).norm(), k.n.dot(d)) / kDeg;
  };
  auto turn_deg = [&](const std::vector<double>& a, const std::vector<double>& b) {
    const KinematicsData ka = gaze_of(a), kb = gaze_of(b);
    return std::atan2(ka.n.cross(kb.n).norm(), ka.n.dot(kb.n)) / kDeg;
  };

  int64_t seq = 0;
  nlohmann::json expect;
  std::string frame_store[8];
  int next_frame = 0;
  // send_goal; returns the reply's accepted (-1: no reply within 2 s).
  auto send_goal = [&](uint8_t id, const Eigen::Vector3d& p, const char* pointing_frame, const Eigen::Vector3d& axis,
                       double max_velocity, double min_duration_s) {
    control_msgs_action_dds__PointHead_SendGoal_Request_ rq{};
    rq.request_guid = kGuid;
    rq.request_seq = ++seq;
    std::memset(rq.goal_id.uuid, id, 16);
    frame_store[next_frame % 8] = cfg.model.base_link;
    rq.goal.target.header.frame_id = frame_store[next_frame++ % 8].data();
    rq.goal.target.point = {p.x(), p.y(), p.z()};
    rq.goal.pointing_axis = {axis.x(), axis.y(), axis.z()};
    frame_store[next_frame % 8] = pointing_frame;
    rq.goal.pointing_frame = frame_store[next_frame++ % 8].data();
    rq.goal.min_duration.sec = static_cast<int32_t>(min_duration_s);
    rq.goal.min_duration.nanosec = static_cast<uint32_t>((min_duration_s - std::floor(min_duration_s)) * 1e9);
    rq.goal.max_velocity = max_velocity;
    expect["requests"].push_back({{"seq", rq.request_seq}, {"id", id}, {"point", {p.x(), p.y(), p.z()}},
                                  {"pointing_frame", pointing_frame}, {"axis", {axis.x(), axis.y(), axis.z()}},
                                  {"max_velocity", max_velocity}, {"min_duration_s", min_duration_s}});
    EXPECT_EQ(dds_write(send.rq, &rq), 0);
    control_msgs_action_dds__PointHead_SendGoal_Response_ r{};
    for (int i = 0; i < 400; ++i) {
      pump(5ms);
      if (take_reply(send.rr, rq.request_seq, r)) return r.accepted ? 1 : 0;
    }
    return -1;
  };
  auto get_result = [&](uint8_t id) {
    control_msgs_action_dds__PointHead_GetResult_Request_ rq{};
    rq.request_guid = kGuid;
    rq.request_seq = ++seq;
    std::memset(rq.goal_id.uuid, id, 16);
    EXPECT_EQ(dds_write(result.rq, &rq), 0);
    return rq.request_seq;
  };
  auto wait_result = [&](int64_t rseq, std::chrono::milliseconds bound) {
    control_msgs_action_dds__PointHead_GetResult_Response_ r{};
    const auto end = std::chrono::steady_clock::now() + bound;
    while (std::chrono::steady_clock::now() < end) {
      pump(5ms);
      if (take_reply(result.rr, rseq, r)) return static_cast<int>(r.status);
    }
    return -1;
  };

  pump(3000ms);  // tracking the static target
  const Eigen::Vector3d x_axis = Eigen::Vector3d::UnitX(), none = Eigen::Vector3d::Zero();

  // A: accepted, feedback, SUCCEEDED; the head points there.
  const Eigen::Vector3d pa(1.2, -0.3, 0.2);
  ASSERT_EQ(send_goal(0xA1, pa, cfg.model.camera_link.c_str(), x_axis, 0.0, 0.0), 1) << logs();
  const int64_t ra = get_result(0xA1);
  EXPECT_EQ(wait_result(ra, 5000ms), 4) << "A: SUCCEEDED\n" << logs();
  pump(300ms);
  const double err_a = error_deg(pa);
  EXPECT_LT(err_a, 1.0) << logs();

  // B: another axis, C: behind the head: not accepted; the gaze stays.
  const std::vector<double> q_before = q;
  EXPECT_EQ(send_goal(0xB2, Eigen::Vector3d(1.0, 0.2, 0.0), cfg.model.camera_link.c_str(), Eigen::Vector3d::UnitY(), 0.0, 0.0), 0);
  EXPECT_EQ(send_goal(0xC3, Eigen::Vector3d(-1.5, 0.0, 0.0), "", none, 0.0, 0.0), 0) << logs();
  pump(800ms);
  // Still on A (the direction to A turns a little as the null-space motion
  // moves the camera: judged by the angle to A, not by the gaze's turn).
  const double turn_refused = turn_deg(q_before, q), still_a = error_deg(pa);
  EXPECT_LT(still_a, 1.0) << "the head left A for a refused goal\n" << logs();

  // D preempted by E: D ABORTED, E SUCCEEDED.
  const Eigen::Vector3d pd(1.0, 0.8, 0.1), pe(1.0, -0.6, 0.0);
  ASSERT_EQ(send_goal(0xD4, pd, (cfg.model.camera_link + "_optical_frame").c_str(), Eigen::Vector3d::UnitZ(), 0.5, 2.0), 1);
  const int64_t rd = get_result(0xD4);
  pump(400ms);
  ASSERT_EQ(send_goal(0xE5, pe, "", none, 0.0, 0.0), 1);
  const int64_t re = get_result(0xE5);
  EXPECT_EQ(wait_result(rd, 2000ms), 6) << "D: ABORTED by E\n" << logs();
  EXPECT_EQ(wait_result(re, 6000ms), 4) << "E: SUCCEEDED\n" << logs();
  pump(300ms);
  const double err_e = error_deg(pe);
  EXPECT_LT(err_e, 1.0);

  // F canceled on the way: CANCELED, and the head holds.
  const Eigen::Vector3d pf(1.0, 0.7, 0.3);
  ASSERT_EQ(send_goal(0xF6, pf, "", none, 0.0, 2.0), 1);
  const int64_t rf = get_result(0xF6);
  pump(400ms);
  action_msgs_srv_dds__CancelGoal_Request_ crq{};
  crq.request_guid = kGuid;
  crq.request_seq = ++seq;
  std::memset(crq.goal_info.goal_id.uuid, 0xF6, 16);
  ASSERT_EQ(dds_write(cancel.rq, &crq), 0);
  EXPECT_EQ(wait_result(rf, 2000ms), 5) << "F: CANCELED\n" << logs();
  pump(200ms);
  const std::vector<double> q_cancel = q;
  pump(1500ms);
  const double turn_after_cancel = turn_deg(q_cancel, q), left_f = error_deg(pf);
  EXPECT_LT(turn_after_cancel, 1.0) << "the head went on after the cancel";
  EXPECT_GT(left_f, 5.0) << "F reached anyway";
  // Unknown goal id: UNKNOWN_GOAL_ID.
  crq.request_seq = ++seq;
  std::memset(crq.goal_info.goal_id.uuid, 0x77, 16);
  ASSERT_EQ(dds_write(cancel.rq, &crq), 0);
  pump(500ms);

  // The serviceids discovery announces: each request reader's equals its reply writer's.
  const auto sub_ids = serviceids(subs), pub_ids = serviceids(pubs);
  procs.stop_all(3s);
  for (const char* s : {"send_goal", "cancel_goal", "get_result"}) {
    const std::string rqn = std::string("rq/head0/point_head/_action/") + s + "Request";
    const std::string rrn = std::string("rr/head0/point_head/_action/") + s + "Reply";
    ASSERT_EQ(sub_ids.count(rqn), 1u) << rqn << ": no serviceid on its reader";
    ASSERT_EQ(pub_ids.count(rrn), 1u) << rrn << ": no serviceid on its writer";
    EXPECT_EQ(sub_ids.at(rqn), pub_ids.at(rrn)) << s;
  }
  std::printf("PointHead: A %.3f deg off, after the refused goals %.3f deg off A (gaze turned %.3f deg), E %.3f deg "
              "off, after cancel %.3f deg of turn (F still %.1f deg away)\n",
              err_a, still_a, turn_refused, err_e, turn_after_cancel, left_f);

  // The independent decoder.
  testing::write_payloads(dir + "/send_goal_rq.bin", send.rq_cdr);
  testing::write_payloads(dir + "/send_goal_rr.bin", send.rr_cdr);
  testing::write_payloads(dir + "/cancel_goal_rq.bin", cancel.rq_cdr);
  testing::write_payloads(dir + "/cancel_goal_rr.bin", cancel.rr_cdr);
  testing::write_payloads(dir + "/get_result_rq.bin", result.rq_cdr);
  testing::write_payloads(dir + "/get_result_rr.bin", result.rr_cdr);
  testing::write_payloads(dir + "/feedback.bin", feedback_cdr);
  testing::write_payloads(dir + "/status.bin", status_cdr);
  expect["guid"] = std::to_string(kGuid);
  expect["accepted"] = {{"161", true}, {"178", false}, {"195", false}, {"212", true}, {"229", true}, {"246", true}};
  expect["final_status"] = {{"161", 4}, {"212", 6}, {"229", 4}, {"246", 5}};
  const std::string ex = expect.dump();
  testing::write_file(dir + "/expect_action.json", ex.data(), ex.size());
  const std::string out = dir + "/decode_action.out";
  const std::string command = "cd " + testing::source_dir() + "/tests/ros2_wire && timeout 120 node decode_action.js " +
                              dir + " > " + out + " 2>&1";
  EXPECT_EQ(std::system(command.c_str()), 0) << ProcessGroup::read_file(out);
  std::cout << ProcessGroup::read_file(out);
}

}  // namespace
}  // namespace gaze
