// gaze_monitor as a process: this test publishes synthetic ControllerStatus,
// ServoApply, TargetTruth, TargetObservation and ServiceHealth samples with
// known stamps and values on DDS domain 41, runs the real gaze_monitor, stops
// it by PID, and checks the SQLite recording, summary.json and `report`.
#include "support/command.hpp"
#include "support/http.hpp"
#include "support/process.hpp"
#include "support/wait.hpp"

#include "gaze/config.hpp"
#include "gaze/run_metrics.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>
#include <sqlite3.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <regex>
#include <set>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>

namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using gaze::testing::ProcessGroup;

/// cond() polled every 10 ms until it holds (or timeout).
bool wait_until(const std::function<bool()>& cond, std::chrono::milliseconds timeout) {
  return gaze::testing::wait_until(cond, timeout, 10ms);
}

constexpr int kDomain = 41;
constexpr int64_t kMs = 1'000'000;
constexpr double kDeg = 180.0 / std::numbers::pi;

// ---- helpers ---------------------------------------------------------------

class Sql {
 public:
  explicit Sql(const std::string& path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE, nullptr) != SQLITE_OK) {
      ADD_FAILURE() << path << ": " << sqlite3_errmsg(db_);
    }
  }
  ~Sql() { sqlite3_close(db_); }
  /// Rows of a query, every value as text ("NULL" for NULL).
  std::vector<std::vector<std::string>> rows(const std::string& sql) {
    std::vector<std::vector<std::string>> out;
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
      ADD_FAILURE() << sql << ": " << sqlite3_errmsg(db_);
      return out;
    }
    while (sqlite3_step(st) == SQLITE_ROW) {
      std::vector<std::string> r;
      for (int i = 0; i < sqlite3_column_count(st); ++i) {
        const unsigned char* t = sqlite3_column_text(st, i);
        r.push_back(t ? reinterpret_cast<const char*>(t) : "NULL");
      }
      out.push_back(r);
    }
    sqlite3_finalize(st);
    return out;
  }
  std::string text(const std::string& sql) {
    const auto r = rows(sql);
    return r.empty() || r[0].empty() ? "NO ROW" : r[0][0];
  }
  double number(const std::string& sql) {
    const std::string t = text(sql);
    return t == "NULL" || t == "NO ROW" ? std::nan("") : std::stod(t);
  }
  int64_t integer(const std::string& sql) { return static_cast<int64_t>(std::llround(number(sql))); }
  std::vector<std::string> columns(const std::string& table) {
    std::vector<std::string> c;
    for (const auto& r : rows("PRAGMA table_info(" + table + ")")) c.push_back(r[1]);
    return c;
  }

 private:
  sqlite3* db_ = nullptr;
};

using RunResult = gaze::testing::CommandResult;

RunResult run(const std::string& args) {
  return gaze::testing::run_command(std::string("timeout 25 ") + GAZE_MONITOR + " " + args + " 2>&1");
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    ADD_FAILURE() << "missing " << path;
    return {};
  }
  return nlohmann::json::parse(in);
}

/// A test configuration: the project's head model, small batches, fast status line.
std::string write_config(const std::string& dir, int batch_cycles) {
  const std::string path = dir + "/gaze_test.yaml";
  std::ofstream(path) << "model:\n  urdf: " << gaze::testing::source_dir() << "/config/armar3_head_6dof.urdf\n"
                      << "monitor:\n  prometheus_address: \"\"\n  web_address: \"off\"\n  batch_cycles: " << batch_cycles
                      << "\n  status_period_s: 0.2\n";
  return path;
}

/// The test's side of DDS: one writer per topic the monitor reads.
struct Publisher {
  explicit Publisher(const gaze::GazeConfig& c)
      : participant("gaze_monitor_test", kDomain),
        qos(gaze::dds::system_qos(c)),
        status(participant, gaze::dds::topic::kStatus, qos.status),
        apply(participant, gaze::dds::topic::kServoApply, qos.servo_apply),
        truth(participant, gaze::dds::topic::kTruth, qos.truth),
        observation(participant, gaze::dds::topic::kObservation, qos.observation),
        health(participant, gaze::dds::topic::kHealth, qos.health) {}

  /// Both sides matched: our writers see the monitor's readers, and the
  /// monitor's readers see our writers (its log says "writer alive"), so that
  /// not even the first best-effort sample is dropped.
  bool wait_matched(ProcessGroup& g, size_t monitor) {
    const std::string log_path = g.child(monitor).log_path;
    return wait_until(
               [&] {
                 if (!g.alive(monitor)) return true;
                 if (status.matched() == 0 || apply.matched() == 0 || truth.matched() == 0 ||
                     observation.matched() == 0 || health.matched() == 0) {
                   return false;
                 }
                 const std::string log = ProcessGroup::read_file(log_path);
                 for (const char* t : {gaze::dds::topic::kStatus, gaze::dds::topic::kServoApply, gaze::dds::topic::kTruth,
                                       gaze::dds::topic::kObservation, gaze::dds::topic::kHealth}) {
                   if (log.find(std::string(t) + ": writer alive") == std::string::npos) return false;
                 }
                 return true;
               },
               15s) &&
           g.alive(monitor);
  }
  void wait_acks() {
    for (dds_entity_t w : {status.id(), apply.id(), truth.id(), health.id()}) dds_wait_for_acks(w, DDS_SECS(5));
  }

  gaze::dds::Participant participant;
  gaze::dds::SystemQos qos;
  gaze::dds::Writer<gaze_msgs_ControllerStatus> status;
  gaze::dds::Writer<gaze_msgs_ServoApply> apply;
  gaze::dds::Writer<gaze_msgs_TargetTruth> truth;
  gaze::dds::Writer<gaze_msgs_TargetObservation> observation;
  gaze::dds::Writer<gaze_msgs_ServiceHealth> health;
};

// The synthetic run. Controller 1 owns the servos; cycle k (1..N) has
// exactly known stamps:
constexpr int kCycles = 20;
constexpr double kEyePan_rad = 0.2;       // q = (0, 0, 0, 0, 0, 0.2)
constexpr double kTrueError_rad = 0.05;   // the true target is 0.05 rad above the camera axis
bool applied(int k) { return k != 10 && k <= kCycles - 3; }  // 10, 18, 19, 20 get no ServoApply

struct Stamps {
  int64_t t_ref_ns;
  int64_t cycle(int k) const { return t_ref_ns + k * 30 * kMs; }
  int64_t wake(int k) const { return cycle(k) + (100 + k) * 1000; }   // lateness 100 + k us
  int64_t command(int k) const { return cycle(k) + 2 * kMs; }
  int64_t joint_state(int k) const { return cycle(k) - 1 * kMs; }
  int64_t capture(int k) const { return cycle(k) - 40 * kMs; }        // capture -> command 42 ms
  int64_t apply_time(int k) const { return command(k) + 700'000 + k * 10'000; }  // 0.7 + 0.01 k ms
};

// Camera pose at q = (0, 0, 0, 0, 0, kEyePan) by hand, from the URDF: every
// frame is parallel to B at q = 0; the eye pan axis (vertical, +z) passes
// through (0.100, 0, 0.120 + 0.0545); the camera centre is 0.020 m in front of it.
Eigen::Vector3d camera_position() {
  return {0.100 + 0.020 * std::cos(kEyePan_rad), 0.020 * std::sin(kEyePan_rad), 0.1745};
}
Eigen::Vector3d camera_axis() { return {std::cos(kEyePan_rad), std::sin(kEyePan_rad), 0.0}; }
// The true target moves away along a line of sight kTrueError_rad above the axis.
Eigen::Vector3d true_target(const Stamps& s, int64_t stamp_ns) {
  const Eigen::Vector3d u = std::cos(kTrueError_rad) * camera_axis() + std::sin(kTrueError_rad) * Eigen::Vector3d::UnitZ();
  return camera_position() + (1.0 + 0.5 * static_cast<double>(stamp_ns - s.t_ref_ns) * 1e-9) * u;
}
double trajectory_time(const Stamps& s, int64_t stamp_ns) { return 2.0 + static_cast<double>(stamp_ns - s.t_ref_ns) * 1e-9; }

gaze_msgs_ControllerStatus make_status(const Stamps& s, uint32_t controller, int k) {
  gaze_msgs_ControllerStatus st;
  std::memset(&st, 0, sizeof st);
  st.cycle_time_ns = s.cycle(k);
  st.wake_time_ns = s.wake(k);
  st.command_publish_time_ns = s.command(k);
  st.cycle = static_cast<uint64_t>(k);
  st.controller_id = controller;
  st.status = k <= 15 ? 1 : 2;
  gaze::dds::copy_text(st.status_text, k <= 15 ? "TRACKING" : "COASTING");
  st.compute_time_us = 50.0 + k;
  st.observation_is_new = k % 2 == 1;
  st.observation_seq = static_cast<uint64_t>((k + 1) / 2);
  st.observation_capture_time_ns = s.capture(k);
  st.observation_publish_time_ns = s.capture(k) + 5 * kMs;
  st.observation_receive_time_ns = s.capture(k) + 6 * kMs;
  st.observation_age_s = 0.040;
  for (int i = 0; i < 3; ++i) st.estimate_m[i] = st.prediction_m[i] = true_target(s, s.joint_state(k))[i];
  st.dtheta_rad[0] = 0.01 * k;
  st.dtheta_rad[1] = -0.005 * k;
  st.kp_per_s[0] = st.kp_per_s[1] = 5.0;
  st.kff[0] = st.kff[1] = 1.0;
  st.k0 = 30.0;
  st.h0 = 0.01;
  st.n_joints = 6;
  for (int i = 0; i < 6; ++i) st.w[i] = 1.0;
  st.q_rad[5] = kEyePan_rad;
  st.joint_state_stamp_ns = s.joint_state(k);
  st.qd_cmd_rad_s[5] = 0.1;
  st.observations_accepted = static_cast<uint64_t>(k);
  return st;
}

gaze_msgs_ServoApply make_apply(const Stamps& s, int k) {
  gaze_msgs_ServoApply a;
  std::memset(&a, 0, sizeof a);
  a.command_seq = static_cast<uint64_t>(k);
  a.controller_id = 1;
  a.command_stamp_ns = s.command(k);
  a.receive_time_ns = s.command(k) + 300'000;
  a.apply_time_ns = s.apply_time(k);
  a.result = gaze_msgs_APPLY_OK;
  return a;
}

gaze_msgs_TargetTruth make_truth(const Stamps& s, int j) {
  gaze_msgs_TargetTruth t{};
  t.stamp_ns = s.t_ref_ns + j * 10 * kMs;
  t.trajectory_time_s = trajectory_time(s, t.stamp_ns);
  const Eigen::Vector3d p = true_target(s, t.stamp_ns);
  for (int i = 0; i < 3; ++i) t.position_m[i] = p[i];
  return t;
}

gaze_msgs_ServiceHealth make_health(const char* service, uint32_t instance, const char* topic, uint64_t deadline,
                                    uint64_t liveliness) {
  gaze_msgs_ServiceHealth h;
  std::memset(&h, 0, sizeof h);
  h.stamp_ns = gaze::dds::now_ns();
  gaze::dds::copy_text(h.service, service);
  h.instance_id = instance;
  gaze::dds::copy_text(h.state, "running");
  h.n_topics = 1;
  gaze::dds::copy_text(h.topics[0].topic, topic);
  h.topics[0].deadline_missed = deadline;
  h.topics[0].liveliness_lost = liveliness;
  h.topics[0].samples = 10;
  return h;
}

using gaze::testing::http_get;

bool have_matplotlib() { return std::system("/usr/bin/python3 -c 'import matplotlib' >/dev/null 2>&1") == 0; }

/// The monitor on a test configuration (batches of 5) recording to DIR/out,
/// without plots, log DIR/monitor.log; `extra` more arguments.
std::pair<size_t, gaze::GazeConfig> start_monitor(ProcessGroup& g, const std::string& dir,
                                                  const std::vector<std::string>& extra) {
  const std::string cfg_path = write_config(dir, 5);
  std::vector<std::string> argv = {GAZE_MONITOR, "--config", cfg_path, "--out", dir + "/out", "--plot-script", ""};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return {g.start("gaze_monitor", argv, dir + "/monitor.log"), gaze::load_config(cfg_path)};
}

/// The series names of a /metrics body ("name{..} v" or "name v" lines).
std::set<std::string> exported_series(const std::string& body) {
  std::set<std::string> out;
  std::istringstream in(body);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    out.insert(line.substr(0, line.find_first_of("{ ")));
  }
  return out;
}

/// The gaze_* metric names in a PromQL expression.
std::set<std::string> metric_names(const std::string& expr) {
  std::set<std::string> out;
  const std::regex name("gaze_[a-z0-9_]+");
  for (auto it = std::sregex_iterator(expr.begin(), expr.end(), name); it != std::sregex_iterator(); ++it) {
    out.insert(it->str());
  }
  return out;
}

void collect_exprs(const nlohmann::json& j, std::vector<std::string>& out) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.key() == "expr" && it->is_string()) out.push_back(it->get<std::string>());
      collect_exprs(*it, out);
    }
  } else if (j.is_array()) {
    for (const auto& x : j) collect_exprs(x, out);
  }
}

/// Every PromQL expression of deploy/grafana/gaze-dashboard.json and
/// deploy/prometheus/gaze-alerts.yml; checks the shape of both files on the way.
std::vector<std::string> shipped_expressions() {
  std::vector<std::string> exprs;
  const std::string dash_path = gaze::testing::source_dir() + "/deploy/grafana/gaze-dashboard.json";
  const nlohmann::json dash = read_json(dash_path);
  EXPECT_TRUE(dash.contains("panels") && dash["panels"].is_array() && !dash["panels"].empty()) << dash_path;
  collect_exprs(dash, exprs);
  const size_t dash_exprs = exprs.size();
  EXPECT_GE(dash_exprs, 8u) << dash_path;

  const std::string rules_path = gaze::testing::source_dir() + "/deploy/prometheus/gaze-alerts.yml";
  std::set<std::string> alerts;
  try {
    const YAML::Node rules = YAML::LoadFile(rules_path);
    EXPECT_TRUE(rules["groups"].IsSequence()) << rules_path;
    for (const YAML::Node& group : rules["groups"]) {
      EXPECT_TRUE(group["name"].IsScalar()) << rules_path;
      for (const YAML::Node& rule : group["rules"]) {
        const std::string alert = rule["alert"].as<std::string>("");
        EXPECT_FALSE(alert.empty()) << rules_path << ": a rule without alert:";
        EXPECT_TRUE(rule["expr"].IsScalar()) << alert;
        EXPECT_TRUE(rule["labels"]["severity"].IsScalar()) << alert << ": no labels.severity";
        EXPECT_TRUE(rule["annotations"]["summary"].IsScalar()) << alert << ": no annotations.summary";
        if (rule["for"]) {
          EXPECT_TRUE(std::regex_match(rule["for"].as<std::string>(), std::regex("[0-9]+[smh]"))) << alert;
        }
        alerts.insert(alert);
        exprs.push_back(rule["expr"].as<std::string>(""));
      }
    }
  } catch (const YAML::Exception& e) {
    ADD_FAILURE() << rules_path << ": " << e.what();
  }
  // Without promtool (docs/RECORDING.md), at least balanced brackets in every expression.
  for (const std::string& e : exprs) {
    std::string open;
    bool ok = true;
    for (char ch : e) {
      if (ch == '(' || ch == '[' || ch == '{') open += ch;
      if (ch == ')' || ch == ']' || ch == '}') {
        const char want = ch == ')' ? '(' : ch == ']' ? '[' : '{';
        ok = ok && !open.empty() && open.back() == want;
        if (!open.empty()) open.pop_back();
      }
    }
    EXPECT_TRUE(ok && open.empty()) << "unbalanced brackets in '" << e << "'";
  }
  // The alerts issue 13 asks for.
  for (const char* a : {"GazeDeadlineMissesRising", "GazeLivelinessLost", "GazeControllerNotTracking",
                        "GazeRejectedInputsRising", "GazePointingErrorHigh", "GazeGoalNotReached"}) {
    EXPECT_TRUE(alerts.count(a)) << a << " missing from " << rules_path;
  }
  return exprs;
}

class GazeMonitor : public ::testing::Test {
 protected:
  void SetUp() override { gaze::testing::use_loopback_domain(kDomain); }
};

// ---- tests -----------------------------------------------------------------

// The full chain: per-cycle rows with the injected latencies, incomplete
// chains, the true pointing error, QoS events, rejected samples, summary.json
// and `report` reproducing it.
TEST_F(GazeMonitor, RecordsCyclesLatencyChainTruthAndQosEvents) {
  const std::string dir = gaze::testing::test_dir("gaze_monitor_records");
  const std::string cfg_path = write_config(dir, 5);
  const gaze::GazeConfig cfg = gaze::load_config(cfg_path);
  ProcessGroup g;
  const size_t mon = g.start("gaze_monitor",
                             {GAZE_MONITOR, "--config", cfg_path, "--out", dir + "/out", "--trajectory", "test-line"},
                             dir + "/monitor.log");
  Publisher pub(cfg);
  ASSERT_TRUE(pub.wait_matched(g, mon)) << ProcessGroup::read_file(dir + "/monitor.log");

  Stamps s{gaze::dds::now_ns()};
  ASSERT_TRUE(pub.health.write(make_health("gaze_controller", 1, "gaze/joint_command", 0, 0)));
  ASSERT_TRUE(pub.health.write(make_health("servo_gateway", 0, "gaze/joint_command", 2, 0)));
  for (int j = -10; j <= 0; ++j) pub.truth.write(make_truth(s, j));
  for (int k = 1; k <= kCycles; ++k) {
    for (int j = 3 * k - 2; j <= 3 * k; ++j) ASSERT_TRUE(pub.truth.write(make_truth(s, j)));
    ASSERT_TRUE(pub.status.write(make_status(s, 1, k)));
    if (applied(k)) {
      ASSERT_TRUE(pub.apply.write(make_apply(s, k)));
    }
    if (k >= 3 && k <= 7) {
      ASSERT_TRUE(pub.status.write(make_status(s, 2, k - 2)));  // a standby: never applied
    }
    if (k <= 3) {
      gaze_msgs_TargetObservation o{};
      o.capture_time_ns = s.capture(k);
      o.publish_time_ns = s.capture(k) + 5 * kMs;
      o.seq = static_cast<uint64_t>(k);
      o.position_m[0] = 1.0;
      ASSERT_TRUE(pub.observation.write(o));
    }
    std::this_thread::sleep_for(5ms);
  }
  // Malformed samples: counted as rejected, never recorded.
  gaze_msgs_ControllerStatus bad = make_status(s, 1, 1000);
  bad.n_joints = 9;
  ASSERT_TRUE(pub.status.write(bad));
  bad = make_status(s, 1, 1001);
  bad.q_rad[0] = std::nan("");
  ASSERT_TRUE(pub.status.write(bad));
  gaze_msgs_TargetTruth bad_truth = make_truth(s, 3 * kCycles + 1);
  bad_truth.position_m[1] = std::numeric_limits<double>::infinity();
  ASSERT_TRUE(pub.truth.write(bad_truth));
  // A counter change: 3 deadlines missed and 1 liveliness loss on the controller's command writer.
  ASSERT_TRUE(pub.health.write(make_health("gaze_controller", 1, "gaze/joint_command", 3, 1)));
  pub.wait_acks();
  std::this_thread::sleep_for(1200ms);  // the 200 ms apply timeout, and one self-health snapshot

  const int st = g.stop(mon, 20000ms);
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << ProcessGroup::read_file(dir + "/monitor.log");
  const std::string log = ProcessGroup::read_file(dir + "/monitor.log");

  Sql db(dir + "/out/recording.sqlite");
  EXPECT_EQ(db.text("PRAGMA journal_mode"), "wal");
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM cycles WHERE controller_id = 1"), kCycles);
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM cycles WHERE controller_id = 2"), 5);
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM cycles WHERE controller_id = 2 AND (owner = 1 OR chain_complete = 1)"), 0);
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM cycles WHERE cycle >= 1000"), 0);
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM servo_applies"), 16);
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM observations"), 3);
  EXPECT_NEAR(db.number("SELECT MAX(ABS(capture_to_publish_ms - 5)) FROM observations"), 0.0, 1e-9);

  const Eigen::Vector3d p = camera_position();
  for (int k = 1; k <= kCycles; ++k) {
    SCOPED_TRACE("cycle " + std::to_string(k));
    const auto rows = db.rows(
        "SELECT owner, chain_complete, capture_to_command_ms, command_to_servo_ms, wake_lateness_us, compute_time_us, "
        "trajectory_time_s, truth_x_m, truth_y_m, truth_z_m, pointing_error_rad, status_name, apply_result_name, "
        "command_to_servo_receive_ms, q6_rad, receive_to_command_ms FROM cycles WHERE controller_id = 1 AND cycle = " +
        std::to_string(k));
    ASSERT_EQ(rows.size(), 1u);
    const auto& r = rows[0];
    EXPECT_EQ(r[0], "1");
    EXPECT_EQ(r[1], applied(k) ? "1" : "0");
    EXPECT_NEAR(std::stod(r[2]), 42.0, 1e-9);
    if (applied(k)) {
      EXPECT_NEAR(std::stod(r[3]), 0.7 + 0.01 * k, 1e-9);
      EXPECT_NEAR(std::stod(r[13]), 0.3, 1e-9);
      EXPECT_EQ(r[12], "OK");
    } else {
      EXPECT_EQ(r[3], "NULL");
      EXPECT_EQ(r[12], "NULL");
    }
    EXPECT_NEAR(std::stod(r[4]), 100.0 + k, 1e-9);
    EXPECT_NEAR(std::stod(r[5]), 50.0 + k, 1e-9);
    // The truth interpolated at the joint-state stamp (between two 10 ms samples).
    EXPECT_NEAR(std::stod(r[6]), trajectory_time(s, s.joint_state(k)), 1e-9);
    const Eigen::Vector3d target = true_target(s, s.joint_state(k));
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::stod(r[7 + i]), target[i], 1e-9);
    // By hand: the target lies kTrueError_rad above the camera axis.
    EXPECT_NEAR(std::stod(r[10]), kTrueError_rad, 1e-9);
    EXPECT_NEAR((target - p).normalized().dot(camera_axis()), std::cos(kTrueError_rad), 1e-12);
    EXPECT_EQ(r[11], k <= 15 ? "TRACKING" : "COASTING");
    EXPECT_NEAR(std::stod(r[14]), kEyePan_rad, 1e-12);
    EXPECT_NEAR(std::stod(r[15]), 36.0, 1e-9);
  }

  // QoS events: the injected change, the first sighting of a non-zero counter, the monitor's rejections.
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM qos_events WHERE service = 'gaze_controller' AND instance_id = 1 AND "
                       "topic = 'gaze/joint_command' AND counter = 'deadline_missed' AND old_value = 0 AND new_value = 3"),
            1);
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM qos_events WHERE service = 'gaze_controller' AND counter = 'liveliness_lost' "
                       "AND old_value = 0 AND new_value = 1"),
            1);
  EXPECT_EQ(db.integer("SELECT COUNT(*) FROM qos_events WHERE service = 'servo_gateway' AND counter = 'deadline_missed' "
                       "AND old_value IS NULL AND new_value = 2"),
            1);
  EXPECT_EQ(db.integer("SELECT new_value FROM qos_events WHERE service = 'gaze_monitor' AND topic = "
                       "'gaze/controller_status' AND counter = 'rejected' ORDER BY id DESC LIMIT 1"),
            2);
  EXPECT_EQ(db.integer("SELECT rejected FROM health WHERE service = 'gaze_monitor' AND topic = 'gaze/target_truth' "
                       "ORDER BY id DESC LIMIT 1"),
            1);
  EXPECT_EQ(db.text("SELECT value FROM meta WHERE key = 'trajectory'"), "test-line");
  EXPECT_EQ(db.text("SELECT value FROM meta WHERE key = 'end_reason'"), "signal");
  EXPECT_NE(db.text("SELECT value FROM meta WHERE key = 'config_yaml'").find("batch_cycles: 5"), std::string::npos);

  // summary.json: exactly the simulator's keys plus the distributed ones.
  const nlohmann::json j = read_json(dir + "/out/summary.json");
  std::set<std::string> keys, expected;
  for (const auto& [k, v] : j.items()) keys.insert(k);
  const nlohmann::json sim_summary = nlohmann::json::parse(gaze::summary_to_json(gaze::SimSummary{}));
  for (const auto& [k, v] : sim_summary.items()) expected.insert(k);
  for (const char* k : {"latency_ms", "deadline_misses", "liveliness_losses", "cycles", "cycles_incomplete",
                        "cycles_recorded", "run_end_ns", "compute_time_us", "wake_lateness_us", "recording_segments",
                        "recording_segments_deleted"}) {
    expected.insert(k);
  }
  EXPECT_EQ(keys, expected);
  EXPECT_EQ(j["recording_segments"], 1);  // a short recording: one segment, none deleted
  EXPECT_EQ(j["recording_segments_deleted"], 0);
  EXPECT_EQ(j["variant"], "distributed");
  EXPECT_EQ(j["trajectory"], "test-line");
  EXPECT_EQ(j["cycles"].get<int>(), kCycles);
  EXPECT_EQ(j["cycles_incomplete"].get<int>(), 4);
  EXPECT_NEAR(j["duration_s"].get<double>(), (kCycles - 1) * 0.030, 1e-9);
  for (const char* q : {"p50", "p99", "max"}) EXPECT_NEAR(j["latency_ms"]["capture_to_command"][q].get<double>(), 42.0, 1e-9);
  // command -> servo: 0.7 + 0.01 k for k in 1..17 without 10 (16 values; index floor(p * 15)).
  EXPECT_NEAR(j["latency_ms"]["command_to_servo"]["p50"].get<double>(), 0.78, 1e-9);
  EXPECT_NEAR(j["latency_ms"]["command_to_servo"]["p99"].get<double>(), 0.86, 1e-9);
  EXPECT_NEAR(j["latency_ms"]["command_to_servo"]["max"].get<double>(), 0.87, 1e-9);
  EXPECT_NEAR(j["compute_time_us"]["p50"].get<double>(), 60.0, 1e-9);
  EXPECT_NEAR(j["compute_time_us"]["p99"].get<double>(), 69.0, 1e-9);
  EXPECT_NEAR(j["compute_time_us"]["max"].get<double>(), 70.0, 1e-9);
  EXPECT_NEAR(j["wake_lateness_us"]["p50"].get<double>(), 110.0, 1e-9);
  EXPECT_NEAR(j["wake_lateness_us"]["max"].get<double>(), 120.0, 1e-9);
  EXPECT_NEAR(j["pointing_error_deg"]["rms"].get<double>(), kTrueError_rad * kDeg, 1e-7);
  EXPECT_NEAR(j["pointing_error_deg"]["max"].get<double>(), kTrueError_rad * kDeg, 1e-7);
  EXPECT_NEAR(j["task_error_deg"]["pan"]["max"].get<double>(), 0.01 * kCycles * kDeg, 1e-9);
  EXPECT_EQ(j["observations"]["fused"].get<int>(), kCycles);
  EXPECT_EQ(j["deadline_misses"].value("gaze/joint_command", -1), 3 + 2) << j["deadline_misses"];  // controller + servo (+ monitor: 0)
  EXPECT_EQ(j["liveliness_losses"].value("gaze/joint_command", -1), 1) << j["liveliness_losses"];
  EXPECT_EQ(j["joint_range_used"].size(), 6u);
  EXPECT_NE(log.find("summary written"), std::string::npos) << log;
  if (have_matplotlib()) {
    for (const char* png : {"pointing_error.png", "joints.png", "latency.png"}) {
      EXPECT_TRUE(fs::exists(dir + "/out/" + png)) << png << "\n" << log;
    }
  }

  // `report` rebuilds the same summary from the recording alone.
  const RunResult r = run("report --db " + dir + "/out/recording.sqlite --out " + dir + "/report --plot-script ''");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(read_json(dir + "/report/summary.json"), j);
}

// kill -9 in the middle of a batch: the recording opens, is intact, and has
// every cycle but at most those of the last (uncommitted) batch.
TEST_F(GazeMonitor, SigkillLeavesAReadableRecordingLosingAtMostTheLastBatch) {
  const std::string dir = gaze::testing::test_dir("gaze_monitor_sigkill");
  constexpr int kBatch = 10, kSent = 55;
  const std::string cfg_path = write_config(dir, kBatch);
  const gaze::GazeConfig cfg = gaze::load_config(cfg_path);
  ProcessGroup g;
  const size_t mon = g.start("gaze_monitor", {GAZE_MONITOR, "--config", cfg_path, "--out", dir + "/out", "--quiet"},
                             dir + "/monitor.log");
  Publisher pub(cfg);
  ASSERT_TRUE(pub.wait_matched(g, mon)) << ProcessGroup::read_file(dir + "/monitor.log");
  Stamps s{gaze::dds::now_ns()};
  for (int k = 1; k <= kSent; ++k) {
    ASSERT_TRUE(pub.status.write(make_status(s, 1, k)));
    ASSERT_TRUE(pub.apply.write(make_apply(s, k)));
    std::this_thread::sleep_for(2ms);
  }
  pub.wait_acks();
  // Kill as soon as the full batches are committed (what a reader sees), in the middle of the last one.
  const std::string db_path = dir + "/out/recording.sqlite";
  ASSERT_TRUE(wait_until(
      [&] {
        Sql live(db_path);
        return live.integer("SELECT COUNT(*) FROM cycles") >= kSent - kSent % kBatch;
      },
      10000ms));
  g.signal(mon, SIGKILL);
  const int st = g.wait(mon, 5000ms);
  ASSERT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL);
  ASSERT_TRUE(fs::exists(dir + "/out/recording.sqlite"));
  EXPECT_FALSE(fs::exists(dir + "/out/summary.json"));
  int64_t rows = 0;
  {
    Sql db(dir + "/out/recording.sqlite");
    EXPECT_EQ(db.text("PRAGMA integrity_check"), "ok");
    rows = db.integer("SELECT COUNT(*) FROM cycles");
    EXPECT_GE(rows, kSent - kBatch);
    EXPECT_LE(rows, kSent);
    // What is there is whole: the first cycles, in order, with their latency chain.
    EXPECT_EQ(db.integer("SELECT COUNT(*) FROM cycles WHERE chain_complete = 1 AND cycle <= " + std::to_string(rows)),
              rows);
  }
  const RunResult r = run("report --db " + dir + "/out/recording.sqlite --out " + dir + "/report --plot-script ''");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(read_json(dir + "/report/summary.json")["cycles"].get<int64_t>(), rows);
}

// The Prometheus exporter and the live status line while the monitor runs;
// every column of the recording is documented in docs/RECORDING.md.
TEST_F(GazeMonitor, ExportsPrometheusMetricsAndPrintsTheLiveStatus) {
  const std::string dir = gaze::testing::test_dir("gaze_monitor_prometheus");
  const std::string cfg_path = write_config(dir, 33);
  const gaze::GazeConfig cfg = gaze::load_config(cfg_path);
  ProcessGroup g;
  const size_t mon = g.start("gaze_monitor",
                             {GAZE_MONITOR, "--config", cfg_path, "--out", dir + "/out", "--prometheus", "127.0.0.1:0",
                              "--plot-script", ""},
                             dir + "/monitor.log");
  Publisher pub(cfg);
  ASSERT_TRUE(pub.wait_matched(g, mon)) << ProcessGroup::read_file(dir + "/monitor.log");
  Stamps s{gaze::dds::now_ns()};
  for (int k = 1; k <= 6; ++k) {
    ASSERT_TRUE(pub.status.write(make_status(s, 1, k)));
    ASSERT_TRUE(pub.apply.write(make_apply(s, k)));
  }
  ASSERT_TRUE(pub.health.write(make_health("servo_gateway", 0, "gaze/joint_command", 4, 2)));
  // An endpoint without any event: its counters are exported at 0 from the start.
  ASSERT_TRUE(pub.health.write(make_health("vision_gateway", 0, "gaze/target_observation", 0, 0)));
  pub.wait_acks();

  // The start line comes after the readers exist (and may come after their
  // first "writer alive" lines): wait for it rather than read the log once.
  std::string start_log;
  std::smatch m;
  const std::regex endpoint("Prometheus http://127\\.0\\.0\\.1:([0-9]+)/metrics");
  EXPECT_TRUE(wait_until(
      [&] {
        start_log = ProcessGroup::read_file(dir + "/monitor.log");
        return std::regex_search(start_log, m, endpoint);
      },
      10000ms));
  ASSERT_EQ(m.size(), 2u) << start_log;
  const int port = std::stoi(m[1].str());
  std::string body;
  EXPECT_TRUE(wait_until(
      [&] {
        body = http_get(port, "/metrics");
        return body.find("gaze_cycles_total{chain=\"complete\",controller_id=\"1\"} 6") != std::string::npos &&
               body.find("gaze_deadline_missed_total{service=\"servo_gateway\"") != std::string::npos;
      },
      10000ms))
      << body;
  // Prometheus conventions: base units (seconds), _total counters at 0 before
  // the first event, the status as a state set.
  for (const char* name : {"gaze_capture_to_command_latency_seconds_bucket{controller_id=\"1\",le=\"0.04\"} 0",
                           "gaze_capture_to_command_latency_seconds_bucket{controller_id=\"1\",le=\"0.05\"} 3",  // 42 ms, odd k
                           "gaze_command_to_servo_latency_seconds_count{controller_id=\"1\"} 6",
                           "gaze_compute_time_seconds_sum", "gaze_cycles_total{chain=\"complete\",controller_id=\"1\"} 6",
                           "gaze_cycles_total{chain=\"incomplete\",controller_id=\"1\"} 0",
                           "gaze_deadline_missed_total{service=\"servo_gateway\",topic=\"gaze/joint_command\"} 4",
                           "gaze_liveliness_lost_total{service=\"servo_gateway\",topic=\"gaze/joint_command\"} 2",
                           "gaze_rejected_samples_total{service=\"servo_gateway\",topic=\"gaze/joint_command\"} 0",
                           "gaze_deadline_missed_total{service=\"vision_gateway\",topic=\"gaze/target_observation\"} 0",
                           "gaze_liveliness_lost_total{service=\"vision_gateway\",topic=\"gaze/target_observation\"} 0",
                           "gaze_rejected_samples_total{service=\"vision_gateway\",topic=\"gaze/target_observation\"} 0",
                           "gaze_pointing_error_degrees", "gaze_task_error_abs_degrees{axis=\"pan\"}",
                           "gaze_controller_status{controller_id=\"1\",state=\"TRACKING\"} 1",
                           "gaze_controller_status{controller_id=\"1\",state=\"NO_JOINT_STATE\"} 0",
                           "gaze_alive_controllers"}) {
    EXPECT_NE(body.find(name), std::string::npos) << name << "\n" << body;
  }
  for (const char* old_name : {"_ms_bucket", "_us_sum", "gaze_status_code", "_deg{", "_deg "}) {
    EXPECT_EQ(body.find(old_name), std::string::npos) << old_name << " is not a base unit / state set";
  }
  // Every metric the shipped Grafana dashboard and alert rules use is exported.
  const std::set<std::string> exported = exported_series(body);
  for (const std::string& expr : shipped_expressions()) {
    for (const std::string& name : metric_names(expr)) {
      EXPECT_TRUE(exported.count(name)) << name << " (in '" << expr << "') is not exported by gaze_monitor";
    }
  }
  EXPECT_TRUE(wait_until([&] { return ProcessGroup::read_file(dir + "/monitor.log").find("cycles 6 (") != std::string::npos; },
                         5000ms));
  ASSERT_EQ(g.stop(mon, 20000ms), 0);
  const std::string log = ProcessGroup::read_file(dir + "/monitor.log");
  EXPECT_TRUE(std::regex_search(log, std::regex("cycles 6 \\(incomplete 0\\) \\| TRACKING \\| error - deg .*"
                                                "capture->command p50 4[12]\\.[0-9] ms .*deadline misses ([0-9]+|none)")))
      << log;

  // Every column of every table is in docs/RECORDING.md.
  const std::string doc = ProcessGroup::read_file(gaze::testing::source_dir() + "/docs/RECORDING.md");
  Sql db(dir + "/out/recording.sqlite");
  for (const char* table : {"meta", "cycles", "observations", "truth", "joint_states", "servo_applies", "health", "qos_events"}) {
    EXPECT_NE(doc.find(std::string("`") + table + "`"), std::string::npos) << table;
    for (const std::string& c : db.columns(table)) {
      const bool per_joint = std::regex_match(c, std::regex("(q|qd|qd_cmd|w)[2-8](_rad|_rad_s)?"));
      if (!per_joint) {
        EXPECT_NE(doc.find("`" + c + "`"), std::string::npos) << table << "." << c;
      }
    }
  }
}

// The end of the run is the vision gateway's last health ("..., stopped"):
// what the shutdown causes after it (here: the controller's observation
// reader missing deadlines) is recorded but not counted, and with
// --stop-at-run-end the monitor stops by itself (deploy/launch.sh).
TEST_F(GazeMonitor, CountsOnlyTheRunWindowAndStopsAtTheRunEnd) {
  const std::string dir = gaze::testing::test_dir("gaze_monitor_run_end");
  ProcessGroup g;
  const auto [mon, cfg] = start_monitor(g, dir, {"--duration", "20", "--stop-at-run-end"});
  Publisher pub(cfg);
  ASSERT_TRUE(pub.wait_matched(g, mon)) << ProcessGroup::read_file(dir + "/monitor.log");
  Stamps s{gaze::dds::now_ns()};
  ASSERT_TRUE(pub.health.write(make_health("gaze_controller", 1, "gaze/target_observation", 0, 0)));
  for (int k = 1; k <= 6; ++k) {
    ASSERT_TRUE(pub.status.write(make_status(s, 1, k)));
    ASSERT_TRUE(pub.apply.write(make_apply(s, k)));
  }
  ASSERT_TRUE(pub.health.write(make_health("gaze_controller", 1, "gaze/target_observation", 1, 0)));  // in the run
  gaze_msgs_ServiceHealth end = make_health("vision_gateway", 0, "gaze/target_observation", 0, 0);
  gaze::dds::copy_text(end.state, "sim t 5.0 s, 100 obs, stopped");
  ASSERT_TRUE(pub.health.write(end));
  std::this_thread::sleep_for(5ms);
  ASSERT_TRUE(pub.health.write(make_health("gaze_controller", 1, "gaze/target_observation", 9, 0)));  // the shutdown
  pub.wait_acks();
  const int st = g.wait(mon, 15000ms);
  const std::string log = ProcessGroup::read_file(dir + "/monitor.log");
  ASSERT_NE(st, -1) << "the monitor did not stop at the run end\n" << log;
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << log;
  EXPECT_NE(log.find("end of the run: vision_gateway stopped"), std::string::npos) << log;
  EXPECT_NE(log.find("stopped (run end)"), std::string::npos) << log;
  const nlohmann::json j = read_json(dir + "/out/summary.json");
  // (The monitor's own status reader misses its deadline once the test stops publishing: counted, on its topic.)
  EXPECT_EQ(j["deadline_misses"].value("gaze/target_observation", -1), 1) << j["deadline_misses"];
  EXPECT_EQ(j["liveliness_losses"], nlohmann::json::object()) << "only topics with losses";
  EXPECT_TRUE(j["run_end_ns"].is_number());
  // The raw snapshot after the end is in the recording all the same.
  Sql db(dir + "/out/recording.sqlite");
  EXPECT_EQ(db.integer("SELECT MAX(deadline_missed) FROM health WHERE service = 'gaze_controller'"), 9);
  // The live status counts the run only, and says "none" for no event.
  EXPECT_TRUE(std::regex_search(log, std::regex("deadline misses [0-9]+ \\| liveliness lost none"))) << log;
}

// Without --stop-at-run-end (a monitor that runs all day) a stopped camera
// ends nothing: what follows it is counted (caught when the run window is cut
// for every monitor: 1 instead of 9).
TEST_F(GazeMonitor, WithoutARunEndEverySnapshotCounts) {
  const std::string dir = gaze::testing::test_dir("gaze_monitor_no_run_end");
  ProcessGroup g;
  const auto [mon, cfg] = start_monitor(g, dir, {});
  Publisher pub(cfg);
  ASSERT_TRUE(pub.wait_matched(g, mon)) << ProcessGroup::read_file(dir + "/monitor.log");
  gaze_msgs_ServiceHealth end = make_health("vision_gateway", 0, "gaze/target_observation", 0, 0);
  gaze::dds::copy_text(end.state, "sim t 5.0 s, 100 obs, stopped");
  ASSERT_TRUE(pub.health.write(end));
  std::this_thread::sleep_for(5ms);
  ASSERT_TRUE(pub.health.write(make_health("gaze_controller", 1, "gaze/target_observation", 9, 0)));
  pub.wait_acks();
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(g.stop(mon, 20000ms), 0);
  const nlohmann::json j = read_json(dir + "/out/summary.json");
  EXPECT_EQ(j["deadline_misses"].value("gaze/target_observation", -1), 9) << j["deadline_misses"];
  EXPECT_TRUE(j["run_end_ns"].is_null());
}

TEST_F(GazeMonitor, BadArgumentsConfigAndPathsFailClearly) {
  const std::string dir = gaze::testing::test_dir("gaze_monitor_bad");
  RunResult r = run("--help");
  EXPECT_EQ(r.status, 0);
  for (const char* opt : {"--config", "--out", "--duration", "--prometheus", "--web", "--view", "--quiet", "--log-level", "--plot-script", "report"}) {
    EXPECT_NE(r.output.find(opt), std::string::npos) << opt;
  }
  r = run("--config /nonexistent.yaml --out " + dir + "/a");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("/nonexistent.yaml"), std::string::npos) << r.output;

  std::ofstream(dir + "/bad.yaml") << "model:\n  urdf: " << gaze::testing::source_dir()
                                   << "/config/armar3_head_6dof.urdf\nmonitor:\n  batch_cycles: 0\n";
  r = run("--config " + dir + "/bad.yaml --out " + dir + "/b");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("monitor.batch_cycles"), std::string::npos) << r.output;

  const std::string cfg = write_config(dir, 5);
  r = run("--config " + cfg);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--out"), std::string::npos) << r.output;
  r = run("--config " + cfg + " --out /proc/gaze_monitor_cannot_be_here");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("/proc/gaze_monitor_cannot_be_here"), std::string::npos) << r.output;
  r = run("--config " + cfg + " --duration -1 --out " + dir + "/c");
  EXPECT_NE(r.status, 0);

  // An existing recording is not overwritten by accident.
  fs::create_directories(dir + "/d");
  std::ofstream(dir + "/d/recording.sqlite") << "precious";
  r = run("--config " + cfg + " --out " + dir + "/d");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--overwrite"), std::string::npos) << r.output;
  EXPECT_EQ(ProcessGroup::read_file(dir + "/d/recording.sqlite"), "precious");

  r = run("report --db " + dir + "/nothing.sqlite --out " + dir + "/e");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("nothing.sqlite"), std::string::npos) << r.output;
  r = run("report --db " + dir + "/d/recording.sqlite --out " + dir + "/e --config " + cfg);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("recording.sqlite"), std::string::npos) << r.output;
}

}  // namespace
