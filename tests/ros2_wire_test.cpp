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
#include "gaze/dds/topics.hpp"
#include "ros2_msgs.h"
#include "support/process.hpp"

#include <dds/ddsi/ddsi_serdata.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using testing::ProcessGroup;

constexpr int kDomain = 95;
std::string modules_dir() { return testing::source_dir() + "/tests/ros2_wire/node_modules"; }

std::string missing_tools() {
  if (std::system("command -v node >/dev/null 2>&1") != 0) return "node not installed (scripts/install-deps.sh)";
  if (!fs::exists(modules_dir() + "/@foxglove/rosmsg2-serialization/package.json")) {
    return "@foxglove/rosmsg2-serialization not installed (scripts/install-deps.sh: npm ci --prefix tests/ros2_wire)";
  }
  return "";
}

// A raw reader of a ROS 2 topic: no partition (ROS 2 uses none), reliable.
dds_entity_t ros_reader(dds::Participant& p, const dds_topic_descriptor_t* desc, const char* name, bool transient_local,
                        int depth) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(q, transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  const dds_entity_t r = dds_create_reader(p.id(), p.topic(desc, name), q, nullptr);
  dds_delete_qos(q);
  return r;
}

// Takes every serialized sample available; appends the payloads (with their
// 4-byte encapsulation header) to out.
void take_cdr(dds_entity_t reader, std::vector<std::vector<unsigned char>>& out) {
  for (;;) {
    ddsi_serdata* sd[16];
    dds_sample_info_t si[16];
    const dds_return_t n = dds_takecdr(reader, sd, 16, si, DDS_ANY_STATE);
    if (n <= 0) return;
    for (int i = 0; i < n; ++i) {
      if (si[i].valid_data) {
        std::vector<unsigned char> b(ddsi_serdata_size(sd[i]));
        ddsi_serdata_to_ser(sd[i], 0, b.size(), b.data());
        out.push_back(std::move(b));
      }
      ddsi_serdata_unref(sd[i]);
    }
  }
}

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

void write_file(const std::string& path, const void* data, size_t size) {
  std::ofstream f(path, std::ios::binary);
  f.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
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
  procs.start("gaze_ros_bridge", {GAZE_BIN_DIR "/gaze_ros_bridge", "--no-realtime"}, dir + "/bridge.log");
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
  ASSERT_EQ(announced.size(), 2u) << "publications on rt/: exactly the two topics";
  EXPECT_EQ(announced.at(js_topic).type, "sensor_msgs::msg::dds_::JointState_");
  EXPECT_EQ(announced.at(rd_topic).type, "std_msgs::msg::dds_::String_");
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

}  // namespace
}  // namespace gaze
