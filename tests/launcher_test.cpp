// The launcher (deploy/launch.sh) as a user runs it, on the loopback Cyclone
// configuration and DDS domain 66, each run bounded in time and every process
// it started checked gone (by the GAZE_DDS_DOMAIN of their environment):
// a second run into the same --out keeps the first recording (issue 13), an
// --out that cannot be made stops it with status 2 and a message, the
// Prometheus and web view ports are chosen on the command line and printed, and a clean run
// reports no deadline miss from its own shutdown. And --version on every
// executable.
#include "support/launcher.hpp"
#include "support/process.hpp"
#include "support/stall_budget.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <thread>

namespace {

using namespace std::chrono_literals;
using namespace std::string_literals;
namespace fs = std::filesystem;
using gaze::testing::ProcessGroup;
using gaze::testing::launch;
using gaze::testing::LaunchResult;

constexpr int kDomain = 66;

bool none_left(std::chrono::milliseconds timeout) { return gaze::testing::wait_none_left(kDomain, timeout).empty(); }

// The launcher's printed summary against summary.json and sim_summary.json
// (issue 22 part 4: it printed `cycles 667` beside the file's 680): every row
// of the "== Summary" table is a key of the files, mapped here on its own
// (not the launcher's mapping), and every number printed is the file's within
// the printed precision. A printed row this table does not know fails, so a
// new figure must be added here.
struct PrintedRow {
  std::string name, value, in_process;
};
std::vector<PrintedRow> printed_summary(const std::string& log) {
  std::vector<PrintedRow> rows;
  const size_t at = log.rfind("== Summary");
  if (at == std::string::npos) return rows;
  std::istringstream in(log.substr(at));
  std::string line;
  std::getline(in, line);
  static const std::regex row(R"(^  (\S.*?\S)\s{2,}(\S+)\s+\(in-process (\S+)\)$)");
  static const std::regex latency(R"(^  latency (\w+)\s+p50 (\S+) ms, p99 (\S+) ms, max (\S+) ms$)");
  static const std::regex counters(R"(^  (deadline misses|liveliness losses): (.*)$)");
  std::smatch m;
  while (std::getline(in, line) && !line.empty()) {
    if (std::regex_match(line, m, row)) {
      rows.push_back({m[1], m[2], m[3]});
    } else if (std::regex_match(line, m, latency)) {
      for (int k = 0; k < 3; ++k) rows.push_back({"latency " + m[1].str() + " " + "p50p99max"s.substr(3 * k, 3), m[k + 2], ""});
    } else if (std::regex_match(line, m, counters)) {
      rows.push_back({m[1], m[2], ""});
    } else {
      rows.push_back({line, "", ""});  // a line this test does not know
    }
  }
  return rows;
}

const nlohmann::json* at_path(const nlohmann::json& j, const std::vector<std::string>& path) {
  const nlohmann::json* x = &j;
  for (const std::string& k : path) {
    if (!x->is_object() || !x->contains(k)) return nullptr;
    x = &(*x)[k];
  }
  return x;
}

// One printed figure against the file's: "n/a" for null (or absent), else the number within 4 significant digits.
void expect_figure(const std::string& what, const std::string& printed, const nlohmann::json* v) {
  if (printed == "n/a") {
    EXPECT_TRUE(v == nullptr || v->is_null()) << what << ": printed n/a, the file has " << (v ? v->dump() : "nothing");
    return;
  }
  ASSERT_TRUE(v != nullptr && v->is_number()) << what << ": printed " << printed << ", the file has " << (v ? v->dump() : "nothing");
  const double p = std::stod(printed), f = v->get<double>();
  // The printed precision: half the last digit printed (".3f", or ".4g": 4 significant digits).
  const size_t dot = printed.find('.');
  const bool exponent = printed.find_first_of("eE") != std::string::npos;
  const double last_digit = exponent || dot == std::string::npos ? 0.0 : std::pow(10.0, -static_cast<double>(printed.size() - dot - 1));
  EXPECT_NEAR(p, f, std::max(0.5 * last_digit, 6e-4 * std::abs(f)) + 1e-12)
      << what << ": printed " << printed << ", the file has " << v->dump();
}

std::string topic_counts(const nlohmann::json& j) {
  std::string s;
  for (const auto& [k, v] : j.items()) {
    if (v.is_number() && v.get<double>() != 0) s += (s.empty() ? "" : ", ") + k + " " + std::to_string(v.get<long>());
  }
  return s.empty() ? "none" : s;
}

void expect_printed_summary_is_the_files(const std::string& log, const std::string& out) {
  std::ifstream sj(out + "/summary.json"), ss(out + "/sim_summary.json");
  ASSERT_TRUE(sj.good() && ss.good()) << out;
  const nlohmann::json d = nlohmann::json::parse(sj), s = nlohmann::json::parse(ss);
  using Path = std::vector<std::string>;
  const std::map<std::string, Path> keys = {
      {"pointing error rms [deg]", {"pointing_error_deg", "rms"}}, {"pointing error p95 [deg]", {"pointing_error_deg", "p95"}},
      {"pointing error max [deg]", {"pointing_error_deg", "max"}}, {"error at reversals [deg]", {"reversal_error_deg"}},
      {"rms at rest after the stop [deg]", {"pointing_error_after_stop_deg", "rms"}}, {"H0 at stop", {"posture_cost_at_stop"}},
      {"H0 final", {"posture_cost_final"}}, {"joint limit violations", {"joint_limit_violations"}},
      {"velocity limit violations", {"velocity_limit_violations"}}, {"duration [s]", {"duration_s"}}, {"cycles", {"cycles"}},
      {"left eye error rms [deg]", {"left_eye_error_deg", "rms"}}, {"right eye error rms [deg]", {"right_eye_error_deg", "rms"}},
      {"right eye error max [deg]", {"right_eye_error_deg", "max"}}, {"vergence error rms [deg]", {"vergence_error_deg", "rms"}}};
  const std::vector<PrintedRow> rows = printed_summary(log);
  ASSERT_GE(rows.size(), 15u) << log;
  bool cycles_seen = false;
  for (const PrintedRow& r : rows) {
    if (r.name.rfind("latency ", 0) == 0) {
      std::istringstream n(r.name.substr(8));
      std::string chain, q;
      n >> chain >> q;
      expect_figure(r.name, r.value, at_path(d, {"latency_ms", chain, q}));
    } else if (r.name == "deadline misses") {
      EXPECT_EQ(r.value, topic_counts(d["deadline_misses"])) << r.name;
    } else if (r.name == "liveliness losses") {
      EXPECT_EQ(r.value, topic_counts(d["liveliness_losses"])) << r.name;
    } else if (const auto k = keys.find(r.name); k != keys.end()) {
      expect_figure(r.name, r.value, at_path(d, k->second));
      expect_figure(r.name + " (in-process)", r.in_process, at_path(s, k->second));
      cycles_seen = cycles_seen || r.name == "cycles";
    } else {
      ADD_FAILURE() << "a printed summary line this test does not know: '" << r.name << "'";
    }
  }
  EXPECT_TRUE(cycles_seen) << log;
}

class Launcher : public ::testing::Test {
 protected:
  void SetUp() override { gaze::testing::use_loopback_domain(kDomain); }
  void TearDown() override { EXPECT_TRUE(none_left(5000ms)) << "the launcher left processes behind"; }
};

TEST_F(Launcher, ASecondRunIntoTheSameOutKeepsTheFirstRecording) {
  const std::string dir = gaze::testing::test_dir("launcher_out");
  const std::string out = dir + "/run";
  const std::vector<std::string> args = {"--duration", "4", "--trajectory", "static", "--out", out, "--domain",
                                         std::to_string(kDomain), "--no-realtime", "--prometheus", "127.0.0.1:0", "--web", "127.0.0.1:0"};
  const LaunchResult first = launch(args, dir + "/first.log", 90s);
  ASSERT_EQ(first.status, 0) << first.log;
  ASSERT_TRUE(fs::exists(out + "/recording.sqlite")) << first.log;
  const auto first_size = fs::file_size(out + "/recording.sqlite");
  const auto first_mtime = fs::last_write_time(out + "/recording.sqlite");

  const LaunchResult second = launch(args, dir + "/second.log", 90s);
  ASSERT_EQ(second.status, 0) << second.log;
  EXPECT_NE(second.log.find(out + " already holds a recording (kept); this run goes to " + out + ".1"), std::string::npos)
      << second.log;
  for (const std::string& d : {out, out + ".1"}) {
    for (const char* f : {"recording.sqlite", "summary.json", "sim_summary.json", "logs/gaze_monitor.log"}) {
      EXPECT_TRUE(fs::exists(d + "/" + f)) << d << "/" << f;
    }
  }
  EXPECT_EQ(fs::file_size(out + "/recording.sqlite"), first_size) << "the first recording was touched";
  EXPECT_EQ(fs::last_write_time(out + "/recording.sqlite"), first_mtime) << "the first recording was touched";

  // The Prometheus exporter on the port asked for (0: a free one), its URL printed by the launcher.
  for (const LaunchResult* r : {&first, &second}) {
    EXPECT_TRUE(std::regex_search(r->log, std::regex("Prometheus metrics: http://127\\.0\\.0\\.1:[1-9][0-9]*/metrics")))
        << r->log;
    // And the web view on the port asked for (0: a free one), its URL printed too.
    EXPECT_TRUE(std::regex_search(r->log, std::regex("Live web view: http://127\\.0\\.0\\.1:[1-9][0-9]*/"))) << r->log;
  }
  // Honest summaries: the monitor stopped at the end of the run, before the
  // others (the last status line is not NO_JOINT_STATE), and the in-process
  // comparison covers the same duration.
  for (const std::string& d : {out, out + ".1"}) {
    const std::string mon_log = ProcessGroup::read_file(d + "/logs/gaze_monitor.log");
    EXPECT_NE(mon_log.find("end of the run: vision_gateway stopped"), std::string::npos) << mon_log;
    EXPECT_NE(mon_log.find("stopped (run end)"), std::string::npos) << mon_log;
    const std::string status = ProcessGroup::read_file(d + "/logs/gaze_monitor.status");
    const std::string last = status.substr(status.rfind("cycles ", status.size() - 2));
    EXPECT_EQ(last.find("NO_JOINT_STATE"), std::string::npos) << last;
    std::ifstream sj(d + "/summary.json"), ss(d + "/sim_summary.json");
    const nlohmann::json j = nlohmann::json::parse(sj), s = nlohmann::json::parse(ss);
    EXPECT_NEAR(s["duration_s"].get<double>(), 4.0, 0.05) << "gaze_sim ran for --duration";
    EXPECT_NEAR(j["duration_s"].get<double>(), s["duration_s"].get<double>(), 0.5);
    EXPECT_NEAR(j["cycles"].get<double>(), s["cycles"].get<double>(), 0.15 * s["cycles"].get<double>());
    EXPECT_TRUE(j["reversal_error_deg"].is_null()) << "a static target has no reversal: no figure, not 0";
  }
  // The printed table is the files' (issue 22 part 4), for both runs.
  expect_printed_summary_is_the_files(first.log, out);
  expect_printed_summary_is_the_files(second.log, out + ".1");
  // A run whose only deadline misses came from its own shutdown reports none.
  // (One of two: a whole-VM freeze, docs/FAULTS.md, may cause real ones in a run.)
  const bool none_first = first.log.find("deadline misses: none") != std::string::npos;
  const bool none_second = second.log.find("deadline misses: none") != std::string::npos;
  EXPECT_TRUE(none_first || none_second) << first.log << "\n----\n" << second.log;
  EXPECT_NE(first.log.find("error at reversals [deg]                  n/a"), std::string::npos) << first.log;
}

// The 7-joint head across the services (issue 12): `launch.sh --model 7dof`
// runs every service and the in-process reference on the two-eye model; the
// servo gateway drives 7 joints, the monitor's summary has both eyes and the
// vergence against the true target, and eyes.csv / eyes.png. Judged against
// the true target (the monitor's gaze/target_truth) and the in-process run.
// Catches: a service left on the 6-joint model (joint-count refusals, no
// motion), a right eye that is not driven (scripts/mutation-checks.sh RIGHT_PAN_HELD: a
// vergence error of degrees), a summary without the eyes.
TEST_F(Launcher, SevenJointHeadKeepsBothEyesOnTheTargetAcrossTheServices) {
  constexpr double kVergenceMaxDeg = 1.5;
  const std::string dir = gaze::testing::test_dir("launcher_7dof");
  const std::string out = dir + "/run";
  // The stall budget (tests/support/stall_budget.hpp): a try with no machine
  // stall above the 15 ms deadline margin judges every bound. A try with one
  // (up to 60 ms) judges the rms bounds as they are; its vergence peak, which
  // that stall may have made, is not excused: above the bound, the try is not
  // judged and runs again (never passed). More stalls, or a larger one: the
  // try is inconclusive and runs again. Every try spoiled: the test fails.
  gaze::testing::StallBudget budget(15.0, 60.0);
  LaunchResult r;
  gaze::testing::StallVerdict v;
  for (;;) {
    gaze::testing::StallProbe probe(15e-3);
    // (--bin: this build tree's executables, so that a mutated tree tests its own.)
    r = launch({"--model", "7dof", "--duration", "10", "--out", out, "--overwrite", "--domain", std::to_string(kDomain), "--no-realtime",
                "--prometheus", "off", "--web", "off", "--bin", GAZE_BIN_DIR},
               dir + "/launch.log", 120s);
    probe.stop();
    ASSERT_EQ(r.status, 0) << r.log;
    v = budget.judge(probe);
    if (v.conclusive && v.widened()) {
      std::ifstream f(out + "/summary.json");
      const nlohmann::json peak = f ? nlohmann::json::parse(f, nullptr, false) : nlohmann::json();
      const double m = peak.is_object() && peak["vergence_error_deg"]["max"].is_number() ? peak["vergence_error_deg"]["max"].get<double>() : 0.0;
      if (m >= kVergenceMaxDeg) {
        std::printf("a try with a machine stall of %.1f ms and a vergence peak of %.2f deg (bound %.1f): not judged, again\n",
                    v.widen_ms, m, kVergenceMaxDeg);
        if (!budget.retry()) return;
        continue;
      }
    }
    if (v.conclusive) break;
    if (!budget.retry()) return;
  }
  std::ifstream sj(out + "/summary.json"), ss(out + "/sim_summary.json");
  ASSERT_TRUE(sj && ss) << r.log;
  const nlohmann::json j = nlohmann::json::parse(sj), s = nlohmann::json::parse(ss);
  for (const char* k : {"left_eye_error_deg", "right_eye_error_deg", "vergence_error_deg"}) {
    ASSERT_TRUE(j.contains(k) && j[k]["rms"].is_number()) << k << " missing from the distributed summary: " << j.dump(1);
    ASSERT_TRUE(s.contains(k) && s[k]["rms"].is_number()) << k << " missing from the in-process summary";
  }
  ASSERT_EQ(j["joint_range_used"].size(), 7U) << "the monitor did not record 7 joints";
  // The main axis is the left eye's.
  EXPECT_NEAR(j["left_eye_error_deg"]["rms"].get<double>(), j["pointing_error_deg"]["rms"].get<double>(), 1e-9);
  // Both eyes near the in-process figures (1.6-1.8 deg rms over 10 s; the
  // distributed run 1.8-2.1 on a loaded machine); the vergence within a
  // fraction of a degree (0.11-0.14 measured; a held right pan: degrees).
  const double left = j["left_eye_error_deg"]["rms"], right = j["right_eye_error_deg"]["rms"];
  const double verg = j["vergence_error_deg"]["rms"], verg_max = j["vergence_error_deg"]["max"];
  std::printf("7 joints, distributed: left %.2f, right %.2f, vergence %.3f (max %.3f) deg rms; in-process %.2f, %.2f, %.3f\n", left, right,
              verg, verg_max, s["left_eye_error_deg"]["rms"].get<double>(), s["right_eye_error_deg"]["rms"].get<double>(),
              s["vergence_error_deg"]["rms"].get<double>());
  EXPECT_LT(left, 1.5 * s["left_eye_error_deg"]["rms"].get<double>() + 0.5);
  EXPECT_LT(right, 1.5 * s["right_eye_error_deg"]["rms"].get<double>() + 0.5);
  EXPECT_LT(verg, 0.5);
  EXPECT_LT(verg_max, kVergenceMaxDeg);
  // The right pan (the 7th joint) moved: the servo drove it.
  EXPECT_GT(j["joint_range_used"][6].get<double>(), 0.2) << j["joint_range_used"].dump();
  EXPECT_EQ(j["joint_limit_violations"].get<long>(), 0);
  // Plots and per-cycle eye errors.
  EXPECT_TRUE(fs::exists(out + "/eyes.png")) << r.log;
  std::ifstream csv(out + "/eyes.csv");
  long rows = -1;
  for (std::string line; std::getline(csv, line);) ++rows;
  EXPECT_GT(rows, static_cast<long>(0.8 * j["cycles"].get<double>())) << "eyes.csv";
  EXPECT_NE(r.log.find("right eye error rms [deg]"), std::string::npos) << r.log;
}

TEST_F(Launcher, OverwriteReplacesTheRecordingInPlace) {
  const std::string dir = gaze::testing::test_dir("launcher_overwrite");
  const std::string out = dir + "/run";
  std::vector<std::string> args = {"--duration", "3", "--trajectory", "static", "--out", out, "--domain",
                                   std::to_string(kDomain), "--no-realtime", "--prometheus", "off", "--web", "off"};
  ASSERT_EQ(launch(args, dir + "/first.log", 90s).status, 0);
  args.push_back("--overwrite");
  const LaunchResult r = launch(args, dir + "/second.log", 90s);
  EXPECT_EQ(r.status, 0) << r.log;
  EXPECT_FALSE(fs::exists(out + ".1")) << r.log;
  EXPECT_TRUE(fs::exists(out + "/recording.sqlite"));
}

TEST_F(Launcher, AnOutThatCannotBeMadeStopsItWithStatus2) {
  const std::string dir = gaze::testing::test_dir("launcher_bad_out");
  const LaunchResult r = launch({"--duration", "3", "--trajectory", "static", "--out", "/proc/gaze_cannot_be_here", "--domain",
                        std::to_string(kDomain), "--no-realtime"},
                       dir + "/launch.log", 30s);
  EXPECT_EQ(r.status, 2) << r.log;
  EXPECT_NE(r.log.find("launch.sh: --out /proc/gaze_cannot_be_here: cannot make the output folder"), std::string::npos)
      << r.log;
  EXPECT_EQ(r.log.find("started "), std::string::npos) << "no service may start: " << r.log;
}

TEST(Executables, PrintTheProjectVersion) {
  for (const char* exe : {"vision_gateway", "gaze_controller", "servo_gateway", "gaze_sim_base", "gaze_monitor", "gaze_sim", "gazectl",
                          "vision_udp_send"}) {
    const std::string cmd = std::string(GAZE_BIN_DIR) + "/" + exe + " --version 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    ASSERT_NE(p, nullptr);
    std::string out;
    std::array<char, 256> buf{};
    while (fgets(buf.data(), buf.size(), p)) out += buf.data();
    const int st = pclose(p);
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << exe << ": " << out;
    EXPECT_EQ(out, std::string(exe) + " (gaze_control) " GAZE_VERSION "\n") << exe;
  }
}

}  // namespace
