// The ROS bridge's latency (scripts/bench-ros-bridge.sh): with servo_gateway
// and gaze_ros_bridge running on the domain, this program reads
//   gaze/joint_state          (the servo gateway's sample: its source timestamp
//                              = when it was written, and its arrival here), and
//   rt/<ns>/joint_states      (the bridge's copy: its arrival here),
// both stamped in Cyclone's receive thread (listeners, as bench_dds_hop), and
// matches them by the sample's stamp. It prints, over --duration s:
//   direct  = gaze/joint_state arrival - its source timestamp (one DDS hop),
//   bridged = rt/<ns>/joint_states arrival - the same source timestamp
//             (two hops and the bridge's work), and bridged - direct
// as p50 / p99 / max [us].
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "ros2_msgs.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <mutex>
#include <thread>
#include <unordered_map>
#include <vector>

namespace {

struct Arrivals {
  std::mutex m;
  std::unordered_map<int64_t, std::pair<int64_t, int64_t>> direct;  // stamp -> (source ts, arrival) [ns]
  std::unordered_map<int64_t, int64_t> bridged;                     // stamp -> arrival [ns]
};
Arrivals g_arrivals;

void on_ours(dds_entity_t reader, void*) {
  void* ptrs[16] = {};
  dds_sample_info_t si[16];
  const int64_t now = gaze::dds::now_ns();
  const dds_return_t n = dds_take(reader, ptrs, si, 16, 16);
  std::lock_guard<std::mutex> lock(g_arrivals.m);
  for (int i = 0; i < n; ++i) {
    if (!si[i].valid_data) continue;
    const auto* s = static_cast<const gaze_msgs_JointState*>(ptrs[i]);
    g_arrivals.direct[s->stamp_ns] = {si[i].source_timestamp, now};
  }
  if (n > 0) dds_return_loan(reader, ptrs, n);
}

void on_ros(dds_entity_t reader, void*) {
  void* ptrs[16] = {};
  dds_sample_info_t si[16];
  const int64_t now = gaze::dds::now_ns();
  const dds_return_t n = dds_take(reader, ptrs, si, 16, 16);
  std::lock_guard<std::mutex> lock(g_arrivals.m);
  for (int i = 0; i < n; ++i) {
    if (!si[i].valid_data) continue;
    const auto* m = static_cast<const sensor_msgs_msg_dds__JointState_*>(ptrs[i]);
    g_arrivals.bridged[int64_t{m->header.stamp.sec} * 1000000000LL + m->header.stamp.nanosec] = now;
  }
  if (n > 0) dds_return_loan(reader, ptrs, n);
}

void print(const char* what, std::vector<double> v) {
  if (v.empty()) {
    std::printf("%-8s no samples\n", what);
    return;
  }
  std::sort(v.begin(), v.end());
  auto q = [&v](double p) { return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))]; };
  std::printf("%-8s n %zu  p50 %.1f us  p99 %.1f us  max %.1f us\n", what, v.size(), q(0.5), q(0.99), v.back());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_ros_bridge: gaze/joint_state -> rt/<ns>/joint_states latency through gaze_ros_bridge"};
  double duration_s = 20.0;
  std::string config = GAZE_SOURCE_DIR "/config/gaze.yaml";
  app.add_option("--duration", duration_s, "measurement time [s]")->check(CLI::Range(1.0, 3600.0));
  app.add_option("--config", config, "configuration");
  CLI11_PARSE(app, argc, argv);
  const gaze::GazeConfig cfg = gaze::load_config(config);
  gaze::dds::Participant p("bench_ros_bridge", cfg.services.dds.domain_id, gaze::dds::effective_robot_id(cfg.robot_id));
  gaze::dds::QosSpec js = gaze::dds::system_qos(cfg).joint_state;
  js.history_depth = 16;
  js.deadline_s = 0.0;
  gaze::dds::Reader<gaze_msgs_JointState> ours(p, gaze::dds::topic::kJointState, js, on_ours, nullptr);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 16);
  dds_listener_t* l = dds_create_listener(nullptr);
  dds_lset_data_available(l, on_ros);
  const std::string topic = "rt/" + gaze::dds::effective_robot_id(cfg.robot_id) + "/joint_states";
  const dds_entity_t ros = dds_create_reader(p.id(), p.topic(&sensor_msgs_msg_dds__JointState__desc, topic.c_str()), q, l);
  dds_delete_qos(q);
  dds_delete_listener(l);
  if (ros < 0) {
    std::fprintf(stderr, "dds_create_reader %s: %s\n", topic.c_str(), dds_strretcode(ros));
    return 1;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int64_t>(duration_s * 1000)));
  std::vector<double> direct, bridged, added;
  {
    std::lock_guard<std::mutex> lock(g_arrivals.m);
    for (const auto& [stamp, arrival] : g_arrivals.bridged) {
      const auto it = g_arrivals.direct.find(stamp);
      if (it == g_arrivals.direct.end()) continue;
      const double d = static_cast<double>(it->second.second - it->second.first) * 1e-3;
      const double b = static_cast<double>(arrival - it->second.first) * 1e-3;
      direct.push_back(d);
      bridged.push_back(b);
      added.push_back(b - d);
    }
    std::printf("%s: %zu joint states read, %zu bridged copies, %zu matched\n", topic.c_str(), g_arrivals.direct.size(),
                g_arrivals.bridged.size(), direct.size());
  }
  print("direct", direct);
  print("bridged", bridged);
  print("added", added);
  return direct.empty() ? 1 : 0;
}
