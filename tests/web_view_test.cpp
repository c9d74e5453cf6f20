// gaze_monitor's web view (docs/RECORDING.md, "Live web view") in headless
// Chromium: the four real services on the loopback Cyclone configuration and
// DDS domain 47, the monitor serving the page on a free port of 127.0.0.1,
// driven by tests/web_view_driver.mjs (playwright-core from npm, Debian's
// /usr/bin/chromium). Every process is started and stopped by PID, every wait
// is bounded; the screenshots stay in build/test-output/web_view_*.
//   - the page loads with no console error, no page error and no request
//     beyond the monitor itself; its data updates between two screenshots
//     (cycle counter, latest cycle time and the PNGs differ);
//   - after kill -9 of the vision gateway the same page shows it down within
//     LiveView::kDownAfterS + 2 s, the other services still up;
//   - the API answers JSON with the joints' limits and a bounded ring;
//   - a port already taken stops the monitor with status 2 and a message;
//   - gaze_monitor --view DIR shows that finished recording without DDS.
// Skipped (with the reason) only where node, the npm modules or chromium are
// missing: scripts/install-deps.sh installs all three.
#include "support/http.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using gaze::testing::ProcessGroup;
using nlohmann::json;

constexpr int kDomain = 47;
constexpr double kDownAfterS = 2.5;  // LiveView::kDownAfterS

std::string bin(const std::string& exe) { return std::string(GAZE_BIN_DIR) + "/" + exe; }
std::string modules_dir() { return gaze::testing::source_dir() + "/services/gaze_monitor/web/node_modules"; }
std::string driver() { return gaze::testing::source_dir() + "/tests/web_view_driver.mjs"; }

std::string missing_tools() {
  if (std::system("command -v node >/dev/null 2>&1") != 0) return "node not installed (scripts/install-deps.sh)";
  if (!fs::exists("/usr/bin/chromium")) return "chromium not installed (scripts/install-deps.sh: apt-get install chromium)";
  if (!fs::exists(modules_dir() + "/playwright-core/index.mjs")) {
    return "playwright-core not installed (scripts/install-deps.sh: npm ci --prefix services/gaze_monitor/web)";
  }
  return "";
}

// The URL the monitor printed ("web view: http://127.0.0.1:PORT/"), up to `timeout`.
std::string wait_url(ProcessGroup& g, size_t i, const std::string& log, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  const std::regex re("web view: (http://127\\.0\\.0\\.1:[1-9][0-9]*/)");
  while (std::chrono::steady_clock::now() < end) {
    std::smatch m;
    const std::string text = ProcessGroup::read_file(log);
    if (std::regex_search(text, m, re)) return m[1];
    if (!g.alive(i)) return "";
    std::this_thread::sleep_for(50ms);
  }
  return "";
}

// GET path from 127.0.0.1:port; the body ("" on failure).
std::string http_get(int port, const std::string& path) {
  return gaze::testing::http_body(gaze::testing::http_get(port, path));
}

int port_of(const std::string& url) { return std::stoi(url.substr(url.rfind(':') + 1)); }

struct DriverResult {
  bool ran = false;
  json j;
  std::string log;
};

// Runs the driver to its end (bounded); with `kill` (the live case) kills
// that child with SIGKILL once the driver is ready, and writes the time.
DriverResult drive(ProcessGroup& g, const std::string& url, const std::string& dir, const std::string& service,
                   size_t victim, bool kill) {
  std::vector<std::string> argv = {"/usr/bin/env", "node", driver(), modules_dir(), url, dir};
  if (kill) argv.push_back(service);
  const size_t d = g.start("driver", argv, dir + "/driver.log");
  const auto end = std::chrono::steady_clock::now() + 90s;
  bool killed = false;
  while (g.alive(d) && std::chrono::steady_clock::now() < end) {
    if (kill && !killed && fs::exists(dir + "/ready-to-kill")) {
      const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
      g.signal(victim, SIGKILL);
      std::ofstream(dir + "/killed.tmp") << ms;
      fs::rename(dir + "/killed.tmp", dir + "/killed");
      killed = true;
    }
    std::this_thread::sleep_for(20ms);
  }
  DriverResult r;
  r.log = ProcessGroup::read_file(dir + "/driver.log");
  const int st = g.stop(d, 2s);
  r.ran = st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0;
  const size_t brace = r.log.rfind("\n{");
  const std::string line = r.log.substr(brace == std::string::npos ? 0 : brace + 1);
  r.j = json::parse(line, nullptr, false);
  if (r.j.is_discarded()) r.ran = false;
  return r;
}

std::string file_bytes(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

struct System {
  size_t servo, ctl, mon, vis;
};

// The four services, the simulated camera on figure8 for duration_s; the
// monitor with monitor_args after --out DIR/rec.
System start_system(ProcessGroup& g, const std::string& dir, const std::vector<std::string>& monitor_args,
                    double duration_s) {
  System s{};
  s.servo = g.start("servo_gateway", {bin("servo_gateway"), "--no-realtime"}, dir + "/servo_gateway.log");
  s.ctl = g.start("gaze_controller", {bin("gaze_controller"), "--no-realtime"}, dir + "/gaze_controller.log");
  std::vector<std::string> m = {bin("gaze_monitor"), "--out", dir + "/rec", "--prometheus", "off", "--plot-script", "",
                                "--overwrite"};
  m.insert(m.end(), monitor_args.begin(), monitor_args.end());
  s.mon = g.start("gaze_monitor", m, dir + "/gaze_monitor.log");
  s.vis = g.start("vision_gateway",
                  {bin("vision_gateway"), "--source", "sim", "--trajectory", "figure8", "--min-readers", "2", "--duration",
                   std::to_string(duration_s)},
                  dir + "/vision_gateway.log");
  return s;
}

class WebView : public ::testing::Test {
 protected:
  void SetUp() override {
    if (const std::string why = missing_tools(); !why.empty()) GTEST_SKIP() << why;
    gaze::testing::use_loopback_domain(kDomain);
  }
  void TearDown() override {
    EXPECT_TRUE(gaze::testing::wait_none_left(kDomain, 5000ms).empty()) << "processes left behind";
  }
};

TEST_F(WebView, LiveDataUpdatesAndAKilledServiceShowsDown) {
  const std::string dir = gaze::testing::test_dir("web_view_live");
  ProcessGroup g;
  const System sys = start_system(g, dir, {"--web", "127.0.0.1:0"}, 120.0);
  const size_t servo = sys.servo, ctl = sys.ctl, mon = sys.mon, vis = sys.vis;
  const std::string url = wait_url(g, mon, dir + "/gaze_monitor.log", 10s);
  ASSERT_FALSE(url.empty()) << ProcessGroup::read_file(dir + "/gaze_monitor.log");

  // The API: the static description and a state with cycles once the system runs.
  const json info = json::parse(http_get(port_of(url), "/api/info"), nullptr, false);
  ASSERT_FALSE(info.is_discarded());
  EXPECT_EQ(info["mode"], "live");
  ASSERT_EQ(info["joints"].size(), 6u);
  EXPECT_NEAR(info["joints"][0]["min_deg"].get<double>(), -45.0, 1e-6);
  EXPECT_EQ(info["capacity"].get<int>(), static_cast<int>(60.0 / 0.030) + 1) << "monitor.web_history_s / T + 1";
  EXPECT_NE(http_get(port_of(url), "/").find("uPlot.iife.min.js"), std::string::npos);
  EXPECT_NE(http_get(port_of(url), "/uPlot.iife.min.js").find("uPlot"), std::string::npos);
  EXPECT_EQ(http_get(port_of(url), "/../CMakeLists.txt").find("project("), std::string::npos);

  const DriverResult r = drive(g, url, dir, "vision_gateway", vis, true);
  ASSERT_TRUE(r.ran) << r.log;
  const json& j = r.j;
  EXPECT_TRUE(j["console_errors"].empty()) << j.dump(2);
  EXPECT_TRUE(j["page_errors"].empty()) << j.dump(2);
  EXPECT_TRUE(j["external_requests"].empty()) << j.dump(2);
  EXPECT_TRUE(j["failed_requests"].empty()) << j.dump(2);
  // Data updates between the two screenshots.
  EXPECT_GT(j["second"]["last_seq"].get<int64_t>(), j["first"]["last_seq"].get<int64_t>()) << j.dump(2);
  EXPECT_NE(j["second"]["cycles_total"], j["first"]["cycles_total"]) << j.dump(2);
  EXPECT_NE(j["second"]["latest_time"], j["first"]["latest_time"]) << j.dump(2);
  EXPECT_EQ(j["second"]["joints"].get<int>(), 6);
  EXPECT_GE(j["second"]["canvases"].get<int>(), 4) << "four uPlot charts";
  EXPECT_TRUE(j["second"]["time_ordered"].get<bool>()) << "cycles finished late (no apply) are put in time order";
  EXPECT_TRUE(j["after_kill"]["time_ordered"].get<bool>());
  EXPECT_NE(file_bytes(dir + "/first.png"), file_bytes(dir + "/second.png")) << "the two screenshots are identical";
  for (const char* s : {"servo_gateway", "gaze_controller", "vision_gateway", "gaze_monitor"}) {
    EXPECT_EQ(j["second"]["health"].value(s, ""), "up") << s << ": " << j.dump(2);
  }
  // kill -9 of the vision gateway: shown down within the bound, on the same page.
  EXPECT_TRUE(j["service_up_before"].get<bool>()) << j.dump(2);
  ASSERT_FALSE(j["down_after_ms"].is_null()) << "vision_gateway never shown down: " << j.dump(2);
  EXPECT_LE(j["down_after_ms"].get<double>(), (kDownAfterS + 2.0) * 1000.0) << j.dump(2);
  EXPECT_EQ(j["after_kill"]["health"].value("servo_gateway", ""), "up") << j.dump(2);
  EXPECT_EQ(j["after_kill"]["health"].value("gaze_controller", ""), "up") << j.dump(2);
  std::printf("vision_gateway shown down %.0f ms after kill -9\n", j["down_after_ms"].get<double>());

  EXPECT_TRUE(g.alive(mon)) << "the monitor must outlive the vision gateway";
  EXPECT_EQ(g.stop(mon, 30s), 0) << ProcessGroup::read_file(dir + "/gaze_monitor.log");
  g.stop(ctl, 5s);
  g.stop(servo, 5s);
}

TEST_F(WebView, APortAlreadyTakenStopsTheMonitorWithStatus2) {
  const std::string dir = gaze::testing::test_dir("web_view_port_taken");
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(listen(fd, 1), 0);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  const std::string address = "127.0.0.1:" + std::to_string(ntohs(a.sin_port));
  ProcessGroup g;
  const size_t mon = g.start("gaze_monitor",
                             {bin("gaze_monitor"), "--out", dir + "/rec", "--prometheus", "off", "--web", address,
                              "--plot-script", ""},
                             dir + "/gaze_monitor.log");
  const int st = g.wait(mon, 15s);
  close(fd);
  const std::string log = ProcessGroup::read_file(dir + "/gaze_monitor.log");
  EXPECT_TRUE(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 2) << st << "\n" << log;
  EXPECT_NE(log.find("web view: cannot listen on " + address), std::string::npos) << log;
}

TEST_F(WebView, AFinishedRecordingIsShownWithoutDds) {
  // A short run of the four services, recorded; then --view on it, with no
  // DDS process left: the page shows its cycles, services and events.
  const std::string dir = gaze::testing::test_dir("web_view_recording");
  {
    ProcessGroup g;
    const System sys = start_system(g, dir, {"--web", "off", "--stop-at-run-end", "--quiet"}, 4.0);
    const size_t servo = sys.servo, ctl = sys.ctl, mon = sys.mon, vis = sys.vis;
    EXPECT_NE(g.wait(vis, 60s), -1);
    EXPECT_EQ(g.wait(mon, 30s), 0) << ProcessGroup::read_file(dir + "/gaze_monitor.log");
    g.stop(ctl, 5s);
    g.stop(servo, 5s);
  }
  ASSERT_TRUE(fs::exists(dir + "/rec/recording.sqlite"));
  ASSERT_TRUE(gaze::testing::wait_none_left(kDomain, 5000ms).empty());

  ProcessGroup g;
  const size_t view = g.start("gaze_monitor --view",
                              {bin("gaze_monitor"), "--view", dir + "/rec", "--web", "127.0.0.1:0", "--duration", "120"},
                              dir + "/view.log");
  const std::string url = wait_url(g, view, dir + "/view.log", 10s);
  ASSERT_FALSE(url.empty()) << ProcessGroup::read_file(dir + "/view.log");
  const json state = json::parse(http_get(port_of(url), "/api/state?since=0"), nullptr, false);
  ASSERT_FALSE(state.is_discarded());
  EXPECT_EQ(state["mode"], "recording");
  EXPECT_GT(state["cycles"]["t"].size(), 60u) << "about 4 s of 30 ms cycles";
  EXPECT_EQ(state["cycles"]["q_deg"].size(), 6u);

  const DriverResult r = drive(g, url, dir, "", 0, false);
  ASSERT_TRUE(r.ran) << r.log;
  const json& j = r.j;
  EXPECT_TRUE(j["console_errors"].empty()) << j.dump(2);
  EXPECT_TRUE(j["page_errors"].empty()) << j.dump(2);
  EXPECT_TRUE(j["external_requests"].empty()) << j.dump(2);
  EXPECT_EQ(j["second"]["mode"], "finished recording") << j.dump(2);
  EXPECT_EQ(j["second"]["last_seq"].get<size_t>(), state["cycles"]["t"].size()) << j.dump(2);
  EXPECT_NE(j["second"]["latest_time"], "-") << j.dump(2);
  // The vision gateway ended the run: shown stopped, not up.
  EXPECT_EQ(j["second"]["health"].value("vision_gateway", ""), "stopped") << j.dump(2);
  EXPECT_TRUE(j["second"]["health"].contains("gaze_controller")) << j.dump(2);
  EXPECT_EQ(g.stop(view, 5s), 0) << ProcessGroup::read_file(dir + "/view.log");
}

}  // namespace
