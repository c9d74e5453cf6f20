// The whole distributed system on localhost: vision_gateway (simulated
// camera), gaze_controller, servo_gateway (simulated head) and gaze_monitor,
// as separate processes on the loopback Cyclone configuration, on the
// paper's trajectory. Judged from the monitor's recording against the
// in-process simulator on the same trajectory and seed. And the launcher
// (deploy/launch.sh): a run, Ctrl-C, and a service that dies.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "support/process.hpp"
#include "support/stall_probe.hpp"

#include <dirent.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <pthread.h>
#include <thread>
#include <filesystem>
#include <fstream>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

std::string bin(const std::string& exe) { return std::string(GAZE_BIN_DIR) + "/" + exe; }

class Db {
 public:
  explicit Db(const std::string& path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) db_ = nullptr;
  }
  ~Db() { sqlite3_close(db_); }
  bool ok() const { return db_ != nullptr; }
  /// Every row of a query, each column as a double (NULL -> NaN).
  std::vector<std::vector<double>> rows(const std::string& sql) const {
    std::vector<std::vector<double>> out;
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
      ADD_FAILURE() << "SQL error: " << sqlite3_errmsg(db_) << " in " << sql;
      return out;
    }
    while (sqlite3_step(st) == SQLITE_ROW) {
      std::vector<double> r;
      for (int i = 0; i < sqlite3_column_count(st); ++i) {
        r.push_back(sqlite3_column_type(st, i) == SQLITE_NULL ? std::nan("") : sqlite3_column_double(st, i));
      }
      out.push_back(std::move(r));
    }
    sqlite3_finalize(st);
    return out;
  }
  double scalar(const std::string& sql) const {
    const auto r = rows(sql);
    return r.empty() || r[0].empty() ? std::nan("") : r[0][0];
  }

 private:
  sqlite3* db_ = nullptr;
};

/// Deadline misses a reader would rightly report for these publication
/// instants: floor(gap / deadline) for each gap longer than the deadline.
long real_misses(const std::vector<std::vector<double>>& stamps_ns, double deadline_s) {
  long n = 0;
  for (size_t i = 1; i < stamps_ns.size(); ++i) {
    const double gap_s = (stamps_ns[i][0] - stamps_ns[i - 1][0]) * 1e-9;
    if (gap_s > deadline_s) n += static_cast<long>(std::floor(gap_s / deadline_s));
  }
  return n;
}

/// The counter of a service's endpoint in its last health snapshot taken before t_ns.
double health_counter(const Db& db, const std::string& service, const std::string& topic, const std::string& counter,
                      double before_ns) {
  const double v = db.scalar("SELECT " + counter + " FROM health WHERE service = '" + service + "' AND topic = '" + topic +
                             "' AND stamp_ns <= " + std::to_string(static_cast<long long>(before_ns)) +
                             " ORDER BY stamp_ns DESC LIMIT 1");
  return std::isnan(v) ? 0.0 : v;
}

TEST(System, PaperTrajectoryEndToEndMatchesTheInProcessSimulator) {
  testing::use_loopback_domain(61);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  // The reference: the in-process simulator, same configuration, trajectory and seed.
  GazeControllerParams params = cfg.controller;
  apply_variant(Variant::kFull, params);
  const auto trajectory = make_trajectory("paper", cfg);
  ClosedLoopSim sim(*cfg.head, params, cfg.sim_head, cfg.camera, *trajectory, cfg.sim);
  const SimSummary ref = sim.run("full");
  const double duration_s = ref.duration_s + 0.5;

  const std::string dir = testing::test_dir("system_paper");
  const double T = cfg.control_period_s;
  const double m = cfg.services.dds.deadline_margin;
  testing::StallProbe probe((m - 1.0) * T);
  testing::ProcessGroup procs;
  const size_t servo = procs.start("servo_gateway", {bin("servo_gateway")}, dir + "/servo_gateway.log");
  const size_t ctl = procs.start("gaze_controller", {bin("gaze_controller")}, dir + "/gaze_controller.log");
  const size_t mon = procs.start(
      "gaze_monitor", {bin("gaze_monitor"), "--out", dir, "--prometheus", "", "--trajectory", "paper", "--quiet"},
      dir + "/gaze_monitor.log");
  const size_t vis = procs.start("vision_gateway",
                                 {bin("vision_gateway"), "--source", "sim", "--trajectory", "paper", "--min-readers", "2",
                                  "--duration", std::to_string(duration_s)},
                                 dir + "/vision_gateway.log");
  const int vs = procs.wait(vis, std::chrono::milliseconds(static_cast<long>((duration_s + 40.0) * 1000)));
  ASSERT_TRUE(vs != -1 && WIFEXITED(vs) && WEXITSTATUS(vs) == 0) << testing::ProcessGroup::read_file(dir + "/vision_gateway.log");
  ASSERT_TRUE(procs.alive(ctl)) << testing::ProcessGroup::read_file(dir + "/gaze_controller.log");
  ASSERT_TRUE(procs.alive(servo)) << testing::ProcessGroup::read_file(dir + "/servo_gateway.log");
  std::this_thread::sleep_for(300ms);
  const int cs = procs.stop(ctl, 5s);
  const int ss = procs.stop(servo, 5s);
  std::this_thread::sleep_for(300ms);
  const int ms = procs.stop(mon, 60s);
  probe.stop();
  // A machine that stalls longer than the deadline margin (15 ms) cannot keep
  // the timing: then the timing-dependent figures are judged with the
  // tolerances below, and every DDS event must be explained by a stall.
  const bool quiet = probe.stalls() == 0;
  // On a stalling machine each stall (up to 160 ms) leaves the head on a
  // stale command while the target moves on: that adds an absolute error,
  // measured 0.2-0.45 deg rms and up to 1.1 deg p95 over runs with 40-50
  // stalls, whatever the controller's gains.
  const double track_tol = quiet ? 0.10 : 0.25, cycle_tol = quiet ? 0.01 : 0.05;
  const double track_abs_deg = quiet ? 0.0 : 0.5;
  std::printf("machine: %ld scheduling stalls longer than %.0f ms (max %.1f ms) during the run%s\n", probe.stalls(),
              (m - 1.0) * T * 1e3, probe.max_ms(),
              quiet ? "" : ": NOT a real-time-capable moment; tracking within 25 % + 0.5 deg, cycles within 5 %");
  EXPECT_TRUE(WIFEXITED(cs) && WEXITSTATUS(cs) == 0) << "gaze_controller exit status " << cs;
  EXPECT_TRUE(WIFEXITED(ss) && WEXITSTATUS(ss) == 0) << "servo_gateway exit status " << ss;
  ASSERT_TRUE(WIFEXITED(ms) && WEXITSTATUS(ms) == 0) << testing::ProcessGroup::read_file(dir + "/gaze_monitor.log");

  std::ifstream sf(dir + "/summary.json");
  ASSERT_TRUE(sf.good()) << "no summary.json";
  const json d = json::parse(sf);
  Db db(dir + "/recording.sqlite");
  ASSERT_TRUE(db.ok());

  // Tracking: within 10 % of the in-process simulator (on a quiet machine).
  const double rms = d["pointing_error_deg"]["rms"], p95 = d["pointing_error_deg"]["p95"];
  std::printf("pointing error rms %.3f (in-process %.3f), p95 %.3f (%.3f), max %.3f (%.3f), at reversals %.3f (%.3f) deg\n",
              rms, ref.pointing_error_deg.rms, p95, ref.pointing_error_deg.p95, d["pointing_error_deg"]["max"].get<double>(),
              ref.pointing_error_deg.max, d["reversal_error_deg"].get<double>(), ref.reversal_error_deg);
  EXPECT_LE(std::abs(rms - ref.pointing_error_deg.rms), track_tol * ref.pointing_error_deg.rms + track_abs_deg);
  EXPECT_LE(std::abs(p95 - ref.pointing_error_deg.p95), track_tol * ref.pointing_error_deg.p95 + track_abs_deg);
  EXPECT_EQ(d["joint_limit_violations"].get<long>(), 0);
  EXPECT_EQ(d["velocity_limit_violations"].get<long>(), 0);

  // Cycles: one every 30 ms over the run, within 1 %.
  const auto c = db.rows("SELECT COUNT(*), MIN(cycle_time_ns), MAX(cycle_time_ns) FROM cycles WHERE owner = 1");
  ASSERT_FALSE(c.empty());
  const double n_cycles = c[0][0], span_s = (c[0][2] - c[0][1]) * 1e-9;
  const double expected_cycles = span_s / T + 1.0;
  std::printf("cycles %.0f over %.3f s: expected %.1f at %.0f ms\n", n_cycles, span_s, expected_cycles, T * 1e3);
  EXPECT_NEAR(n_cycles, expected_cycles, cycle_tol * expected_cycles);
  const double traj_cycles = db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND trajectory_time_s IS NOT NULL");
  EXPECT_NEAR(traj_cycles, duration_s / T, cycle_tol * duration_s / T) << "cycles while the target moved";

  // Every cycle's latency chain complete (the very last ones may be cut by the shutdown).
  const double last_ns = c[0][2];
  const std::string before_end = " AND cycle_time_ns < " + std::to_string(static_cast<long long>(last_ns - 0.2e9));
  const double incomplete = db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND chain_complete = 0" + before_end);
  // A command can only miss the servos when a process stalled (keep-last-1
  // replaced it, or its lifespan ran out): none on a quiet machine.
  if (quiet) {
    EXPECT_EQ(incomplete, 0.0);
  } else {
    EXPECT_LE(incomplete, 0.05 * n_cycles);
  }
  EXPECT_EQ(db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND observation_is_new = 1 AND NOT ("
                      "observation_capture_time_ns > 0 AND observation_capture_time_ns <= observation_publish_time_ns AND "
                      "observation_publish_time_ns <= observation_receive_time_ns AND "
                      "observation_receive_time_ns <= command_publish_time_ns AND "
                      "command_publish_time_ns <= servo_receive_time_ns AND servo_receive_time_ns <= servo_apply_time_ns)" +
                      before_end),
            0.0)
      << "capture <= gateway publish <= controller receive <= command publish <= servo receive <= servo apply";
  EXPECT_GT(db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND observation_is_new = 1"), 0.5 * n_cycles);

  // Deadlines and liveliness: no false alarm. A reader rightly reports a
  // miss when its writer did not publish in time, or when the reader itself
  // was not running (a stall of its process): every miss must be one of
  // those, counted from the recorded publication stamps of both sides. On a
  // quiet machine there are none, and none may be reported.
  const auto cmd_stamps = db.rows("SELECT command_publish_time_ns FROM cycles WHERE owner = 1 ORDER BY cycle");
  const auto js_stamps = db.rows("SELECT stamp_ns FROM joint_states ORDER BY seq");
  const auto obs_stamps = db.rows("SELECT publish_time_ns FROM observations ORDER BY seq");
  const auto wake_stamps = db.rows("SELECT wake_time_ns FROM cycles WHERE owner = 1 ORDER BY cycle");
  const double dl_ctl = m * T, dl_obs = m * cfg.camera.period_s, lease = cfg.services.dds.liveliness_lease_s;
  // servo_gateway reads commands (its own activity: its joint-state stamps);
  // gaze_controller reads joint state and observations (its own: its wake-ups).
  const long cmd_expl = real_misses(cmd_stamps, dl_ctl) + real_misses(js_stamps, dl_ctl);
  const long js_expl = real_misses(js_stamps, dl_ctl) + real_misses(wake_stamps, dl_ctl);
  const long obs_expl = real_misses(obs_stamps, dl_obs) + real_misses(wake_stamps, dl_obs);
  const long cmd_lease_expl = real_misses(cmd_stamps, lease) + real_misses(js_stamps, lease);
  const long js_lease_expl = real_misses(js_stamps, lease) + real_misses(wake_stamps, lease);
  const double end_ns = cmd_stamps.back()[0];
  const double cmd_missed = health_counter(db, "servo_gateway", "gaze/joint_command", "deadline_missed", end_ns);
  const double js_missed = health_counter(db, "gaze_controller", "gaze/joint_state", "deadline_missed", end_ns);
  const double obs_missed = health_counter(db, "gaze_controller", "gaze/target_observation", "deadline_missed", end_ns);
  const double cmd_lost = health_counter(db, "servo_gateway", "gaze/joint_command", "liveliness_lost", end_ns);
  const double js_lost = health_counter(db, "gaze_controller", "gaze/joint_state", "liveliness_lost", end_ns);
  std::printf("deadline misses reported / explained by a gap or a stall: command %.0f / %ld, joint state %.0f / %ld, "
              "observation %.0f / %ld; liveliness lost: command %.0f / %ld, joint state %.0f / %ld\n",
              cmd_missed, cmd_expl, js_missed, js_expl, obs_missed, obs_expl, cmd_lost, cmd_lease_expl, js_lost,
              js_lease_expl);
  // On a stalling machine the count is approximate (a stall of a reader's DDS
  // threads alone leaves no stamp in the recording): 50 % + 5 of slack then.
  auto slack = [quiet](long n) { return quiet ? 0.0 : 0.5 * static_cast<double>(n) + 5.0; };
  EXPECT_LE(cmd_missed, static_cast<double>(cmd_expl) + slack(cmd_expl));
  EXPECT_LE(js_missed, static_cast<double>(js_expl) + slack(js_expl));
  EXPECT_LE(obs_missed, static_cast<double>(obs_expl) + slack(obs_expl));
  EXPECT_LE(cmd_lost, static_cast<double>(cmd_lease_expl) + slack(cmd_lease_expl));
  EXPECT_LE(js_lost, static_cast<double>(js_lease_expl) + slack(js_lease_expl));
  EXPECT_EQ(db.scalar("SELECT COALESCE(SUM(incompatible_qos), 0) FROM health"), 0.0);

  // The plots.
  for (const char* png : {"pointing_error.png", "joints.png", "latency.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + png)) << png;
  }
}

/// PIDs of processes whose environment has GAZE_DDS_DOMAIN=<domain>.
std::vector<int> processes_in_domain(int domain) {
  std::vector<int> out;
  const std::string needle = "GAZE_DDS_DOMAIN=" + std::to_string(domain);
  DIR* d = opendir("/proc");
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    const int pid = std::atoi(e->d_name);
    if (pid <= 0 || pid == getpid()) continue;
    std::ifstream env("/proc/" + std::string(e->d_name) + "/environ", std::ios::binary);
    std::string s((std::istreambuf_iterator<char>(env)), std::istreambuf_iterator<char>());
    for (size_t pos = 0; (pos = s.find(needle, pos)) != std::string::npos; pos += needle.size()) {
      const bool starts = pos == 0 || s[pos - 1] == '\0';
      const size_t end = pos + needle.size();
      if (starts && (end == s.size() || s[end] == '\0')) {
        out.push_back(pid);
        break;
      }
    }
  }
  closedir(d);
  return out;
}

std::vector<int> wait_none_left(int domain, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  std::vector<int> left = processes_in_domain(domain);
  while (!left.empty() && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(100ms);
    left = processes_in_domain(domain);
  }
  return left;
}

std::string launcher() { return testing::source_dir() + "/deploy/launch.sh"; }

TEST(System, LauncherRunsTheSystemAndStopsEverything) {
  testing::use_loopback_domain(62);
  const std::string dir = testing::test_dir("launcher_run");
  testing::ProcessGroup procs;
  const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", "6", "--trajectory", "static",
                                             "--out", dir + "/out", "--domain", "62", "--no-realtime"},
                               dir + "/launch.log");
  const int st = procs.wait(l, 90s);
  const std::string log = testing::ProcessGroup::read_file(dir + "/launch.log");
  ASSERT_TRUE(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0) << log;
  EXPECT_NE(log.find("cycles"), std::string::npos) << "live status printed";
  EXPECT_NE(log.find("pointing error rms"), std::string::npos) << "summary printed";
  for (const char* f : {"summary.json", "sim_summary.json", "recording.sqlite", "pointing_error.png", "observations.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/out/" + f)) << f;
  }
  EXPECT_TRUE(wait_none_left(62, 3s).empty()) << "the launcher left processes behind";
}

TEST(System, LauncherStopsEverythingOnCtrlCAndWhenAServiceDies) {
  testing::use_loopback_domain(63);
  const std::string dir = testing::test_dir("launcher_faults");
  {
    testing::ProcessGroup procs;
    const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", "60", "--trajectory", "static",
                                               "--out", dir + "/int", "--domain", "63", "--no-realtime"},
                                 dir + "/int.log");
    std::this_thread::sleep_for(5s);
    procs.signal(l, SIGINT);
    const int st = procs.wait(l, 40s);
    ASSERT_NE(st, -1) << "the launcher did not stop on SIGINT";
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 130);
    EXPECT_TRUE(wait_none_left(63, 3s).empty()) << "processes left after SIGINT";
    EXPECT_TRUE(std::filesystem::exists(dir + "/int/summary.json")) << "the monitor wrote its summary";
  }
  {
    testing::ProcessGroup procs;
    const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", "60", "--trajectory", "static",
                                               "--out", dir + "/die", "--domain", "63", "--no-realtime"},
                                 dir + "/die.log");
    std::this_thread::sleep_for(5s);
    std::vector<int> pids = processes_in_domain(63);
    int servo_pid = 0;
    for (int pid : pids) {
      std::ifstream cmd("/proc/" + std::to_string(pid) + "/cmdline");
      std::string s((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
      if (s.find("servo_gateway") != std::string::npos && s.find("launch.sh") == std::string::npos) servo_pid = pid;
    }
    ASSERT_GT(servo_pid, 0) << "servo_gateway not found";
    ::kill(servo_pid, SIGKILL);
    const int st = procs.wait(l, 40s);
    ASSERT_NE(st, -1) << "the launcher did not stop after a service died";
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 1);
    const std::string log = testing::ProcessGroup::read_file(dir + "/die.log");
    EXPECT_NE(log.find("servo_gateway"), std::string::npos);
    EXPECT_NE(log.find("died"), std::string::npos) << log;
    EXPECT_TRUE(wait_none_left(63, 3s).empty()) << "processes left after a service died";
  }
}

// With a hot standby the launcher keeps the system running when the primary
// controller dies: the standby's commands are applied to the end, the
// launcher says so and exits 3 (degraded), and nothing is left running.
// (Caught when the launcher stops everything on the primary's death: exit 1,
// and no standby command applied after the kill.)
TEST(System, LauncherKeepsTheStandbyGoingWhenThePrimaryDies) {
  testing::use_loopback_domain(63);
  const std::string dir = testing::test_dir("launcher_standby");
  testing::ProcessGroup procs;
  const double duration_s = 10.0;
  const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", std::to_string(duration_s), "--trajectory",
                                             "figure8", "--out", dir + "/run", "--domain", "63", "--no-realtime", "--standby"},
                               dir + "/launch.log");
  std::this_thread::sleep_for(5s);
  int primary = 0;
  for (int pid : processes_in_domain(63)) {
    std::ifstream cmd("/proc/" + std::to_string(pid) + "/cmdline");
    std::string c((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
    std::replace(c.begin(), c.end(), '\0', ' ');
    if (c.find("gaze_controller") != std::string::npos && c.find("--controller-id 2") == std::string::npos &&
        c.find("launch.sh") == std::string::npos) {
      primary = pid;
    }
  }
  ASSERT_GT(primary, 0) << "the primary controller was not found";
  const int64_t t_kill = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             std::chrono::system_clock::now().time_since_epoch()).count();  // the services' realtime stamps
  ::kill(primary, SIGKILL);
  const int st = procs.wait(l, 60s);
  ASSERT_NE(st, -1) << "the launcher did not finish";
  const std::string log = testing::ProcessGroup::read_file(dir + "/launch.log");
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 3) << "exit status " << st << "\n" << log;
  EXPECT_NE(log.find("the other controller keeps the head going"), std::string::npos) << log;
  EXPECT_TRUE(wait_none_left(63, 3s).empty()) << "processes left";
  Db db(dir + "/run/recording.sqlite");
  ASSERT_TRUE(db.ok());
  const auto r = db.rows("SELECT COUNT(*), MAX(apply_time_ns) FROM servo_applies WHERE controller_id = 2 AND result IN (0, 1) "
                         "AND apply_time_ns > " + std::to_string(t_kill));
  ASSERT_FALSE(r.empty());
  const double T = load_config(testing::source_dir() + "/config/gaze.yaml").control_period_s;
  const double after_s = (r[0][1] - static_cast<double>(t_kill)) * 1e-9;
  std::printf("standby commands applied after the kill: %.0f over %.2f s\n", r[0][0], after_s);
  EXPECT_GT(after_s, 3.0) << "the standby ran on to the end";
  EXPECT_GE(r[0][0], 0.9 * after_s / T) << "the standby's commands were applied every cycle";
}

}  // namespace
}  // namespace gaze
