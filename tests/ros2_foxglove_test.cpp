// The Foxglove WebSocket server of gaze_ros_bridge, judged by npm's
// @foxglove/ws-protocol client (tests/ros2_wire/foxglove_client.js): the real
// servo_gateway and gaze_ros_bridge on DDS domain 110 (loopback), the server
// on a free port of 127.0.0.1. Three clients at once:
//   - a slow one: 64 subscriptions to joint_states, then it stops reading;
//   - a flooding one: 2000 subscribe requests and a 200 kB frame;
//   - the checking one: every channel advertised with a ros2msg schema, a
//     joint state decoded within 2 s of connecting, the latched tf_static and
//     robot_description, everything decodable, a client publish and a
//     malformed request refused.
// Judged against independent references: the decoded joint states are the
// servo gateway's gaze/joint_state samples of the same stamps, bit for bit;
// the checking client gets (nearly) every joint state although the slow one
// stalls; the bridge's ROS topic is not slowed (our own DDS reader of
// rt/head0/joint_states gets every sample); the bridge drops frames only for
// the slow client and says so; the flooding client is cut off.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "ros2_msgs.h"
#include "support/process.hpp"
#include "support/ros2_raw.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <climits>
#include <map>
#include <regex>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using testing::ProcessGroup;
constexpr int kDomain = 110;

TEST(RosBridge, FoxgloveClientsSeeTheHeadLiveAndASlowOneSlowsNothing) {
  if (const std::string why = testing::missing_tools(); !why.empty()) GTEST_SKIP() << why;
  if (!std::filesystem::exists(testing::source_dir() + "/tests/ros2_wire/node_modules/@foxglove/ws-protocol/package.json")) {
    GTEST_SKIP() << "@foxglove/ws-protocol not installed (scripts/install-deps.sh: npm ci --prefix tests/ros2_wire)";
  }
  testing::use_loopback_domain(kDomain);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  dds::Participant participant("test", kDomain);
  dds::QosSpec js_qos = dds::system_qos(cfg).joint_state;
  js_qos.history_depth = 64;
  js_qos.deadline_s = 0.0;
  dds::Reader<gaze_msgs_JointState> ours(participant, dds::topic::kJointState, js_qos);
  const dds_entity_t ros_js =
      testing::ros_reader(participant, &sensor_msgs_msg_dds__JointState__desc, "rt/head0/joint_states", false, 4096);

  ProcessGroup procs;
  const std::string dir = testing::test_dir("ros2_foxglove");
  procs.start("servo_gateway", {GAZE_BIN_DIR "/servo_gateway", "--no-realtime"}, dir + "/servo.log");
  const size_t bridge = procs.start("gaze_ros_bridge", {GAZE_BIN_DIR "/gaze_ros_bridge", "--no-realtime", "--foxglove",
                                                        "127.0.0.1:0"},
                                    dir + "/bridge.log");
  std::string url;
  for (int i = 0; i < 500 && url.empty(); ++i) {
    std::this_thread::sleep_for(10ms);
    std::smatch m;
    const std::string log = ProcessGroup::read_file(dir + "/bridge.log");
    if (std::regex_search(log, m, std::regex("ws://127\\.0\\.0\\.1:[0-9]+"))) url = m.str();
  }
  ASSERT_FALSE(url.empty()) << ProcessGroup::read_file(dir + "/bridge.log");

  const std::string js_dir = testing::source_dir() + "/tests/ros2_wire";
  auto client = [&](const char* mode, int seconds) {
    return procs.start(std::string("foxglove_") + mode,
                       {"/usr/bin/env", "node", js_dir + "/foxglove_client.js", url, mode, std::to_string(seconds),
                        dir + "/" + mode + ".json"},
                       dir + "/" + mode + ".out");
  };
  const size_t slow = client("slow", 9);
  std::this_thread::sleep_for(2500ms);  // the slow client's queue is full by now
  const size_t flood = client("flood", 2);
  const size_t check = client("check", 5);

  // Meanwhile: every gaze/joint_state and every ROS copy, for 6 s.
  std::map<int64_t, std::vector<double>> reference;
  std::vector<std::vector<unsigned char>> ros_cdr;
  size_t ours_n = 0;
  testing::take_cdr(ros_js, ros_cdr);  // what came before the window
  ros_cdr.clear();
  while (ours.take_newest(*std::make_unique<gaze_msgs_JointState>())) {
  }
  const auto end = std::chrono::steady_clock::now() + 6s;
  while (std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(5ms);
    gaze_msgs_JointState s[16];
    dds_sample_info_t si[16];
    for (int got = 16; got == 16;) {
      got = ours.take(s, si, 16);
      for (int i = 0; i < got; ++i, ++ours_n) {
        reference[s[i].stamp_ns] = std::vector<double>(s[i].position_rad, s[i].position_rad + s[i].n_joints);
      }
    }
    testing::take_cdr(ros_js, ros_cdr);
  }
  const int check_status = procs.wait(check, 20s), flood_status = procs.wait(flood, 20s);
  procs.wait(slow, 20s);
  // Memory bounded after the stalled client, the flood and the 2 GiB frame.
  const std::string status = ProcessGroup::read_file("/proc/" + std::to_string(procs.child(bridge).pid) + "/status");
  std::smatch rss;
  ASSERT_TRUE(std::regex_search(status, rss, std::regex("VmRSS:\\s+(\\d+) kB"))) << status;
  const double rss_mb = std::stod(rss[1]) / 1024.0;
  EXPECT_LT(rss_mb, 64.0) << "the bridge's memory grew";
  procs.signal(bridge, SIGTERM);
  procs.wait(bridge, 10s);
  procs.stop_all(3s);
  const std::string check_out = ProcessGroup::read_file(dir + "/check.out");
  const std::string bridge_log = ProcessGroup::read_file(dir + "/bridge.log");
  std::cout << check_out << ProcessGroup::read_file(dir + "/flood.out");
  EXPECT_TRUE(WIFEXITED(check_status) && WEXITSTATUS(check_status) == 0) << check_out;
  EXPECT_TRUE(WIFEXITED(flood_status) && WEXITSTATUS(flood_status) == 0) << ProcessGroup::read_file(dir + "/flood.out");

  // The checking client's joint states: the servo gateway's, bit for bit, and nearly all of them.
  const nlohmann::json seen = nlohmann::json::parse(ProcessGroup::read_file(dir + "/check.json"));
  size_t matched = 0, exact = 0;
  int64_t first = INT64_MAX, last = INT64_MIN;
  for (const auto& j : seen["joint_states"]) {
    const int64_t stamp = std::stoll(j["stamp_ns"].get<std::string>());
    first = std::min(first, stamp), last = std::max(last, stamp);
    const auto it = reference.find(stamp);
    if (it == reference.end()) continue;
    ++matched;
    if (j["position"].get<std::vector<double>>() == it->second) ++exact;
  }
  // Every joint state the servo gateway published while the client was subscribed.
  size_t published = 0;
  for (const auto& [stamp, q] : reference) published += stamp >= first && stamp <= last;
  const double got = seen["counts"]["/head0/joint_states"].get<double>();
  std::printf("Foxglove: bridge RSS %.1f MB at the end; ", rss_mb);
  std::printf("%zu joint states decoded, %zu matched a gaze/joint_state stamp, %zu bit-equal; %.0f in 5 s "
              "(%zu published meanwhile); ROS topic %zu of %zu samples\n",
              seen["joint_states"].size(), matched, exact, got, published, ros_cdr.size(), ours_n);
  EXPECT_GT(matched, 0.9 * static_cast<double>(seen["joint_states"].size()));
  EXPECT_EQ(exact, matched);
  EXPECT_GE(static_cast<double>(matched), 0.98 * static_cast<double>(published))
      << "the checking client missed joint states beside the stalled one";
  EXPECT_GE(static_cast<double>(ros_cdr.size()), 0.98 * static_cast<double>(ours_n)) << "the ROS topic was slowed";
  // The bridge's own account: frames dropped (for the slow client), bad requests counted.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(bridge_log, m, std::regex("(\\d+) messages sent, (\\d+) dropped for slow clients, (\\d+) bad requests")))
      << bridge_log;
  EXPECT_GT(std::stoull(m[2]), 0u) << "the slow client's queue never overflowed";
  EXPECT_GE(std::stoull(m[3]), 3u) << "the refused requests were not counted";
  EXPECT_NE(bridge_log.find("connection closed"), std::string::npos) << "the flooding client was not cut off";
}

}  // namespace
}  // namespace gaze
