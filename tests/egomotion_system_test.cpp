// Egomotion compensation across the services (issue 12, part 2; docs/CORE.md
// "Egomotion compensation", "In the distributed system"): deploy/launch.sh
// --base-motion runs the simulator's moving base (gaze_sim_base) that publishes
// gaze/base_motion under the simulated head, the simulated camera seeing the world-fixed target from
// that base (same time origin: the vision gateway's epoch), and the
// controller service feeding the samples to the core's BaseMotionGate. On DDS
// domain 72, each run bounded in time, every process checked gone.
//
// Catches: a controller that ignores gaze/base_motion (no COMPENSATING, the
// uncompensated error), a base and a camera on different time origins or
// different motions (the compensated error is not lower), a stopped stream
// that is not detected (no STALE in the log) or that makes the head unsafe.
#include "support/launcher.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sqlite3.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

namespace {

using namespace std::chrono_literals;
using gaze::testing::ProcessGroup;
using gaze::testing::launch;
using gaze::testing::LaunchResult;

constexpr int kDomain = 72;

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  if (!f) return nlohmann::json();
  return nlohmann::json::parse(f);
}

/// The recorded controller cycles by status: {status code -> count}.
std::map<int, int> cycles_by_status(const std::string& db_path) {
  std::map<int, int> n;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    return n;
  }
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db, "SELECT status, COUNT(*) FROM cycles GROUP BY status", -1, &st, nullptr) == SQLITE_OK) {
    while (sqlite3_step(st) == SQLITE_ROW) n[sqlite3_column_int(st, 0)] = sqlite3_column_int(st, 1);
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return n;
}

/// The recorded gaze/base_motion: rows, max |yaw| [rad], last trajectory time [s], stamps not increasing.
struct BaseMotionRecord {
  long rows = 0, not_increasing = -1;
  double max_abs_yaw_rad = 0, last_t_s = 0;
};
BaseMotionRecord recorded_base_motion(const std::string& db_path) {
  BaseMotionRecord r;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    return r;
  }
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db, "SELECT COUNT(*), MAX(ABS(yaw_rad)), MAX(trajectory_time_s) FROM base_motion", -1, &st, nullptr) ==
          SQLITE_OK &&
      sqlite3_step(st) == SQLITE_ROW) {
    r.rows = sqlite3_column_int(st, 0);
    r.max_abs_yaw_rad = sqlite3_column_double(st, 1);
    r.last_t_s = sqlite3_column_double(st, 2);
  }
  sqlite3_finalize(st);
  if (sqlite3_prepare_v2(db,
                         "SELECT COUNT(*) FROM base_motion a JOIN base_motion b ON b.rowid = a.rowid + 1 "
                         "WHERE b.stamp_ns <= a.stamp_ns OR b.seq <= a.seq",
                         -1, &st, nullptr) == SQLITE_OK &&
      sqlite3_step(st) == SQLITE_ROW) {
    r.not_increasing = sqlite3_column_int(st, 0);
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return r;
}

std::vector<std::string> args_for(const std::string& out, const std::string& compensation) {
  return {"--trajectory", "static", "--base-motion", "torso-yaw", "--egomotion-compensation", compensation, "--duration", "10",
          "--out", out, "--overwrite", "--domain", std::to_string(kDomain), "--no-realtime", "--prometheus", "off", "--web", "off"};
}

class EgomotionSystem : public ::testing::Test {
 protected:
  void SetUp() override { gaze::testing::use_loopback_domain(kDomain); }
  void TearDown() override {
    EXPECT_TRUE(gaze::testing::wait_none_left(kDomain, 5000ms).empty()) << "the launcher left processes behind";
  }
};

// A static target in the world, the torso yawing +-20 deg at 0.5 Hz under the
// head: with compensation the pointing error against the true target (in B,
// the monitor's gaze/target_truth) is at least 3 times lower than without.
TEST_F(EgomotionSystem, CompensationCutsThePointingErrorOfATorsoYaw) {
  const std::string dir = gaze::testing::test_dir("egomotion_system");
  const LaunchResult on = launch(args_for(dir + "/on", "on"), dir + "/on.log", 150s);
  ASSERT_EQ(on.status, 0) << on.log;
  const LaunchResult off = launch(args_for(dir + "/off", "off"), dir + "/off.log", 150s);
  ASSERT_EQ(off.status, 0) << off.log;
  const nlohmann::json j_on = read_json(dir + "/on/summary.json"), j_off = read_json(dir + "/off/summary.json");
  const nlohmann::json s_on = read_json(dir + "/on/sim_summary.json"), s_off = read_json(dir + "/off/sim_summary.json");
  ASSERT_TRUE(j_on["pointing_error_deg"]["rms"].is_number()) << on.log;
  ASSERT_TRUE(j_off["pointing_error_deg"]["rms"].is_number()) << off.log;
  const double rms_on = j_on["pointing_error_deg"]["rms"], rms_off = j_off["pointing_error_deg"]["rms"];
  std::printf("torso-yaw, static target, 10 s, distributed: %.3f deg rms on, %.3f off (%.1fx; max %.2f / %.2f); "
              "in-process %.3f on, %.3f off\n",
              rms_on, rms_off, rms_off / rms_on, j_on["pointing_error_deg"]["max"].get<double>(),
              j_off["pointing_error_deg"]["max"].get<double>(), s_on["pointing_error_deg"]["rms"].get<double>(),
              s_off["pointing_error_deg"]["rms"].get<double>());
  EXPECT_GE(rms_off, 3.0 * rms_on) << "compensation on " << rms_on << " deg rms, off " << rms_off;
  // The in-process reference ran the same base motion and switch.
  EXPECT_EQ(s_on["base_motion"]["motion"], "torso-yaw");
  EXPECT_EQ(s_on["base_motion"]["compensation"], true);
  EXPECT_EQ(s_off["base_motion"]["compensation"], false);
  // One frame for both summaries (docs/MONITORING.md, "Base motion"): the
  // static target's own motion is judged in W, so no reversal and no stop on
  // either side (judged in B, the yawing base read as 20 reversals and a stop).
  for (const auto& [d, sim] : {std::pair{&j_on, &s_on}, std::pair{&j_off, &s_off}}) {
    EXPECT_EQ((*d)["reversals"], 0) << "distributed";
    EXPECT_EQ((*sim)["reversals"], 0) << "in process";
    EXPECT_EQ((*d)["target_stopped"], false);
    EXPECT_EQ((*sim)["target_stopped"], false);
  }

  // The controller used the stream with compensation on, ignored it with it off.
  const std::string ctl_on = ProcessGroup::read_file(dir + "/on/logs/gaze_controller.log");
  const std::string ctl_off = ProcessGroup::read_file(dir + "/off/logs/gaze_controller.log");
  EXPECT_NE(ctl_on.find("egomotion OFF -> COMPENSATING"), std::string::npos) << ctl_on;
  EXPECT_EQ(ctl_on.find("-> STALE"), std::string::npos) << "the stream went stale in a clean run: " << ctl_on;
  EXPECT_EQ(ctl_off.find("COMPENSATING"), std::string::npos) << ctl_off;
  EXPECT_NE(ctl_off.find("egomotion compensation off"), std::string::npos) << ctl_off;
  const std::string base_on = ProcessGroup::read_file(dir + "/on/logs/gaze_sim_base.log");
  EXPECT_NE(base_on.find("time origin"), std::string::npos) << base_on;
  const std::string servo_on = ProcessGroup::read_file(dir + "/on/logs/servo_gateway.log");
  EXPECT_EQ(servo_on.find("moving base"), std::string::npos) << "the product publishes no simulated base: " << servo_on;
  // The monitor recorded the base's motion (200 Hz for 10 s): the torso-yaw's
  // +-20 deg (TorsoYawParams), in order.
  const BaseMotionRecord bm = recorded_base_motion(dir + "/on/recording.sqlite");
  std::printf("recorded base motion: %ld samples, max |yaw| %.2f deg, last at %.2f s\n", bm.rows, bm.max_abs_yaw_rad * 180 / M_PI,
              bm.last_t_s);
  EXPECT_GE(bm.rows, 1500);
  EXPECT_NEAR(bm.max_abs_yaw_rad * 180.0 / M_PI, 20.0, 0.5);
  EXPECT_EQ(bm.not_increasing, 0);
  for (const nlohmann::json* j : {&j_on, &j_off}) {
    EXPECT_EQ((*j)["joint_limit_violations"], 0);
    EXPECT_EQ((*j)["velocity_limit_violations"], 0);
  }
}

// The base-motion stream stops 5 s into the run (the base keeps moving): the
// controller detects it (STALE, falling back to no compensation), the head
// keeps tracking (no target lost, no stop), no limit is violated, the run
// ends normally.
TEST_F(EgomotionSystem, AStreamThatStopsFallsBackToNoCompensation) {
  const std::string dir = gaze::testing::test_dir("egomotion_system_stop");
  std::vector<std::string> args = args_for(dir + "/run", "on");
  args.insert(args.end(), {"--base-motion-stop-after", "5"});
  const LaunchResult r = launch(args, dir + "/launch.log", 150s);
  ASSERT_EQ(r.status, 0) << r.log;
  const std::string ctl = ProcessGroup::read_file(dir + "/run/logs/gaze_controller.log");
  const std::string base = ProcessGroup::read_file(dir + "/run/logs/gaze_sim_base.log");
  EXPECT_NE(base.find("withheld"), std::string::npos) << base;
  EXPECT_NE(ctl.find("egomotion OFF -> COMPENSATING"), std::string::npos) << ctl;
  EXPECT_NE(ctl.find("egomotion COMPENSATING -> STALE"), std::string::npos) << ctl;
  EXPECT_NE(ctl.find("falling back to no compensation"), std::string::npos) << ctl;
  // The head kept tracking through the fallback: the recorded cycles (the
  // monitor stops 0.25 s after the camera, before the coast time ends) are
  // tracking, none lost the target (status 3).
  const std::map<int, int> by_status = cycles_by_status(dir + "/run/recording.sqlite");
  int total = 0;
  for (const auto& [s, k] : by_status) total += k;
  const int tracking = by_status.count(1) ? by_status.at(1) : 0;
  EXPECT_GT(total, 250) << r.log;
  EXPECT_GE(tracking, 0.9 * total) << "cycles tracking " << tracking << " of " << total;
  EXPECT_EQ(by_status.count(3), 0U) << "the target was lost in the run";
  // The recording shows the stream's end: nothing after 5 s of base time.
  const BaseMotionRecord bm = recorded_base_motion(dir + "/run/recording.sqlite");
  EXPECT_GE(bm.rows, 700);
  EXPECT_LT(bm.last_t_s, 5.0);
  EXPECT_GT(bm.last_t_s, 4.9);
  const nlohmann::json j = read_json(dir + "/run/summary.json");
  ASSERT_TRUE(j["pointing_error_deg"]["rms"].is_number()) << r.log;
  EXPECT_EQ(j["joint_limit_violations"], 0);
  EXPECT_EQ(j["velocity_limit_violations"], 0);
  std::printf("stream stopped after 5 s of 10: %.3f deg rms, max %.2f\n", j["pointing_error_deg"]["rms"].get<double>(),
              j["pointing_error_deg"]["max"].get<double>());
}

}  // namespace
