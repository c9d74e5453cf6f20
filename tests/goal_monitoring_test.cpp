// Goal-aware monitoring (docs/MONITORING.md) on one correct goal run of the
// whole system: deploy/launch.sh --goals on the loopback Cyclone
// configuration and DDS domain 85, a static target 0 and a second target 1;
// the script tracks target 1, looks at a point, then relaxes for 14 s. While
// it runs the test scrapes the monitor's /metrics every 250 ms and drives the
// web view in headless Chromium; then:
//   - every shipped alert rule (deploy/prometheus/gaze-alerts.yml), evaluated
//     over the scrapes (tests/support/promql_lite.hpp), stays quiet, while the
//     same rules judged against target 0 (the monitor before goals) and the old
//     GazeControllerNotTracking (RELAXED counted as not tracking) do fire;
//   - the goal metrics say what the head was told, phase by phase, and so do
//     the dashboard's own queries (its "Goal in force" and pointing error panels);
//   - summary.json has the three goals, compared goal by goal with the
//     in-process gaze_sim --goals run of the same script (sim_summary.json);
//   - the web view's header shows the goal's id, mode, state and error, and
//     its event list the goal's events (ids from gazectl's replies).
// Every process is started and stopped by PID, every wait bounded.
#include "support/http.hpp"
#include "support/launcher.hpp"
#include "support/process.hpp"
#include "support/promql_lite.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <map>
#include <set>
#include <cstdio>
#include <thread>

namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using gaze::testing::ProcessGroup;
using nlohmann::json;
namespace promql = gaze::testing::promql;

constexpr int kDomain = 85;
constexpr double kTrackAtS = 4.0, kLookAtS = 8.0, kRelaxAtS = 14.0, kDurationS = 28.0;

std::string modules_dir() { return gaze::testing::source_dir() + "/services/gaze_monitor/web/node_modules"; }
std::string browser_missing() {
  if (std::system("command -v node >/dev/null 2>&1") != 0) return "node not installed (scripts/install-deps.sh)";
  if (!fs::exists("/usr/bin/chromium")) return "chromium not installed (scripts/install-deps.sh)";
  if (!fs::exists(modules_dir() + "/playwright-core/index.mjs")) return "playwright-core not installed (npm ci --prefix services/gaze_monitor/web)";
  return "";
}

json read_json(const std::string& path) {
  std::ifstream in(path);
  return in ? json::parse(in, nullptr, false) : json();
}

std::string search(const std::string& text, const std::string& re) {
  std::smatch m;
  return std::regex_search(text, m, std::regex(re)) ? m[1].str() : std::string();
}

// What the run left for the tests below.
struct GoalRun {
  int status = -1;
  std::string dir, out, log, goals_log;
  std::vector<promql::Scrape> scrapes;  ///< t_s: on the trajectory's clock (the vision gateway's epoch)
  std::string browser_skip;
  json page;  ///< the web driver's result
  bool page_ran = false;
  json summary, sim_summary;
  uint64_t look_at_seq = 0, relax_seq = 0, relax_client = 0;
};

GoalRun& run() {
  static GoalRun r;
  return r;
}

class GoalMonitoring : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    gaze::testing::use_loopback_domain(kDomain);
    GoalRun& r = run();
    r.dir = gaze::testing::test_dir("goal_monitoring");
    r.out = r.dir + "/run";
    const std::string script = r.dir + "/goals.yaml";
    std::ofstream(script) << "targets: [\"point:1.2,-0.4,0.3\"]\n"
                          << "goals:\n"
                          << "  - {at_s: " << kTrackAtS << ", track: 1}\n"
                          << "  - {at_s: " << kLookAtS << ", look_at: [1.0, 0.3, 0.25]}\n"
                          << "  - {at_s: " << kRelaxAtS << ", relax: true}\n";
    r.browser_skip = browser_missing();
    ProcessGroup g;
    const size_t l = g.start("launch.sh",
                             {"/bin/bash", gaze::testing::launcher(), "--duration", std::to_string(kDurationS), "--trajectory",
                              "static", "--goals", script, "--out", r.out, "--overwrite", "--domain", std::to_string(kDomain),
                              "--no-realtime", "--prometheus", "127.0.0.1:0",
                              "--web", r.browser_skip.empty() ? "127.0.0.1:0" : "off"},
                             r.dir + "/launch.log");
    int port = 0;
    double epoch_s = 0.0;
    size_t driver = 0;
    bool driver_started = false;
    const auto end = std::chrono::steady_clock::now() + 150s;
    while (g.alive(l) && std::chrono::steady_clock::now() < end) {
      const std::string log = ProcessGroup::read_file(r.dir + "/launch.log");
      if (port == 0) {
        const std::string p = search(log, "Prometheus metrics: http://127\\.0\\.0\\.1:([0-9]+)/metrics");
        if (!p.empty()) port = std::stoi(p);
      }
      if (epoch_s == 0.0) {
        const std::string e = search(ProcessGroup::read_file(r.out + "/logs/vision_gateway.log"), "source started \\(epoch ([0-9]+) ns\\)");
        if (!e.empty()) epoch_s = std::stod(e) * 1e-9;
      }
      const double now_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
      if (port != 0 && epoch_s != 0.0) {
        const std::string body = gaze::testing::http_body(gaze::testing::http_get(port, "/metrics"));
        if (!body.empty()) r.scrapes.push_back(promql::parse_exposition(body, now_s - epoch_s));
      }
      // The web view from the start (Chromium may take seconds to start on a loaded machine): it
      // waits for the look-at goal to be reached, then for the relax.
      const std::string url = search(log, "Live web view: (http://127\\.0\\.0\\.1:[0-9]+/)");
      if (!driver_started && r.browser_skip.empty() && !url.empty()) {
        driver = g.start("driver", {"/usr/bin/env", "node", gaze::testing::source_dir() + "/tests/web_view_goals_driver.mjs",
                                    modules_dir(), url, r.dir},
                         r.dir + "/driver.log");
        driver_started = true;
      }
      std::this_thread::sleep_for(250ms);
    }
    const int st = g.wait(l, 5000ms);
    r.status = st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    if (driver_started) {
      const int ds = g.wait(driver, 30000ms);
      const std::string dl = ProcessGroup::read_file(r.dir + "/driver.log");
      const size_t brace = dl.rfind("\n{");
      r.page = json::parse(dl.substr(brace == std::string::npos ? 0 : brace + 1), nullptr, false);
      r.page_ran = ds != -1 && WIFEXITED(ds) && WEXITSTATUS(ds) == 0 && !r.page.is_discarded();
    }
    r.log = ProcessGroup::read_file(r.dir + "/launch.log");
    r.goals_log = ProcessGroup::read_file(r.out + "/logs/goals.log");
    r.summary = read_json(r.out + "/summary.json");
    r.sim_summary = read_json(r.out + "/sim_summary.json");
    // The goal ids from gazectl's own replies (an independent record of what was sent).
    const std::regex accepted("(look-at|relax)[^\\n]*exit 0: goal ([0-9]+) of client ([0-9]+) accepted");
    for (auto it = std::sregex_iterator(r.goals_log.begin(), r.goals_log.end(), accepted); it != std::sregex_iterator(); ++it) {
      if ((*it)[1] == "look-at") r.look_at_seq = std::stoull((*it)[2]);
      if ((*it)[1] == "relax") {
        r.relax_seq = std::stoull((*it)[2]);
        r.relax_client = std::stoull((*it)[3]);
      }
    }
  }
  void SetUp() override {
    ASSERT_EQ(run().status, 0) << run().log;
    ASSERT_NE(run().look_at_seq, 0u) << run().goals_log;
    ASSERT_NE(run().relax_seq, 0u) << run().goals_log;
  }
};

// The value of one series at each scrape within [from_s, to_s] of the trajectory's clock.
std::vector<double> values(const std::string& name, const promql::Labels& labels, double from_s, double to_s) {
  std::vector<double> v;
  for (const promql::Scrape& s : run().scrapes) {
    if (s.t_s < from_s || s.t_s > to_s) continue;
    const auto it = s.samples.find(promql::Series{name, labels});
    v.push_back(it == s.samples.end() ? std::nan("missing") : it->second);
  }
  return v;
}

void ShippedAlertsStayQuietOnACorrectGoalRun() {
  const GoalRun& r = run();
  ASSERT_GE(r.scrapes.size(), 60u) << "too few scrapes of /metrics";
  EXPECT_GE(r.scrapes.back().t_s, kDurationS - 3.0) << "the scrapes do not cover the run";
  const promql::Evaluator ev(r.scrapes);
  const YAML::Node rules = YAML::LoadFile(gaze::testing::source_dir() + "/deploy/prometheus/gaze-alerts.yml");
  std::map<std::string, std::pair<std::string, double>> alerts;  // name -> (expr, for [s])
  for (const YAML::Node& group : rules["groups"]) {
    for (const YAML::Node& rule : group["rules"]) {
      const std::string f = rule["for"] ? rule["for"].as<std::string>() : "0s";
      const double for_s = std::stod(f) * (f.back() == 'm' ? 60.0 : f.back() == 'h' ? 3600.0 : 1.0);
      alerts[rule["alert"].as<std::string>()] = {rule["expr"].as<std::string>(), for_s};
    }
  }
  ASSERT_GE(alerts.size(), 6u);
  for (const auto& [name, rule] : alerts) {
    double at = 0.0;
    promql::Labels which;
    EXPECT_FALSE(ev.fires(rule.first, rule.second, &at, &which))
        << name << " (" << rule.first << ", for " << rule.second << " s) fires at t = " << at << " s on a correct goal run"
        << (which.empty() ? "" : ", series " + which.begin()->first + "=" + which.begin()->second);
  }
  // The same rules as they were before goals (the monitor judged target 0, RELAXED was not tracking): they fire.
  const auto& high = alerts.at("GazePointingErrorHigh");
  EXPECT_TRUE(ev.fires(std::regex_replace(high.first, std::regex("gaze_pointing_error_degrees"),
                                          "gaze_target0_pointing_error_degrees"),
                       high.second))
      << "judged against target 0 the goal run must look wrong (the test could not catch the old monitor)";
  EXPECT_TRUE(ev.fires("max by (controller_id) (gaze_controller_status{state=~\"TRACKING|FIXATING\"}) == 0",
                       alerts.at("GazeControllerNotTracking").second))
      << "14 s of RELAX: the old rule fires (the test could not catch it)";
}

// A phase of the run, away from its switch (the first 2 s after a goal: the movement and the sending delay).
struct Phase {
  const char* mode;
  const char* state;
  double from_s, to_s;
};

void GoalMetricsSayWhatTheHeadWasTold() {
  for (const Phase& p : {Phase{"TRACK_TARGET", "TRACKING", kTrackAtS + 2.0, kLookAtS - 0.1},
                         Phase{"LOOK_AT_POINT", "REACHED", kLookAtS + 2.0, kRelaxAtS - 0.1},
                         Phase{"RELAX", "RELAXED", kRelaxAtS + 2.0, kDurationS - 1.0}}) {
    SCOPED_TRACE(p.mode);
    const auto mode = values("gaze_goal_mode", {{"mode", p.mode}}, p.from_s, p.to_s);
    const auto state = values("gaze_goal_state", {{"state", p.state}}, p.from_s, p.to_s);
    const auto err = values("gaze_pointing_error_degrees", {}, p.from_s, p.to_s);
    const auto err0 = values("gaze_target0_pointing_error_degrees", {}, p.from_s, p.to_s);
    ASSERT_GE(mode.size(), 4u);
    for (size_t i = 0; i < mode.size(); ++i) {
      EXPECT_EQ(mode[i], 1.0) << i;
      EXPECT_EQ(state[i], 1.0) << i;
      // Target 0 is 31 deg from target 1 and 7 deg from the point, seen from the head.
      EXPECT_GT(err0[i], 5.0) << i;
      if (std::string(p.mode) == "RELAX") {
        EXPECT_TRUE(std::isnan(err[i])) << i << ": RELAX is not judged, got " << err[i];
      } else {
        EXPECT_LT(err[i], 1.0) << i << ": the head is on its goal";
      }
    }
  }
  // The dashboard's own queries (deploy/grafana/gaze-dashboard.json): its "Goal in force" panel names
  // the phase's mode and state, its pointing error panel (first query) reads the goal's error.
  const json dash = read_json(gaze::testing::source_dir() + "/deploy/grafana/gaze-dashboard.json");
  std::map<std::string, std::vector<std::string>> panel_exprs;
  for (const json& panel : dash["panels"]) {
    for (const json& t : panel.value("targets", json::array())) panel_exprs[panel.value("title", "")].push_back(t.value("expr", ""));
  }
  const auto& goal_panel = panel_exprs["Goal in force"];
  const auto& error_panel = panel_exprs["Pointing error (goal in force)"];
  ASSERT_EQ(goal_panel.size(), 2u) << "the dashboard's Goal in force panel: mode and state";
  ASSERT_FALSE(error_panel.empty());
  const promql::Evaluator ev(run().scrapes);
  for (const Phase& p : {Phase{"TRACK_TARGET", "TRACKING", kTrackAtS + 2.0, kLookAtS - 0.1},
                         Phase{"LOOK_AT_POINT", "REACHED", kLookAtS + 2.0, kRelaxAtS - 0.1},
                         Phase{"RELAX", "RELAXED", kRelaxAtS + 2.0, kDurationS - 1.0}}) {
    SCOPED_TRACE(std::string("dashboard, ") + p.mode);
    for (size_t i = 0; i < run().scrapes.size(); ++i) {
      const double t = run().scrapes[i].t_s;
      if (t < p.from_s || t > p.to_s) continue;
      const promql::Vector mode = ev.eval(goal_panel[0], i), state = ev.eval(goal_panel[1], i);
      ASSERT_EQ(mode.size(), 1u) << goal_panel[0] << " at " << t;
      ASSERT_EQ(state.size(), 1u) << goal_panel[1] << " at " << t;
      EXPECT_EQ(mode.begin()->first.at("mode"), p.mode) << t;
      EXPECT_EQ(state.begin()->first.at("state"), p.state) << t;
      const promql::Vector err = ev.eval(error_panel[0], i);
      ASSERT_EQ(err.size(), 1u);
      if (std::string(p.mode) != "RELAX") {
        EXPECT_LT(err.begin()->second, 1.0) << error_panel[0] << " at " << t;
      }
    }
  }
  const auto client = values("gaze_goal_client_id", {}, kRelaxAtS + 2.0, kDurationS - 1.0);
  ASSERT_FALSE(client.empty());
  EXPECT_EQ(client.back(), static_cast<double>(run().relax_client));
  const auto seq = values("gaze_goal_seq", {}, kRelaxAtS + 2.0, kDurationS - 1.0);
  EXPECT_EQ(seq.back(), static_cast<double>(run().relax_seq));
}

void SummaryHasTheGoalsAndMatchesTheInProcessRun() {
  const json& d = run().summary;
  const json& s = run().sim_summary;
  ASSERT_TRUE(d.contains("goals")) << d.dump(1);
  ASSERT_TRUE(s.contains("goals")) << s.dump(1);
  ASSERT_EQ(d["goals"].size(), 3u) << d["goals"].dump(1);
  ASSERT_EQ(s["goals"].size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    const json& a = d["goals"][k];
    const json& b = s["goals"][k];
    EXPECT_EQ(a["mode"], b["mode"]);
    EXPECT_TRUE(a["accepted"].get<bool>());
    EXPECT_EQ(a["reached"], b["reached"]);
    // Sent by gazectl at its at_s (plus the client's start-up: 0.15-0.7 s measured), on the same clock.
    EXPECT_NEAR(a["t_sent_s"].get<double>(), b["t_sent_s"].get<double>(), 1.0);
    if (k < 2) {
      EXPECT_TRUE(a["reached"].get<bool>());
      EXPECT_LT(a["final_error_deg"].get<double>(), 0.5);
      EXPECT_NEAR(a["time_to_reach_s"].get<double>(), b["time_to_reach_s"].get<double>(), 0.5);
    } else {
      EXPECT_TRUE(a["final_error_deg"].is_null()) << "RELAX has no error";
    }
  }
  const double rms = d["pointing_error_deg"]["rms"], sim_rms = s["pointing_error_deg"]["rms"];
  const double rms0 = d["target0_pointing_error_deg"]["rms"], sim_rms0 = s["target0_pointing_error_deg"]["rms"];
  EXPECT_NEAR(rms, sim_rms, 0.3 * sim_rms + 0.5) << "pointing error against the goal in force";
  EXPECT_NEAR(rms0, sim_rms0, 0.1 * sim_rms0 + 0.5) << "against target 0";
  EXPECT_LT(rms, 0.6 * rms0) << "the goal run judged against its goals, not target 0";
  EXPECT_NE(run().log.find("goal 3 RELAX"), std::string::npos) << run().log;
  EXPECT_NE(run().log.find("target 0 pointing error rms"), std::string::npos) << run().log;
}

void WebViewShowsTheGoalAndItsEvents() {
  if (!run().browser_skip.empty()) {
    std::printf("web view not checked: %s\n", run().browser_skip.c_str());
    return;
  }
  const json& p = run().page;
  ASSERT_TRUE(run().page_ran) << ProcessGroup::read_file(run().dir + "/driver.log");
  EXPECT_EQ(p["console_errors"], json::array());
  EXPECT_EQ(p["page_errors"], json::array());
  ASSERT_TRUE(p["look_at_seen"].get<bool>()) << p.dump(1);
  const json& h = p["look_at"];
  EXPECT_NE(h["goal_id"].get<std::string>().find(std::to_string(run().look_at_seq)), std::string::npos) << h;
  EXPECT_EQ(h["status"], "FIXATING");
  const double err = std::stod(h["error"].get<std::string>()), err0 = std::stod(h["target0_error"].get<std::string>());
  EXPECT_LT(err, 1.0) << h;
  EXPECT_GT(err0, 5.0) << h;
  ASSERT_TRUE(p["relax_seen"].get<bool>()) << p.dump(1);
  EXPECT_EQ(p["relax"]["error"], "n/a (relaxed)");
  EXPECT_NE(p["relax"]["goal_id"].get<std::string>().find(std::to_string(run().relax_seq)), std::string::npos);
  std::set<std::string> of_look_at;
  for (const json& e : p["events"]) {
    if (e["goal"] == std::to_string(run().look_at_seq)) of_look_at.insert(e["type"].get<std::string>());
  }
  for (const char* type : {"GOAL_ACCEPTED", "MOTION_DONE", "GOAL_PREEMPTED"}) {
    EXPECT_TRUE(of_look_at.count(type)) << type << " of the look-at goal missing from the event list: " << p["events"];
  }
}

// One run of the system, four judgements of it (one test: CTest runs each
// test in its own process, and each would need its own 40 s run).
TEST_F(GoalMonitoring, ACorrectGoalRunIsJudgedAgainstItsGoals) {
  {
    SCOPED_TRACE("alerts");
    ShippedAlertsStayQuietOnACorrectGoalRun();
  }
  {
    SCOPED_TRACE("metrics");
    GoalMetricsSayWhatTheHeadWasTold();
  }
  {
    SCOPED_TRACE("summary");
    SummaryHasTheGoalsAndMatchesTheInProcessRun();
  }
  {
    SCOPED_TRACE("web view");
    WebViewShowsTheGoalAndItsEvents();
  }
}

// A goal script the launcher cannot use stops it before any service starts,
// with status 2 and a message naming the file (and the entry, from gaze_sim).
TEST(GoalMonitoringArguments, ABadGoalScriptStopsTheLauncherWithStatus2) {
  gaze::testing::use_loopback_domain(kDomain);
  const std::string dir = gaze::testing::test_dir("goal_monitoring_args");
  std::ofstream(dir + "/broken.yaml") << "goals: [\n";
  std::ofstream(dir + "/unknown.yaml") << "goals:\n  - {at_s: 1.0, lookat: [1.0, 0.0, 0.0]}\n";
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--goals", dir + "/missing.yaml"}, "missing.yaml': no such file"},
      {{"--goals", dir + "/broken.yaml"}, "broken.yaml': not a goal script"},
      {{"--goals", dir + "/unknown.yaml"}, "goals[0].lookat: unknown key"},
      {{"--goals", dir + "/unknown.yaml", "--extra-target", "point:1,0,0"}, "drop --extra-target"},
  };
  for (const auto& [args, message] : cases) {
    std::vector<std::string> a = args;
    a.insert(a.end(), {"--out", dir + "/out", "--overwrite", "--domain", std::to_string(kDomain), "--no-realtime"});
    const gaze::testing::LaunchResult r = gaze::testing::launch(a, dir + "/launch.log", 60s);
    EXPECT_EQ(r.status, 2) << r.log;
    EXPECT_NE(r.log.find(message), std::string::npos) << message << "\n" << r.log;
    EXPECT_EQ(r.log.find("started servo_gateway"), std::string::npos) << "a service started: " << r.log;
  }
}

}  // namespace
