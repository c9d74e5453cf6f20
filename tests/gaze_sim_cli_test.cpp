// gaze_sim as a user runs it: the summary JSON has the documented keys, the
// CSV has one row per cycle, and bad input ends with a clear message and a
// non-zero exit status.
#include "support/command.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>

namespace {

using Result = gaze::testing::CommandResult;

Result run(const std::string& args) { return gaze::testing::run_command(std::string(GAZE_SIM) + " " + args + " 2>&1"); }

class GazeSimCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("gaze_sim_cli_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

TEST_F(GazeSimCli, HelpListsTheOptions) {
  const Result r = run("--help");
  EXPECT_EQ(r.status, 0);
  for (const char* opt : {"--trajectory", "--variant", "--duration", "--seed", "--config", "--csv", "--summary-json"}) {
    EXPECT_NE(r.output.find(opt), std::string::npos) << opt;
  }
}

TEST_F(GazeSimCli, SummaryJsonHasTheDocumentedKeys) {
  const auto json_path = dir_ / "s.json";
  const auto csv_path = dir_ / "c.csv";
  const Result r = run("--trajectory paper --variant full --duration 6 --seed 3 --csv " + csv_path.string() +
                       " --summary-json " + json_path.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("pointing error"), std::string::npos);
  std::ifstream in(json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["variant"], "full");
  EXPECT_EQ(j["cycles"].get<int>(), 201);  // 6 s / 30 ms + the cycle at t = 0
  EXPECT_DOUBLE_EQ(j["duration_s"].get<double>(), 6.0);
  for (const char* k : {"rms", "p95", "max"}) EXPECT_TRUE(j["pointing_error_deg"][k].is_number()) << k;
  for (const char* axis : {"pan", "tilt"}) {
    EXPECT_TRUE(j["task_error_deg"][axis]["rms"].is_number());
    EXPECT_TRUE(j["task_error_deg"][axis]["max"].is_number());
  }
  EXPECT_EQ(j["joint_range_used"].size(), 6u);
  EXPECT_EQ(j["joint_limit_violations"].get<int>(), 0);
  EXPECT_EQ(j["velocity_limit_violations"].get<int>(), 0);
  EXPECT_TRUE(j["posture_cost_final"].is_number());
  std::ifstream csv(csv_path);
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, 202);  // header + one row per cycle
}

// --model 7dof: the two-eye head; both eyes' errors and the vergence error
// appear in JSON, text and CSV; the 6-joint summary has none of them.
TEST_F(GazeSimCli, SevenDofModelReportsBothEyesAndTheVergence) {
  const auto json_path = dir_ / "s7.json";
  const auto csv_path = dir_ / "c7.csv";
  const Result r = run("--model 7dof --trajectory depth --duration 6 --csv " + csv_path.string() + " --summary-json " +
                       json_path.string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* t : {"left eye error", "right eye error", "vergence"}) EXPECT_NE(r.output.find(t), std::string::npos) << t;
  std::ifstream in(json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* key : {"pointing_error_deg", "left_eye_error_deg", "right_eye_error_deg", "vergence_error_deg"}) {
    for (const char* k : {"rms", "p95", "max"}) EXPECT_TRUE(j[key][k].is_number()) << key << "." << k;
  }
  EXPECT_DOUBLE_EQ(j["pointing_error_deg"]["rms"].get<double>(), j["left_eye_error_deg"]["rms"].get<double>());
  EXPECT_EQ(j["joint_range_used"].size(), 7u);
  EXPECT_EQ(j["joint_limit_violations"].get<int>(), 0);
  std::ifstream csv(csv_path);
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find("pointing_error_deg,left_eye_error_deg,right_eye_error_deg,vergence_error_deg,q1"), std::string::npos);
  EXPECT_NE(header.find(",q7,"), std::string::npos);

  const auto json6 = dir_ / "s6.json";
  ASSERT_EQ(run("--model 6dof --trajectory depth --duration 2 --quiet --summary-json " + json6.string()).status, 0);
  std::ifstream in6(json6);
  const nlohmann::json j6 = nlohmann::json::parse(in6);
  EXPECT_FALSE(j6.contains("left_eye_error_deg"));
  EXPECT_EQ(j6["joint_range_used"].size(), 6u);
  // An unknown model is refused by the option check.
  EXPECT_NE(run("--model 8dof --duration 1").status, 0);
}

TEST_F(GazeSimCli, CsvTrajectoryIsFollowed) {
  const auto traj = dir_ / "t.csv";
  std::ofstream(traj) << "t,x,y,z\n0,1.1,0.0,0.15\n1,1.1,0.2,0.15\n2,1.1,0.2,0.3\n";
  const auto json_path = dir_ / "s.json";
  const Result r = run("--trajectory " + traj.string() + " --duration 6 --summary-json " + json_path.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_LT(j["pointing_error_deg"]["rms"].get<double>(), 3.0);
}

TEST_F(GazeSimCli, MalformedCsvIsRejectedWithItsLineNumber) {
  const auto traj = dir_ / "bad.csv";
  std::ofstream(traj) << "t,x,y,z\n0,1.1,0.0,0.15\n0.5,1.1,abc,0.15\n";
  const Result r = run("--trajectory " + traj.string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("bad.csv:3"), std::string::npos) << r.output;
}

// The rule of the vision UDP path (gaze::check_target_position) holds for files too.
TEST_F(GazeSimCli, CsvBehindTheHeadOrInMillimetresIsRejected) {
  const auto behind = dir_ / "behind.csv";
  std::ofstream(behind) << "t,x,y,z\n0,1.1,0.0,0.15\n1,-1.1,0.0,0.15\n";
  Result r = run("--trajectory " + behind.string());
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("behind.csv:3: target position expected x > 0 m (in front of the head)"), std::string::npos)
      << r.output;
  const auto mm = dir_ / "mm.csv";
  std::ofstream(mm) << "t,x,y,z\n0,1100,0,150\n1,1100,200,150\n";
  r = run("--trajectory " + mm.string());
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("mm.csv:2: target position expected |p| <= 5 m"), std::string::npos) << r.output;
  r = run("--trajectory point:-1,0,0");
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("expected x > 0 m"), std::string::npos) << r.output;
}

TEST_F(GazeSimCli, UnknownTrajectoryNameListsTheNamedOnes) {
  const Result r = run("--trajectory papr");
  EXPECT_NE(r.status, 0) << r.output;
  for (const char* name : {"'papr'", "paper", "static", "step", "figure8", "point:X,Y,Z", "CSV"}) {
    EXPECT_NE(r.output.find(name), std::string::npos) << name << " in: " << r.output;
  }
}

TEST_F(GazeSimCli, VersionIsTheProjectVersion) {
  const Result r = run("--version");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("gaze_sim (gaze_control) " GAZE_VERSION), std::string::npos) << r.output;
}

TEST_F(GazeSimCli, BadArgumentsAndConfigFail) {
  EXPECT_NE(run("--variant turbo").status, 0);
  EXPECT_NE(run("--duration -1").status, 0);
  const Result r = run("--config /nonexistent.yaml");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("/nonexistent.yaml"), std::string::npos);
}

}  // namespace

namespace {

// gaze_sim --base-motion: the options are documented, a CSV of base poses
// runs and the summary says what the base did; a bad file or name stops with
// the file, line and column. Catches options that are missing from --help,
// a summary without the base_motion key, or a bad CSV that runs anyway.
TEST_F(GazeSimCli, BaseMotionOptionsAndSummary) {
  const Result help = run("--help");
  for (const char* opt : {"--base-motion", "--egomotion-compensation", "--imu-delay", "--imu-gyro-noise",
                          "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad", "torso-yaw", "walk"}) {
    EXPECT_NE(help.output.find(opt), std::string::npos) << opt;
  }
  const auto csv = dir_ / "base.csv";
  std::ofstream(csv) << "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n0,0,0,0,0,0,0\n2,0,0,0.02,0,0,0.2\n4,0,0,0,0,0,0\n";
  const auto json_path = dir_ / "b.json";
  const Result r = run("--trajectory static --duration 4 --base-motion " + csv.string() + " --summary-json " + json_path.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("egomotion compensation on"), std::string::npos) << r.output;
  std::ifstream in(json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["base_motion"]["motion"], "csv:" + csv.string());
  EXPECT_EQ(j["base_motion"]["compensation"], true);
  EXPECT_GT(j["base_motion"]["samples"]["accepted"].get<int>(), 700);
  EXPECT_DOUBLE_EQ(j["base_motion"]["imu"]["delay_s"].get<double>(), 0.005);
  const Result off = run("--trajectory static --duration 2 --base-motion walk --egomotion-compensation off --quiet --summary-json " +
                         json_path.string());
  ASSERT_EQ(off.status, 0) << off.output;
  std::ifstream in2(json_path);
  EXPECT_EQ(nlohmann::json::parse(in2)["base_motion"]["compensation"], false);
  // Without --base-motion there is no base_motion key.
  const Result plain = run("--trajectory static --duration 1 --quiet --summary-json " + json_path.string());
  ASSERT_EQ(plain.status, 0);
  std::ifstream in3(json_path);
  EXPECT_FALSE(nlohmann::json::parse(in3).contains("base_motion"));

  std::ofstream(dir_ / "bad.csv") << "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n0,0,0,0,0,0,0\n1,0,0,0,0,x,0\n";
  const Result bad = run("--trajectory static --duration 1 --base-motion " + (dir_ / "bad.csv").string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.output.find("bad.csv:3: 'x' is not a number (column pitch_rad)"), std::string::npos) << bad.output;
  const Result name = run("--trajectory static --duration 1 --base-motion spin");
  EXPECT_EQ(name.status, 1);
  EXPECT_NE(name.output.find("expected torso-yaw | walk | FILE.csv"), std::string::npos) << name.output;
}

}  // namespace
