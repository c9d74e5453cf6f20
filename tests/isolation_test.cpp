// Isolation of systems: two launchers (deploy/launch.sh) on one machine and
// one DDS domain. With different robot ids (DDS partitions) each runs as if
// alone: both track with their normal error, neither sees the other's
// writers, both exit 0. With the same robot id the second system's servo
// gateway and controller are intruders: detected, refused, the head
// stopped, said in the log at error level, and the run exits 4.
// (Caught: without the partition, the first test sees two joint-state
// writers and INTRUSION; without the intrusion checks, the second one
// exits 0 with the two systems mixed.)
#include "support/process.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;

std::string launcher() { return testing::source_dir() + "/deploy/launch.sh"; }

std::vector<std::string> launch_args(const std::string& dir, const std::string& robot_id, int domain, int port,
                                     double duration_s) {
  return {"/bin/bash", launcher(), "--duration", std::to_string(duration_s), "--trajectory", "figure8", "--out",
          dir + "/out", "--domain", std::to_string(domain), "--no-realtime", "--robot-id", robot_id,
          "--config",
          // Two monitors on one machine: a Prometheus port each, and a free port each for the web view.
          testing::config_copy(dir, {{"prometheus_address: 127.0.0.1:9464", "prometheus_address: 127.0.0.1:" + std::to_string(port)},
                                     {"web_address: 127.0.0.1:9470", "web_address: 127.0.0.1:0"}})};
}

int exit_code(int st) { return st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1; }

TEST(Isolation, TwoRobotIdsOnOneDomainNeverMeet) {
  constexpr int kDomain = 81;
  testing::use_loopback_domain(kDomain);
  const std::string dir = testing::test_dir("isolation_two_ids");
  testing::ProcessGroup procs;
  const size_t a = procs.start("launch_a", launch_args(dir + "/a", "iso_a", kDomain, 19471, 12), dir + "/a.log");
  std::this_thread::sleep_for(3s);  // the second joins a running system, as in the field
  const size_t b = procs.start("launch_b", launch_args(dir + "/b", "iso_b", kDomain, 19472, 9), dir + "/b.log");
  const int sa = procs.wait(a, 120s), sb = procs.wait(b, 60s);
  for (const char* r : {"a", "b"}) {
    const std::string run = dir + "/" + r;
    const std::string log = testing::ProcessGroup::read_file(dir + "/" + r + ".log");
    EXPECT_EQ(exit_code(r[0] == 'a' ? sa : sb), 0) << r << "\n" << log;
    EXPECT_EQ(log.find("INTRUSION"), std::string::npos) << r << "\n" << log;
    for (const char* svc : {"gaze_controller", "servo_gateway"}) {
      const std::string s = testing::ProcessGroup::read_file(run + "/out/logs/" + svc + ".log");
      EXPECT_NE(s.find("robot id iso_" + std::string(r) + " (partition gaze.iso_" + r + ")"), std::string::npos) << s;
      EXPECT_EQ(s.find("(2 alive)"), std::string::npos) << r << ": " << svc << " saw two writers of one topic\n" << s;
      EXPECT_EQ(s.find("INTRUSION"), std::string::npos) << s;
    }
    // Judged against the in-process simulator on the same trajectory and seed (the launcher's sim_summary.json).
    std::ifstream sf(run + "/out/summary.json"), rf(run + "/out/sim_summary.json");
    ASSERT_TRUE(sf.good() && rf.good()) << r;
    const nlohmann::json j = nlohmann::json::parse(sf), ref = nlohmann::json::parse(rf);
    const double max_deg = j["pointing_error_deg"]["max"].get<double>();
    const double rms_deg = j["pointing_error_deg"]["rms"].get<double>();
    const double ref_max = ref["pointing_error_deg"]["max"].get<double>();
    const double ref_rms = ref["pointing_error_deg"]["rms"].get<double>();
    std::printf("run %s: pointing error rms %.2f deg, max %.2f deg (in-process rms %.2f, max %.2f)\n", r, rms_deg,
                max_deg, ref_rms, ref_max);
    EXPECT_LT(rms_deg, 1.5 * ref_rms + 0.5) << r << ": the other system disturbed this one";
    EXPECT_LT(max_deg, ref_max + 4.0) << r << ": the other system disturbed this one (the mixed run reached 35 deg)";
  }
  EXPECT_TRUE(testing::wait_none_left(kDomain, 3s).empty()) << "processes left";
}

TEST(Isolation, ASecondSystemWithTheSameRobotIdIsRefusedAndTheRunSaysSo) {
  constexpr int kDomain = 82;
  testing::use_loopback_domain(kDomain);
  const std::string dir = testing::test_dir("isolation_same_id");
  testing::ProcessGroup procs;
  const size_t a = procs.start("launch_a", launch_args(dir + "/a", "iso_same", kDomain, 19473, 40), dir + "/a.log");
  std::this_thread::sleep_for(4s);
  const auto t_b = std::chrono::steady_clock::now();
  const size_t b = procs.start("launch_b", launch_args(dir + "/b", "iso_same", kDomain, 19474, 40), dir + "/b.log");
  const int sa = procs.wait(a, 60s);
  const double a_end_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_b).count();
  const int sb = procs.wait(b, 60s);
  const std::string la = testing::ProcessGroup::read_file(dir + "/a.log");
  const std::string lb = testing::ProcessGroup::read_file(dir + "/b.log");
  EXPECT_EQ(exit_code(sa), 4) << la;
  EXPECT_NE(la.find("launch.sh: INTRUSION"), std::string::npos) << la;
  EXPECT_LT(a_end_s, 20.0) << "the first run went on with an intruder";
  EXPECT_NE(exit_code(sb), 0) << lb;
  // Who saw it: an error line in the first system's own logs.
  std::string services;
  for (const char* svc : {"gaze_controller", "servo_gateway"}) {
    services += testing::ProcessGroup::read_file(dir + "/a/out/logs/" + svc + ".log");
  }
  EXPECT_NE(services.find("[error] INTRUSION"), std::string::npos) << services;
  EXPECT_NE(services.find("exiting with status 4"), std::string::npos) << services;
  EXPECT_TRUE(testing::wait_none_left(kDomain, 3s).empty()) << "processes left";
}

}  // namespace
}  // namespace gaze
