// Isolation of systems: two launchers (deploy/launch.sh) on one machine and
// one DDS domain. With different robot ids (DDS partitions) each runs as if
// alone: both track with their normal error, neither sees the other's
// writers, both exit 0. With the same robot id the second one is refused
// before it starts anything (the start check, issue 22: status 5), and so is
// a second servo gateway, vision source or controller started by hand; a hot
// standby is not; the first run is undisturbed. A writer that skips the
// check is still an intruder at run time (INTRUSION, exit 4).
// (Caught: without the partition, the first test sees two joint-state
// writers and INTRUSION; see each test for the rest.)
#include "support/process.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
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

// The first run, judged on its own: exit 0, no INTRUSION anywhere, one writer
// per role, and its pointing error (summary.json, from its own recording
// against the true target) within the bound of its in-process reference on
// the same trajectory and seed, as TwoRobotIdsOnOneDomainNeverMeet judges it.
// (standby_joined: a hot standby joined by hand, the second command writer the servo gateway saw.)
void expect_undisturbed(const std::string& run, const std::string& log, int status, bool standby_joined = false) {
  EXPECT_EQ(exit_code(status), 0) << log;
  EXPECT_EQ(log.find("INTRUSION"), std::string::npos) << log;
  for (const char* svc : {"gaze_controller", "servo_gateway"}) {
    std::string s = testing::ProcessGroup::read_file(run + "/out/logs/" + svc + ".log");
    EXPECT_EQ(s.find("INTRUSION"), std::string::npos) << svc << "\n" << s;
    const std::string standby = "gaze/joint_command: writer alive (2 alive)";
    if (const size_t at = s.find(standby); standby_joined && at != std::string::npos) s.erase(at, standby.size());
    EXPECT_EQ(s.find("(2 alive)"), std::string::npos) << svc << " saw two writers of one topic\n" << s;
  }
  std::ifstream sf(run + "/out/summary.json"), rf(run + "/out/sim_summary.json");
  ASSERT_TRUE(sf.good() && rf.good()) << log;
  const nlohmann::json j = nlohmann::json::parse(sf), ref = nlohmann::json::parse(rf);
  const double max_deg = j["pointing_error_deg"]["max"].get<double>(), rms_deg = j["pointing_error_deg"]["rms"].get<double>();
  const double ref_max = ref["pointing_error_deg"]["max"].get<double>(), ref_rms = ref["pointing_error_deg"]["rms"].get<double>();
  std::printf("first run: pointing error rms %.2f deg, max %.2f deg (in-process rms %.2f, max %.2f), %.1f s\n", rms_deg,
              max_deg, ref_rms, ref_max, j["duration_s"].get<double>());
  EXPECT_LT(rms_deg, 1.5 * ref_rms + 0.5) << "the second start disturbed the first run";
  EXPECT_LT(max_deg, ref_max + 4.0) << "the second start disturbed the first run";
  EXPECT_GT(j["duration_s"].get<double>(), 0.9 * ref["duration_s"].get<double>()) << "the first run was cut short";
}

// The pid the launcher printed for one of its services ("started NAME (pid N)").
std::string started_pid(const std::string& log, const std::string& name) {
  const std::string key = "started " + name + " (pid ";
  const size_t at = log.find(key);
  if (at == std::string::npos) return "?";
  return log.substr(at + key.size(), log.find(')', at) - at - key.size());
}

// Issue 22 part 1: a second launcher with the defaults (the same robot id and
// domain, even the same Prometheus port) is refused before it starts anything
// (`gazectl check-head`, status 5, which role, host and pid, how to start
// beside it); the first run does not notice: it tracks to its end with its
// normal error and exits 0. (Caught: the check disabled, or looking in
// another partition: the second system starts, the first sees an INTRUSION
// and stops, exit 4; the second dies on the Prometheus port, status 1.)
TEST(Isolation, ASecondSystemWithTheSameRobotIdIsRefusedBeforeItActs) {
  constexpr int kDomain = 82;
  testing::use_loopback_domain(kDomain);
  const std::string dir = testing::test_dir("isolation_same_id");
  testing::ProcessGroup procs;
  const std::vector<std::string> args_a = launch_args(dir + "/a", "iso_same", kDomain, 19473, 20);
  const size_t a = procs.start("launch_a", args_a, dir + "/a.log");
  std::this_thread::sleep_for(6s);  // a running system, as in the field
  // The second with the first one's configuration: its Prometheus port is taken too.
  std::vector<std::string> args_b = args_a;
  args_b[7] = dir + "/b/out";  // (--out)
  const auto t_b = std::chrono::steady_clock::now();
  const size_t b = procs.start("launch_b", args_b, dir + "/b.log");
  const int sb = procs.wait(b, 30s);
  const double b_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_b).count();
  const int sa = procs.wait(a, 90s);
  const std::string la = testing::ProcessGroup::read_file(dir + "/a.log");
  const std::string lb = testing::ProcessGroup::read_file(dir + "/b.log");
  std::printf("second launcher: exit %d after %.2f s\n", exit_code(sb), b_s);
  EXPECT_EQ(exit_code(sb), 5) << lb;
  EXPECT_LT(b_s, 5.0) << lb;
  EXPECT_NE(lb.find("launch.sh: REFUSED: this head is already driven; nothing was started"), std::string::npos) << lb;
  EXPECT_NE(lb.find("already has a live servo gateway"), std::string::npos) << lb;
  EXPECT_NE(lb.find("pid " + started_pid(la, "servo_gateway") + " (servo_gateway) on host"), std::string::npos) << lb << la;
  EXPECT_NE(lb.find("robot id iso_same"), std::string::npos) << lb;
  EXPECT_NE(lb.find("another robot id (--robot-id"), std::string::npos) << lb;
  EXPECT_NE(lb.find("another DDS domain (--domain"), std::string::npos) << lb;
  EXPECT_EQ(lb.find("started "), std::string::npos) << "the second launcher started something\n" << lb;
  EXPECT_EQ(lb.find("Prometheus"), std::string::npos) << "the check comes before the port\n" << lb;
  EXPECT_FALSE(std::filesystem::exists(dir + "/b/out")) << "the refused launcher made its output folder";
  expect_undisturbed(dir + "/a", la, sa);
  EXPECT_TRUE(testing::wait_none_left(kDomain, 3s).empty()) << "processes left";
}

// The same for a second servo gateway, vision source and controller started
// by hand beside a running system: each refused at its own start (status 5,
// its role and the running one's pid), nothing written; a hot standby (its
// own id, a lower strength) is not refused and runs; the first run is
// undisturbed. (Caught: the standby exception removed: the standby exits 5.)
TEST(Isolation, ASecondServiceStartedByHandIsRefusedAndAStandbyIsNot) {
  constexpr int kDomain = 106;
  testing::use_loopback_domain(kDomain);
  const std::string dir = testing::test_dir("isolation_by_hand");
  testing::ProcessGroup procs;
  const size_t a = procs.start("launch_a", launch_args(dir + "/a", "iso_hand", kDomain, 19475, 22), dir + "/a.log");
  std::this_thread::sleep_for(6s);
  setenv("GAZE_ROBOT_ID", "iso_hand", 1);
  const std::string bin = std::string(GAZE_BINARY_DIR) + "/bin/";
  const std::string la_early = testing::ProcessGroup::read_file(dir + "/a.log");
  struct ByHand {
    const char* name;
    std::vector<std::string> argv;
    const char* role;
    const char* runner;
  };
  const std::vector<ByHand> refused = {
      {"servo_gateway", {bin + "servo_gateway", "--no-realtime", "--duration", "5"}, "servo gateway", "servo_gateway"},
      {"vision_gateway", {bin + "vision_gateway", "--source", "sim", "--trajectory", "static", "--duration", "5"},
       "vision source", "vision_gateway"},
      {"gaze_controller", {bin + "gaze_controller", "--no-realtime", "--duration", "5"}, "controller", "gaze_controller"}};
  for (const ByHand& h : refused) {
    const auto t0 = std::chrono::steady_clock::now();
    const size_t i = procs.start(h.name, h.argv, dir + "/" + h.name + ".log");
    const int st = procs.wait(i, 15s);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string log = testing::ProcessGroup::read_file(dir + "/" + h.name + ".log");
    std::printf("%s by hand: exit %d after %.2f s\n", h.name, exit_code(st), s);
    EXPECT_EQ(exit_code(st), 5) << h.name << "\n" << log;
    EXPECT_LT(s, 3.0) << h.name;
    EXPECT_NE(log.find(std::string("refused at start: this head (robot id iso_hand, partition gaze.iso_hand, DDS domain ") +
                       std::to_string(kDomain) + ") already has a live " + h.role),
              std::string::npos)
        << log;
    EXPECT_NE(log.find("pid " + started_pid(la_early, h.runner) + " (" + h.runner + ")"), std::string::npos) << log << la_early;
    EXPECT_NE(log.find("Nothing was written"), std::string::npos) << log;
    // It wrote nothing: no writer was made (its service log stops at the refusal).
    EXPECT_EQ(log.find("DDS domain " + std::to_string(kDomain) + ", robot id"), std::string::npos) << log;
  }
  // The hot standby: its own id, a lower strength; not refused, it runs to its end.
  const size_t sb = procs.start("standby", {bin + "gaze_controller", "--no-realtime", "--duration", "4", "--controller-id", "2",
                                            "--ownership-strength", "50"},
                                dir + "/standby.log");
  const int ss = procs.wait(sb, 20s);
  const std::string lsb = testing::ProcessGroup::read_file(dir + "/standby.log");
  EXPECT_EQ(exit_code(ss), 0) << lsb;
  EXPECT_NE(lsb.find("start check: no other live controller"), std::string::npos) << lsb;
  unsetenv("GAZE_ROBOT_ID");
  const int sa = procs.wait(a, 90s);
  expect_undisturbed(dir + "/a", testing::ProcessGroup::read_file(dir + "/a.log"), sa, true);
  EXPECT_TRUE(testing::wait_none_left(kDomain, 3s).empty()) << "processes left";
}

// The last line of defence stays: a second servo gateway that skips the start
// check (--skip-start-check, for this test only) is an intruder at run time:
// the first system's controller sees two joint-state writers, stops the head,
// says so at error level and exits 4, and the first run exits 4 within
// seconds (INTRUSION). (Caught: without the runtime check, the first run
// exits 0 with two servo gateways mixed.)
TEST(Isolation, AWriterThatSkipsTheStartCheckIsStillAnIntrusion) {
  constexpr int kDomain = 107;
  testing::use_loopback_domain(kDomain);
  const std::string dir = testing::test_dir("isolation_skip_check");
  testing::ProcessGroup procs;
  const size_t a = procs.start("launch_a", launch_args(dir + "/a", "iso_skip", kDomain, 19476, 40), dir + "/a.log");
  std::this_thread::sleep_for(5s);
  setenv("GAZE_ROBOT_ID", "iso_skip", 1);
  const auto t_b = std::chrono::steady_clock::now();
  const size_t b = procs.start("servo_b", {std::string(GAZE_BINARY_DIR) + "/bin/servo_gateway", "--no-realtime", "--duration",
                                           "10", "--skip-start-check"},
                               dir + "/servo_b.log");
  unsetenv("GAZE_ROBOT_ID");
  const int sa = procs.wait(a, 60s);
  const double a_end_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_b).count();
  procs.wait(b, 20s);
  const std::string la = testing::ProcessGroup::read_file(dir + "/a.log");
  EXPECT_EQ(exit_code(sa), 4) << la;
  EXPECT_NE(la.find("launch.sh: INTRUSION"), std::string::npos) << la;
  EXPECT_LT(a_end_s, 20.0) << "the first run went on with an intruder";
  const std::string lc = testing::ProcessGroup::read_file(dir + "/a/out/logs/gaze_controller.log");
  EXPECT_NE(lc.find("[error] INTRUSION: a second servo gateway writes gaze/joint_state"), std::string::npos) << lc;
  EXPECT_NE(lc.find("exiting with status 4"), std::string::npos) << lc;
  EXPECT_EQ(testing::ProcessGroup::read_file(dir + "/servo_b.log").find("start check"), std::string::npos)
      << "--skip-start-check did not skip it";
  EXPECT_TRUE(testing::wait_none_left(kDomain, 3s).empty()) << "processes left";
}

}  // namespace
}  // namespace gaze
