// The distributed system on the robot network, built in network namespaces
// by tests/netns/robot-net.sh: three computers (gaze-ID-vision, -control,
// -servo; 10.77.0.11/.12/.13 on a bridge that lives in a fourth namespace),
// each service run with `ip netns exec` on deploy/cyclonedds-robot-plain.xml
// (unicast discovery to the three peers, interface gaze0). Faults of the
// network are injected with nftables inside one namespace: random loss
// (numgen), full and one-way partitions of one computer (one longer than the
// participant lease), then healing; and added delay with tap_delay, a
// user-space forwarder between two TAP devices in the bridge namespace
// (tests/netns/tap_delay.cpp: this kernel has no netem).
//
// Judged from two gaze_monitor recordings (docs/RECORDING.md): one on the
// control computer (cycles: pointing error, latency chain, status) and one
// on the servo computer (joint_states and servo_applies, which keep arriving
// there whichever computer is cut off). Results are printed and appended to
// build/test-output/netns/results.txt; docs/NETWORK.md has the figures.
//
// Root only (ip netns, nftables): skipped otherwise. Nothing touches the
// root namespace's network; every process started is stopped by PID and the
// namespaces removed when a test ends, whatever happens (and the leftovers
// of a test process that was killed are removed by the next run).
#include "gaze/config.hpp"
#include "gaze/make_trajectory.hpp"
#include "support/process.hpp"
#include "support/recording_db.hpp"
#include "support/stall_budget.hpp"
#include "support/stall_slack.hpp"
#include "support/stop_analysis.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <dirent.h>
#include <fstream>
#include <optional>
#include <regex>
#include <tuple>

namespace gaze {
namespace {

using namespace std::chrono_literals;

constexpr int kDomain = 85;
const char* const kNodes[] = {"vision", "control", "servo"};
// The stall budget of the rms checks (tests/support/stall_budget.hpp): a
// machine stall up to the deadline margin leaves them tight; one up to
// 100 ms widens them once (at most 1.3 deg over 8 s: stall_slack.hpp); a
// larger one, or two, makes the try inconclusive.
constexpr double kNetStallCapMs = 100.0;
double stall_margin_ms(const GazeConfig& cfg) { return (cfg.services.dds.deadline_margin - 1.0) * cfg.control_period_s * 1e3; }

std::string bin(const std::string& exe) { return std::string(GAZE_BIN_DIR) + "/" + exe; }
std::string script() { return testing::source_dir() + "/tests/netns/robot-net.sh"; }

int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);  // the clock of dds_time(), which stamps every sample
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

int run(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/// Why this test cannot run here, or "" when it can.
std::string cannot_run() {
  if (geteuid() != 0) return "not root (network namespaces and nftables need root)";
  if (run("ip netns list >/dev/null 2>&1") != 0) return "`ip netns` is not available";
  if (run("command -v nft >/dev/null 2>&1") != 0) return "nft (nftables) is not installed";
  return "";
}

/// Removes the networks of earlier test processes that were killed before
/// they could clean up (namespaces gaze-n<PID>x<K>-* whose PID is gone).
void remove_leftovers() {
  FILE* p = popen("ip netns list 2>/dev/null", "r");
  if (!p) return;
  char line[256];
  std::vector<std::string> ids;
  const std::regex re("^gaze-(n([0-9]+)x[0-9]+)-(vision|control|servo|bridge)\\b");
  while (std::fgets(line, sizeof line, p)) {
    std::cmatch m;
    if (std::regex_search(line, m, re)) {
      const pid_t pid = static_cast<pid_t>(std::stol(m[2].str()));
      if (pid != getpid() && kill(pid, 0) != 0 && errno == ESRCH) ids.push_back(m[1].str());
    }
  }
  pclose(p);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (const std::string& id : ids) run("GAZE_NETNS_ID=" + id + " '" + script() + "' down >/dev/null 2>&1");
}

/// One robot network: up in the constructor, down in the destructor.
class RobotNet {
 public:
  RobotNet() {
    static int k = 0;
    id = "n" + std::to_string(getpid()) + "x" + std::to_string(++k);
    remove_leftovers();
    ok = net("up") == 0;
  }
  ~RobotNet() { net("down"); }
  int net(const std::string& args) const { return run(command(args)); }
  /// Runs the script; its stdout (the forwarder's counters when a delay is
  /// removed), its exit status in *rc.
  std::string net_out(const std::string& args, int* rc = nullptr) const {
    std::string out;
    int st = -1;
    if (FILE* p = popen(command(args).c_str(), "r")) {
      char buf[512];
      while (std::fgets(buf, sizeof buf, p)) out += buf;
      st = pclose(p);
    }
    if (rc) *rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    // One line: "robot-net: NODE: tap_delay: X" lines joined by "; ".
    out = std::regex_replace(out, std::regex("robot-net: [a-z]+: tap_delay: "), "");
    while (!out.empty() && out.back() == '\n') out.pop_back();
    return std::regex_replace(out, std::regex("\n"), "; ");
  }
  std::string command(const std::string& args) const {
    return "GAZE_TAP_DELAY='" + bin("tap_delay") + "' GAZE_NETNS_ID=" + id + " '" + script() + "' " + args;
  }
  std::string ns(const std::string& node) const { return "gaze-" + id + "-" + node; }
  std::string id;
  bool ok = false;
};

/// Read-only view of a monitor's recording, read while the monitor writes
/// (WAL): a query waits up to 2 s for the lock, and one on a table the
/// monitor has not created yet gives no rows.
struct Db : testing::RecordingDb {
  explicit Db(const std::string& path) : RecordingDb(path, {.busy_timeout_ms = 2000, .report_errors = false}) {}
};

double percentile(std::vector<double> v, double p) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size() - 1) + 0.5))];
}

/// The owner's cycles of the control computer's monitor in [t0, t1).
struct Window {
  long cycles = 0, tracking = 0, applied = 0;
  double rms_deg = NAN, p50_deg = NAN, p95_deg = NAN, max_deg = NAN;
  double cap_to_cmd_p50 = NAN, cap_to_cmd_p99 = NAN;  // capture -> command (new observations)
  double pub_to_rx_p50 = NAN, pub_to_rx_p99 = NAN;    // vision publish -> controller receive
  double cmd_to_servo_p50 = NAN, cmd_to_servo_p99 = NAN;
  std::string str() const {
    char b[512];
    std::snprintf(b, sizeof b,
                  "cycles %ld (TRACKING %.1f %%, applied %.1f %%); pointing error rms %.3f deg, p50 %.3f, p95 %.3f, max %.3f; "
                  "capture->command p50 %.1f ms p99 %.1f; vision->controller p50 %.2f ms p99 %.2f; command->servo apply p50 %.2f ms p99 %.2f",
                  cycles, 100.0 * static_cast<double>(tracking) / static_cast<double>(std::max(1L, cycles)),
                  100.0 * static_cast<double>(applied) / static_cast<double>(std::max(1L, cycles)), rms_deg, p50_deg, p95_deg, max_deg, cap_to_cmd_p50,
                  cap_to_cmd_p99, pub_to_rx_p50, pub_to_rx_p99, cmd_to_servo_p50, cmd_to_servo_p99);
    return b;
  }
};

Window window(Db& db, int64_t t0, int64_t t1) {
  Window w;
  const auto r = db.rows("SELECT status, apply_result, pointing_error_deg, observation_is_new, capture_to_command_ms, "
                         "publish_to_receive_ms, command_to_servo_ms FROM cycles WHERE owner = 1 AND cycle_time_ns >= " +
                         std::to_string(t0) + " AND cycle_time_ns < " + std::to_string(t1));
  std::vector<double> err, c2c, p2r, c2s;
  double sq = 0;
  long n_err = 0;
  for (const auto& x : r) {
    ++w.cycles;
    if (x[0] == 1) ++w.tracking;
    if (x[1] == 0 || x[1] == 1) ++w.applied;
    if (!std::isnan(x[2])) {
      err.push_back(x[2]);
      sq += x[2] * x[2];
      ++n_err;
    }
    if (x[3] == 1) {
      c2c.push_back(x[4]);
      p2r.push_back(x[5]);
    }
    c2s.push_back(x[6]);
  }
  if (n_err > 0) {
    w.rms_deg = std::sqrt(sq / static_cast<double>(n_err));
    w.p50_deg = percentile(err, 0.5);
    w.p95_deg = percentile(err, 0.95);
    w.max_deg = percentile(err, 1.0);
  }
  w.cap_to_cmd_p50 = percentile(c2c, 0.5);
  w.cap_to_cmd_p99 = percentile(c2c, 0.99);
  w.pub_to_rx_p50 = percentile(p2r, 0.5);
  w.pub_to_rx_p99 = percentile(p2r, 0.99);
  w.cmd_to_servo_p50 = percentile(c2s, 0.5);
  w.cmd_to_servo_p99 = percentile(c2s, 0.99);
  return w;
}

/// The four services on the three computers, plus a second monitor on the
/// servo computer (the observer of the head when a partition cuts it off).
class NetRig {
 public:
  explicit NetRig(const std::string& name) : dir(testing::test_dir("netns/" + name)), name_(name) {
    cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  }
  ~NetRig() {
    procs.stop_all(5s);  // before the network goes (net_ is destroyed after procs)
  }

  /// Starts argv on `node` with the robot-network Cyclone configuration.
  size_t start(const std::string& node, const std::string& name, std::vector<std::string> argv) {
    std::vector<std::string> a = {"/usr/sbin/ip", "netns", "exec", net_.ns(node), "/usr/bin/env",
                                  "CYCLONEDDS_URI=file://" + testing::source_dir() + "/deploy/cyclonedds-robot-plain.xml",
                                  "GAZE_ALLOW_PLAIN_NETWORK=1",  // the namespaced test network (docs/SECURITY.md)
                                  "GAZE_NET_IFACE=gaze0", "GAZE_PEER_VISION=10.77.0.11", "GAZE_PEER_CONTROL=10.77.0.12",
                                  "GAZE_PEER_SERVO=10.77.0.13", "GAZE_DDS_DOMAIN=" + std::to_string(kDomain)};
    a.insert(a.end(), argv.begin(), argv.end());
    return procs.start(name, a, dir + "/" + name + ".log");
  }
  std::string ctl_db() const { return dir + "/monitor_control/recording.sqlite"; }
  std::string servo_db() const { return dir + "/monitor_servo/recording.sqlite"; }
  std::string js_file() const { return dir + "/js_watch.txt"; }

  /// Starts the system; true once the owner's cycles are TRACKING with applies.
  bool start_system() {
    if (!net_.ok) return false;
    servo = start("servo", "servo_gateway", {bin("servo_gateway")});
    controller = start("control", "gaze_controller", {bin("gaze_controller")});
    for (const char* node : {"control", "servo"}) {
      start(node, std::string("gaze_monitor_") + node,
            {bin("gaze_monitor"), "--out", dir + "/monitor_" + node, "--prometheus", "", "--web", "off", "--quiet", "--overwrite",
             "--plot-script", "", "--trajectory", "paper"});
    }
    // The test's own reader of the servo's joint states, on the servo computer.
    start("servo", "js_watch", {bin("js_watch"), js_file()});
    // Three readers of the observations: the controller and both monitors.
    vision = start("vision", "vision_gateway", {bin("vision_gateway"), "--source", "sim", "--trajectory", "paper", "--min-readers", "3"});
    t_start = now_ns();
    return wait_db(ctl_db(), "SELECT COUNT(*) FROM cycles WHERE owner = 1 AND status = 1 AND apply_result <= 1", 30s);
  }

  /// Polls `sql` (a COUNT) on a recording until it is positive.
  bool wait_db(const std::string& path, const std::string& sql, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      for (size_t i : {servo, controller, vision}) {
        if (!procs.alive(i)) return false;
      }
      {
        Db db(path);
        if (db.ok() && db.scalar(sql) > 0) return true;
      }
      std::this_thread::sleep_for(200ms);
    }
    return false;
  }

  void record(const std::string& line) {
    std::printf("%s: %s\n", name_.c_str(), line.c_str());
    if (FILE* f = std::fopen((std::string(GAZE_BINARY_DIR) + "/test-output/netns/results.txt").c_str(), "a")) {
      std::fprintf(f, "%s: %s\n", name_.c_str(), line.c_str());
      std::fclose(f);
    }
  }
  int net(const std::string& args) { return net_.net(args); }
  std::string net_out(const std::string& args, int* rc = nullptr) { return net_.net_out(args, rc); }
  /// The last lines of every service's log (for a failure message).
  std::string log_tails() {
    std::string out;
    for (const char* svc : {"servo_gateway", "gaze_controller", "vision_gateway", "gaze_monitor_control", "gaze_monitor_servo"}) {
      const std::string text = testing::ProcessGroup::read_file(dir + "/" + svc + ".log");
      size_t pos = text.size();
      for (int k = 0; k < 4 && pos != std::string::npos && pos > 0; ++k) pos = text.rfind('\n', pos - 1);
      out += std::string("\n--- ") + svc + ":\n" + (pos == std::string::npos ? text : text.substr(pos + 1));
    }
    return out;
  }
  bool all_alive() { return procs.alive(servo) && procs.alive(controller) && procs.alive(vision); }

  std::string dir;
  GazeConfig cfg;
  size_t servo = 0, controller = 0, vision = 0;
  int64_t t_start = 0;

 private:
  std::string name_;
  RobotNet net_;

 public:
  testing::ProcessGroup procs;  // declared after net_: stopped before the network goes down
};

#define NETNS_PRECONDITIONS()                                 \
  do {                                                        \
    const std::string why = cannot_run();                     \
    if (!why.empty()) GTEST_SKIP() << why;                    \
  } while (0)

// 1. Tracking works across the namespaces.
TEST(RobotNetwork, TracksAcrossTheNamespaces) {
  NETNS_PRECONDITIONS();
  NetRig rig("tracking");
  ASSERT_TRUE(rig.start_system()) << "the system did not start tracking on the robot network (logs in " << rig.dir << ")" << rig.log_tails();
  const int64_t t0 = now_ns();
  std::this_thread::sleep_for(10s);
  const int64_t t1 = now_ns();
  std::this_thread::sleep_for(1500ms);  // the window's last batch committed
  Db db(rig.ctl_db());
  const Window w = window(db, t0, t1);
  rig.record("no fault (10 s): " + w.str());
  EXPECT_TRUE(rig.all_alive());
  EXPECT_GT(w.cycles, static_cast<long>(0.9 * 10.0 / rig.cfg.control_period_s));
  // This machine stalls processes for 20-140 ms (docs/BENCHMARKS.md): the
  // controller coasts through a stalled vision gateway and a stalled loop
  // loses a command now and then, so a few per cent of the cycles may not be
  // TRACKING or applied (measured 93.6 % / 97.5 % in one CI run).
  EXPECT_GE(w.tracking, static_cast<long>(0.90 * static_cast<double>(w.cycles)));
  EXPECT_GE(w.applied, static_cast<long>(0.95 * static_cast<double>(w.cycles)));
  // The paper trajectory's error on one machine is 2.2-2.4 deg rms over the
  // whole run (docs/PAPER_RESULTS.md); a 10 s window varies around it.
  EXPECT_LT(w.rms_deg, 5.0);
  EXPECT_LT(w.cmd_to_servo_p50, 5.0);
}

/// "TRACKING 250, COASTING 16": the owner's cycles per status where `where` holds.
std::string status_counts(Db& db, const std::string& where) {
  static const char* names[] = {"WAITING", "TRACKING", "COASTING", "TARGET_LOST", "NO_JOINT_STATE"};
  std::string out;
  for (const auto& x : db.rows("SELECT status, COUNT(*) FROM cycles WHERE " + where + " GROUP BY status ORDER BY status")) {
    const int st = static_cast<int>(x[0]);
    out += std::string(out.empty() ? "" : ", ") + (st >= 0 && st < 5 ? names[st] : "?") + " " + std::to_string(static_cast<long>(x[1]));
  }
  return out.empty() ? "none" : out;
}

/// The servo's joint-state stamps as the test's own reader (js_watch, on
/// the servo computer, deep history) received them, in stamp order.
std::vector<int64_t> servo_stamps(const std::string& js_file) {
  std::vector<int64_t> out;
  std::ifstream in(js_file);
  unsigned long long seq = 0;
  long long stamp = 0, rx = 0;
  while (in >> seq >> stamp >> rx) out.push_back(stamp);
  std::sort(out.begin(), out.end());
  return out;
}

/// A gap of the servo loop: consecutive joint-state stamps [a, b] further
/// apart than the threshold (the servo did not publish; 5 ms nominal).
struct Gap {
  int64_t a = 0, b = 0;
  double ms() const { return static_cast<double>(b - a) * 1e-6; }
};
std::vector<Gap> servo_gaps(const std::vector<int64_t>& stamps, int64_t t0, int64_t t1, double min_ms) {
  std::vector<Gap> out;
  for (size_t i = 1; i < stamps.size(); ++i) {
    if (stamps[i] < t0 || stamps[i - 1] >= t1) continue;
    if (static_cast<double>(stamps[i] - stamps[i - 1]) * 1e-6 > min_ms) out.push_back({stamps[i - 1], stamps[i]});
  }
  return out;
}

/// Stalls in [t0, t1): the largest gap of the servo loop's joint states (the
/// test's own reader on the servo computer, so not a network loss nor a slow
/// monitor), the controller's largest wake-up lateness (its own report), and
/// the largest machine stall (the stall probe, SCHED_FIFO 99), in ms.
struct Stalls {
  double servo_gap_ms = 0, controller_late_ms = 0, machine_ms = 0;
  long machine_n = 0;  // machine stalls above the probe's threshold
  long servo_samples = 0;
  std::string str() const {
    char b[224];
    std::snprintf(b, sizeof b,
                  "stalls: servo joint-state gap max %.1f ms (own reader, %ld samples), controller wake-up lateness max %.1f ms, "
                  "machine (probe) max %.1f ms (%ld)",
                  servo_gap_ms, servo_samples, controller_late_ms, machine_ms, machine_n);
    return b;
  }
};
Stalls stalls(const std::string& js_file, Db& db, int64_t t0, int64_t t1, const testing::StallProbe* probe = nullptr) {
  Stalls s;
  const std::vector<int64_t> st = servo_stamps(js_file);
  for (size_t i = 1; i < st.size(); ++i) {
    if (st[i] < t0 || st[i - 1] >= t1) continue;
    ++s.servo_samples;
    s.servo_gap_ms = std::max(s.servo_gap_ms, static_cast<double>(st[i] - st[i - 1]) * 1e-6);
  }
  const std::string in = " BETWEEN " + std::to_string(t0) + " AND " + std::to_string(t1);
  s.controller_late_ms = 1e-3 * db.scalar("SELECT MAX(wake_lateness_us) FROM cycles WHERE controller_id = 1 AND cycle_time_ns" + in);
  if (std::isnan(s.controller_late_ms)) s.controller_late_ms = 0;
  if (probe) std::tie(s.machine_ms, s.machine_n) = probe->in_window(t0, t1);
  return s;
}

// NO_JOINT_STATE cycles a gap of the servo loop explains: those whose tick
// lies inside a gap of the servo's own joint-state stamps (as the test's
// reader saw them) that could age the joint state past the controller's
// limit (longer than joint_state_max_age_s less two joint-state periods: a
// lost sample on either side completes it), up to one control period after
// the gap ends (the first fresh joint state is taken at the next cycle).
long stall_explained_cycles(Db& db, const std::string& js_file, const std::string& in, int64_t t0, int64_t t1) {
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const double min_ms = 1e3 * (cfg.services.controller.joint_state_max_age_s - 2.0 * cfg.services.dds.joint_state_period_s);
  const auto margin = static_cast<int64_t>(cfg.control_period_s * 1e9);
  long n = 0;
  for (const Gap& g : servo_gaps(servo_stamps(js_file), t0, t1, min_ms)) {
    n += static_cast<long>(db.scalar("SELECT COUNT(*) FROM cycles WHERE status = 4 AND " + in + " AND cycle_time_ns > " +
                                     std::to_string(g.a) + " AND cycle_time_ns <= " + std::to_string(g.b + margin)));
  }
  return n;
}

// 2. Random loss on the control computer's interface, both ways (every hop
// of the loop crosses it): 5 % must degrade boundedly, 20 % is reported.
// One run per loss level, compared over the same stretch of the trajectory
// (trajectory time 4-12 s), the loss switched on as soon as the system tracks.
TEST(RobotNetwork, PacketLossDegradesTrackingBoundedly) {
  NETNS_PRECONDITIONS();
  constexpr double kT0 = 4.0, kT1 = 12.0;
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const double T = cfg.control_period_s;
  const testing::StallSlack slack = testing::stall_slack(cfg, *make_trajectory("paper", cfg));
  // Up to 4 re-runs of one spoiled level (about 15 s each).
  testing::StallBudget budget(stall_margin_ms(cfg), kNetStallCapMs, 5);
  struct Level {
    int pct = 0;
    Window w;
    long moving = 0;  // cycles TRACKING or COASTING (the designed reaction to a lost observation)
    long explained = 0;  // NO_JOINT_STATE cycles inside a gap of the servo loop
    double stops = 0, refused = 0;
    Stalls st;
  };
  testing::StallProbe probe(stall_margin_ms(cfg) * 1e-3);
  std::vector<Level> levels(3);
  levels[0].pct = 0;
  levels[1].pct = 5;
  levels[2].pct = 20;
  // One level's run: the system on fresh namespaces, the loss switched on,
  // the window 4-12 s of the trajectory measured.
  auto run_level = [&](Level& l) {
    const int pct = l.pct;
    l = Level{};
    l.pct = pct;
    NetRig rig("loss_" + std::to_string(l.pct));
    ASSERT_TRUE(rig.start_system()) << "logs in " << rig.dir << rig.log_tails();
    ASSERT_EQ(rig.net("loss control " + std::to_string(l.pct)), 0);
    const bool reached = rig.wait_db(rig.ctl_db(), "SELECT COUNT(*) FROM cycles WHERE owner = 1 AND trajectory_time_s > " + std::to_string(kT1 + 0.5), 30s);
    EXPECT_TRUE(rig.all_alive());
    ASSERT_TRUE(reached) << l.pct << " % loss: the recording did not reach trajectory time " << kT1;
    Db db(rig.ctl_db());
    Db sdb(rig.servo_db());
    const auto range = db.rows("SELECT MIN(cycle_time_ns), MAX(cycle_time_ns) FROM cycles WHERE owner = 1 AND trajectory_time_s >= " +
                               std::to_string(kT0) + " AND trajectory_time_s < " + std::to_string(kT1));
    ASSERT_FALSE(range.empty() || std::isnan(range[0][0]));
    const auto t0 = static_cast<int64_t>(range[0][0]), t1 = static_cast<int64_t>(range[0][1]) + 1;
    l.w = window(db, t0, t1);
    const std::string in = "owner = 1 AND cycle_time_ns >= " + std::to_string(t0) + " AND cycle_time_ns < " + std::to_string(t1);
    l.moving = static_cast<long>(db.scalar("SELECT COUNT(*) FROM cycles WHERE status IN (1, 2) AND " + in));
    l.stops = sdb.scalar("SELECT COUNT(*) FROM joint_states WHERE mode = 2 AND stamp_ns >= " + std::to_string(t0) + " AND stamp_ns < " +
                         std::to_string(t1));
    l.refused = sdb.scalar("SELECT COUNT(*) FROM servo_applies WHERE result >= 2 AND apply_time_ns >= " + std::to_string(t0) +
                           " AND apply_time_ns < " + std::to_string(t1));
    l.st = stalls(rig.js_file(), db, t0, t1, &probe);
    l.explained = stall_explained_cycles(db, rig.js_file(), in, t0, t1);
    char extra[200];
    std::snprintf(extra, sizeof extra, "; servo joint states in STOPPING %.0f, commands refused %.0f; NO_JOINT_STATE inside a servo gap %ld; ",
                  l.stops, l.refused, l.explained);
    rig.record(std::to_string(l.pct) + " % loss on control, trajectory 4-12 s: " + l.w.str() + "; status " + status_counts(db, in) + extra +
               l.st.str());
    // The own reader saw the servo loop (200 Hz) over the window.
    EXPECT_GT(l.st.servo_samples, static_cast<long>(0.5 * (kT1 - kT0) / cfg.services.dds.joint_state_period_s)) << rig.js_file();
  };
  // The rms compares the 0 % and 5 % windows: one machine stall in the two
  // may widen it, once and capped. A try with more is inconclusive and only
  // the spoiled level runs again (each level is its own run of the system on
  // fresh namespaces, so a quiet level's result stands): the level whose
  // stalls are the worse (the larger count, then the larger stall).
  for (Level& l : levels) {
    run_level(l);
    if (::testing::Test::HasFatalFailure()) return;
  }
  testing::StallVerdict v;
  for (;;) {
    const Level &a = levels[0], &b = levels[1];
    v = budget.judge(std::max(a.st.machine_ms, b.st.machine_ms), a.st.machine_n + b.st.machine_n);
    if (v.conclusive) break;
    if (!budget.retry()) return;
    Level& again = levels[budget.spoiled({{a.st.machine_ms, a.st.machine_n}, {b.st.machine_ms, b.st.machine_n}})];
    std::printf("loss test: the %d %% level runs again (machine stalls %ld, largest %.1f ms)\n", again.pct, again.st.machine_n,
                again.st.machine_ms);
    run_level(again);
    if (::testing::Test::HasFatalFailure()) return;
  }
  probe.stop();
  {
    const Window& base = levels[0].w;
    const Level& l5 = levels[1];
    ASSERT_GT(base.cycles, 200);
    // 5 %: the loop runs on (TRACKING, or COASTING over a lost observation, in
    // nearly every cycle, nearly every command applied); the error within 1
    // degree of the run without loss over the same stretch.
    const long n5 = l5.w.cycles;
    EXPECT_GT(n5, static_cast<long>(0.9 * (kT1 - kT0) / T));
    EXPECT_GE(l5.moving + l5.explained, static_cast<long>(0.97 * static_cast<double>(n5)))
        << l5.moving << " moving, " << l5.explained << " NO_JOINT_STATE inside a servo gap (" << l5.st.str() << ")";
    EXPECT_GE(l5.w.applied, static_cast<long>(0.9 * static_cast<double>(n5)));
    EXPECT_LT(l5.w.p50_deg, base.p50_deg + 0.5);
    // The rms always: within 1 degree, plus what the one excused stall can add.
    const double rms_slack = v.widened() ? slack.rms_deg(v.widen_ms, kT1 - kT0) : 0.0;
    std::printf("rms at 5 %% loss %.3f vs %.3f deg without: bound +1.0 + %.3f (stall %.1f ms)\n", l5.w.rms_deg, base.rms_deg, rms_slack,
                v.widen_ms);
    EXPECT_LT(l5.w.rms_deg, base.rms_deg + 1.0 + rms_slack);
    // 20 %: reported; the controller at least keeps running its cycles.
    EXPECT_GT(levels[2].w.cycles, static_cast<long>(0.9 * (kT1 - kT0) / T));
  }
}

/// The head's stop seen on the servo computer: from the joint states after t_fault.
struct Stop {
  bool stopped = false;
  double stop_ms = NAN, v_at_fault = 0, bound_ms = NAN;
  bool within_limits = true;
};
/// detect_ms: from the fault to the stop's beginning at the latest (the servo's
/// command age for a silent controller).
Stop analyse_stop(Db& sdb, int64_t t_fault, const GazeConfig& cfg, double detect_ms) {
  Stop s;
  const int n = cfg.head->dof();
  std::string cols;
  for (int i = 1; i <= n; ++i) cols += ", q" + std::to_string(i) + "_rad, qd" + std::to_string(i) + "_rad_s";
  const auto r = sdb.rows("SELECT stamp_ns" + cols + " FROM joint_states WHERE stamp_ns >= " + std::to_string(t_fault - 100000000) +
                          " ORDER BY stamp_ns");
  std::vector<testing::JointSample> js(r.size());
  for (size_t k = 0; k < r.size(); ++k) {
    js[k].stamp_ns = static_cast<int64_t>(r[k][0]);
    js[k].n_speed = n;
    for (int i = 0; i < n; ++i) {
      js[k].q_rad[static_cast<size_t>(i)] = r[k][static_cast<size_t>(1 + 2 * i)];
      js[k].qd_radps[static_cast<size_t>(i)] = r[k][static_cast<size_t>(2 + 2 * i)];
    }
  }
  const testing::StopScan scan = testing::scan_stop(js, t_fault, *cfg.head);
  s.stopped = scan.stopped;
  if (scan.stopped) s.stop_ms = scan.stop_ms;
  s.within_limits = scan.within_limits;
  s.v_at_fault = scan.v_at_fault;
  // The ramp starts from the fastest the head got: at the fault, and until
  // the stop begins (detect_ms) the head follows what it was sent, and may
  // still speed up.
  double ramp_ms = 0, v_before_stop = 0;
  auto ramp_of = [&](const testing::JointSample& x) {
    for (int i = 0; i < n; ++i) {
      ramp_ms = std::max(ramp_ms, 1e3 * std::abs(x.qd_radps[static_cast<size_t>(i)]) / cfg.sim_head.accel_max_radps2[i]);
    }
  };
  if (scan.first > 0) ramp_of(js[scan.first - 1]);
  for (size_t k = scan.first; k < scan.end; ++k) {
    if (static_cast<double>(js[k].stamp_ns - t_fault) * 1e-6 > detect_ms) continue;
    ramp_of(js[k]);
    v_before_stop = std::max(v_before_stop, testing::max_speed(js[k]));
  }
  // The bound of a killed controller (tests/fault_test.cpp): the servo's
  // command age (detect_ms), the ramp v / a from the fastest the head got
  // before the stop began, the simulated servos' lag settling below 1e-3
  // rad/s, and one joint-state period. No slack for stalls here: only a
  // machine stall the probe measured widens it (cut_and_heal).
  const double tau_ms = cfg.sim_head.time_constant_s * 1e3;
  const double v_ramp = std::max(s.v_at_fault, v_before_stop);
  s.bound_ms = detect_ms + ramp_ms + tau_ms + tau_ms * std::log(std::max(v_ramp, 1e-3) / 1e-3) +
               cfg.services.dds.joint_state_period_s * 1e3;
  return s;
}

/// Every "stopped: all joints at rest X ms after the stop began" of the servo's log.
std::vector<double> servo_log_stops_ms(const std::string& log) {
  const std::string text = testing::ProcessGroup::read_file(log);
  const std::regex re("stopped: all joints at rest ([0-9.]+) ms after the stop began");
  std::vector<double> out;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), re); it != std::sregex_iterator(); ++it) out.push_back(std::stod((*it)[1].str()));
  return out;
}

/// A partition of one computer: `dir` "" (both ways), "in" (what it receives
/// is dropped) or "out" (what it sends).
struct Cut {
  std::string node, dir;
  std::chrono::milliseconds length{3000};
  std::chrono::seconds recovery_timeout{20};  // healing -> applies and TRACKING again
  std::chrono::milliseconds after{3000};      // tracking observed after the recovery
  /// What cuts the loop: the commands (the servo's own age check stops the
  /// head) or the joint states (the controller goes NO_JOINT_STATE and sends
  /// zero velocities, which the servo applies).
  bool commands_cut = true, joint_states_cut = true;
  std::string label() const { return node + (dir.empty() ? "" : " " + dir); }
};

/// Partitions c.node on a running rig, heals it, waits for the recovery;
/// judges and records. Returns the time from healing to the first TRACKING
/// applied cycle [ms] (NaN if none).
double cut_and_heal(NetRig& rig, const Cut& c) {
  // The stop bound is widened only by a machine stall (the stall probe,
  // SCHED_FIFO 99) during the stop, once, up to the cap; a try with a larger
  // stall, or more than one, is inconclusive and the cut is repeated (the
  // system keeps running; up to 3 tries). The product's own gaps (the servo
  // loop's joint-state gaps, the controller's wake-up lateness) widen
  // nothing: they are what is judged.
  testing::StallBudget budget(stall_margin_ms(rig.cfg), kNetStallCapMs);
  for (;;) {
  testing::StallProbe probe(stall_margin_ms(rig.cfg) * 1e-3);
  const std::string log = rig.dir + "/servo_gateway.log";
  const size_t stops_before = servo_log_stops_ms(log).size();
  // The fault's instant: when the script returns, the rule is in place (it
  // takes tens of ms to run: measuring from before it would add those).
  const int64_t t_call = now_ns();
  if (rig.net("partition " + c.node + (c.dir.empty() ? "" : " " + c.dir)) != 0) {
    ADD_FAILURE() << "robot-net.sh partition " << c.label() << " failed";
    return NAN;
  }
  const int64_t t_fault = now_ns();
  std::this_thread::sleep_for(c.length);
  const std::vector<double> stops = servo_log_stops_ms(log);
  const double log_ms = stops.size() > stops_before ? stops.back() : NAN;
  const int64_t t_heal = now_ns();
  EXPECT_EQ(rig.net("heal " + c.node), 0);
  // Recovery without restarting anything: the servo applies commands of
  // controller 1 again and the controller's cycles are TRACKING and applied.
  const bool applies = rig.wait_db(rig.servo_db(),
                                   "SELECT COUNT(*) FROM servo_applies WHERE controller_id = 1 AND result <= 1 AND apply_time_ns > " +
                                       std::to_string(t_heal),
                                   c.recovery_timeout);
  const bool tracking = rig.wait_db(rig.ctl_db(),
                                    "SELECT COUNT(*) FROM cycles WHERE owner = 1 AND status = 1 AND apply_result <= 1 AND cycle_time_ns > " +
                                        std::to_string(t_heal),
                                    c.recovery_timeout);
  std::this_thread::sleep_for(c.after);
  const int64_t t_end = now_ns();
  std::this_thread::sleep_for(1500ms);  // the last batch committed
  EXPECT_TRUE(rig.all_alive()) << "a service exited";
  EXPECT_TRUE(applies) << c.label() << ": no command applied within " << c.recovery_timeout.count() << " s of healing";
  EXPECT_TRUE(tracking) << c.label() << ": the controller did not track again within " << c.recovery_timeout.count() << " s of healing";

  Db sdb(rig.servo_db());
  Db db(rig.ctl_db());
  // Commands cut: the servo's age check begins the stop; joint states cut:
  // the controller's (joint-state age, then its next cycle sends zero).
  const double detect_ms = c.commands_cut ? rig.cfg.services.servo.command_max_age_s * 1e3
                                          : (rig.cfg.services.controller.joint_state_max_age_s + rig.cfg.control_period_s) * 1e3;
  Stop s = analyse_stop(sdb, t_fault, rig.cfg, detect_ms);
  // A stall of the servo loop meanwhile delays the stop by as much (as the
  // stall probe does in tests/fault_test.cpp).
  const Stalls st = stalls(rig.js_file(), db, t_fault, t_fault + static_cast<int64_t>((std::isnan(s.stop_ms) ? 1000.0 : s.stop_ms) * 1e6),
                           &probe);
  // The servo's own view of the fault: the last command it received.
  const double last_rx = sdb.scalar("SELECT MAX(receive_time_ns) FROM servo_applies WHERE receive_time_ns < " +
                                    std::to_string(t_fault + static_cast<int64_t>((std::isnan(s.stop_ms) ? 0.0 : s.stop_ms) * 1e6)));
  // (Only where the commands are cut: otherwise the servo goes on receiving them.)
  const double stop_after_last_ms = c.commands_cut ? s.stop_ms + (static_cast<double>(t_fault) - last_rx) * 1e-6 : NAN;
  const testing::StallVerdict verdict = budget.judge(st.machine_ms, st.machine_n);
  if (!verdict.conclusive) {
    rig.record("partition of " + c.label() + ": try inconclusive (" + st.str() + "), repeated");
    if (!budget.retry()) return NAN;
    std::this_thread::sleep_for(c.after);
    continue;
  }
  s.bound_ms += verdict.widen_ms;
  EXPECT_TRUE(s.stopped) << c.label() << ": the head did not come to rest during the partition";
  EXPECT_LE(s.stop_ms, s.bound_ms) << c.label();
  // Where the commands are cut, the same bound from the servo's own view of
  // the cut (the last command it received): the partition's instant above
  // is taken when the script returns, up to 260 ms after the cut, which hid
  // a stop detected 100 ms late (LATE_STALE, docs/NETWORK.md).
  if (c.commands_cut && !std::isnan(stop_after_last_ms)) {
    EXPECT_LE(stop_after_last_ms, s.bound_ms) << c.label() << ": at rest " << stop_after_last_ms
                                              << " ms after the last command the servo received";
  }
  EXPECT_TRUE(s.within_limits) << c.label();
  const std::string during_span = " AND cycle_time_ns > " + std::to_string(t_fault + 300000000) + " AND cycle_time_ns < " + std::to_string(t_heal);
  const double applied_during = sdb.scalar("SELECT COUNT(*) FROM servo_applies WHERE result <= 1 AND apply_time_ns > " +
                                           std::to_string(t_fault + 200000000) + " AND apply_time_ns < " + std::to_string(t_heal));
  // The head still, the whole partition through (from when it came to rest).
  const double still_from = static_cast<double>(t_fault) + (std::isnan(s.stop_ms) ? 1000.0 : s.stop_ms) * 1e6;
  std::string qd_abs;
  for (int i = 1; i <= rig.cfg.head->dof(); ++i) qd_abs += std::string(i > 1 ? ", " : "") + "ABS(qd" + std::to_string(i) + "_rad_s)";
  const double v_max_still = sdb.scalar("SELECT MAX(MAX(" + qd_abs + ")) FROM joint_states WHERE stamp_ns > " +
                                        std::to_string(static_cast<int64_t>(still_from)) + " AND stamp_ns < " + std::to_string(t_heal));
  EXPECT_LT(v_max_still, 1e-3) << c.label() << ": the head moved again during the partition";
  double cmd_max = NAN;
  if (c.commands_cut) {
    // Nothing the controller sends reaches the servo: nothing applied.
    EXPECT_EQ(applied_during, 0) << c.label();
  } else {
    // The servo still gets the controller's commands: zero velocities.
    std::string qdc;
    for (int i = 1; i <= rig.cfg.head->dof(); ++i) qdc += std::string(i > 1 ? ", " : "") + "ABS(qd_cmd" + std::to_string(i) + "_rad_s)";
    cmd_max = db.scalar("SELECT MAX(MAX(" + qdc + ")) FROM cycles WHERE controller_id = 1" + during_span);
    EXPECT_EQ(cmd_max, 0.0) << c.label() << ": the controller commanded motion without joint state";
  }
  // What the controller said while cut off: without joint state, NO_JOINT_STATE only.
  const std::string during = status_counts(db, "controller_id = 1" + during_span);
  if (c.joint_states_cut) {
    const double others = db.scalar("SELECT COUNT(*) FROM cycles WHERE controller_id = 1 AND status != 4" + during_span);
    EXPECT_EQ(others, 0) << c.label() << ": controller during the partition: " << during;
  }
  // (The first apply after healing only where the commands were cut: else they never stopped.)
  const double first_apply = c.commands_cut ? sdb.scalar("SELECT MIN(apply_time_ns) FROM servo_applies WHERE controller_id = 1 AND result <= 1 AND apply_time_ns > " +
                                                         std::to_string(t_heal))
                                            : NAN;
  const double first_track = db.scalar("SELECT MIN(cycle_time_ns) FROM cycles WHERE owner = 1 AND status = 1 AND apply_result <= 1 AND cycle_time_ns > " +
                                       std::to_string(t_heal));
  const Window after = std::isnan(first_track) ? Window{} : window(db, static_cast<int64_t>(first_track) + 1000000000, t_end);
  char line[1400];
  std::snprintf(line, sizeof line,
                "partition of %s for %.1f s (rule in place %.0f ms after the call): head at rest %.1f ms after the partition, %.1f ms after the last command received (bound %.1f ms, v at fault %.3f rad/s; servo log: %.1f ms "
                "after the stop began), within limits %d; commands applied during it %.0f, largest commanded |qd| %.3g rad/s; controller during the partition: %s; after healing: first apply %.0f ms, "
                "first TRACKING applied cycle %.0f ms; from 1 s after that: %s; during the stop %s",
                c.label().c_str(), static_cast<double>(c.length.count()) * 1e-3, static_cast<double>(t_fault - t_call) * 1e-6, s.stop_ms,
                stop_after_last_ms, s.bound_ms, s.v_at_fault, log_ms, s.within_limits, applied_during, cmd_max, during.c_str(),
                (first_apply - static_cast<double>(t_heal)) * 1e-6, (first_track - static_cast<double>(t_heal)) * 1e-6, after.str().c_str(),
                st.str().c_str());
  rig.record(line);
  if (!std::isnan(first_track)) {
    // Tracking again: from 1 s after the recovery the cycles are TRACKING and applied.
    EXPECT_GE(after.tracking, static_cast<long>(0.8 * static_cast<double>(after.cycles))) << c.label() << ": " << after.str();
  }
  return (first_track - static_cast<double>(t_heal)) * 1e-6;
  }
}

/// Sleeps until the paper trajectory reaches traj_s: from the newest cycle of
/// the control computer's recording (the trajectory's time at its joint-state
/// stamp), extrapolated (the recording is committed about once a second).
void sleep_until_trajectory(NetRig& rig, double traj_s) {
  Db db(rig.ctl_db());
  const auto r = db.rows("SELECT joint_state_stamp_ns, trajectory_time_s FROM cycles WHERE owner = 1 AND trajectory_time_s IS NOT NULL "
                         "ORDER BY cycle_time_ns DESC LIMIT 1");
  if (r.empty() || std::isnan(r[0][0]) || std::isnan(r[0][1])) return;
  const auto at = static_cast<int64_t>(r[0][0] + (traj_s - r[0][1]) * 1e9);
  const int64_t wait = at - now_ns();
  if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
}

/// A partition of `node` (every packet on its interface dropped, 3 s), then healing.
void partition_and_heal(const std::string& node) {
  NetRig rig("partition_" + node);
  ASSERT_TRUE(rig.start_system()) << "logs in " << rig.dir << rig.log_tails();
  std::this_thread::sleep_for(3s);  // mid-trajectory, the head moving
  Cut c;
  c.node = node;
  cut_and_heal(rig, c);
}

// 3. The servo computer cut off: the head stops within the bound of a killed
// controller; after healing the system tracks again, nothing restarted.
TEST(RobotNetwork, ServoComputerPartitionStopsTheHeadThenRecovers) {
  NETNS_PRECONDITIONS();
  partition_and_heal("servo");
}

// 4. The same for the control computer.
TEST(RobotNetwork, ControlComputerPartitionStopsTheHeadThenRecovers) {
  NETNS_PRECONDITIONS();
  partition_and_heal("control");
}

/// p50 of a column of one recording over [t0, t1) of its own time column.
double p50_of(Db& db, const std::string& expr, const std::string& table, const std::string& time_col, int64_t t0, int64_t t1,
              const std::string& extra = "") {
  std::vector<double> v;
  for (const auto& r : db.rows("SELECT " + expr + " FROM " + table + " WHERE " + time_col + " >= " + std::to_string(t0) + " AND " +
                               time_col + " < " + std::to_string(t1) + extra)) {
    v.push_back(r[0]);
  }
  return percentile(v, 0.5);
}

// 5. Added one-way delay (tap_delay in the link; no netem here): on the
// vision computer's link (20 and 50 ms: the vision latency grows, the
// controller fuses at the capture time, so tracking degrades mildly) and on
// the control computer's link (10 ms: every hop of the loop crosses it, below
// the joint-state age limit 45 ms, the commands' lifespan 45 ms and the
// servo's command age 60 ms). One run each and one without delay, compared
// over the same stretch of the trajectory (4-10 s); the added latency is
// measured in the recordings. After its window the control run is taken
// beyond every limit (70 ms) for 2 s: the head must be held, then track again.
TEST(RobotNetwork, AddedDelayDegradesTrackingBoundedly) {
  NETNS_PRECONDITIONS();
  constexpr double kT0 = 4.0, kT1 = 10.0;
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const double T = cfg.control_period_s;
  const testing::StallSlack slack = testing::stall_slack(cfg, *make_trajectory("paper", cfg));
  // Up to 4 re-runs of one spoiled setup (about 15 s each).
  testing::StallBudget budget(stall_margin_ms(cfg), kNetStallCapMs, 5);
  struct Run {
    std::string node;
    double ms = 0;
    Window w;
    long moving = 0;
    long explained = 0;  // NO_JOINT_STATE cycles inside a gap of the servo loop
    Stalls st;
    // p50 [ms]: vision publish -> control computer's monitor (the observation's
    // network path), command publish -> servo receive, joint-state age at the
    // controller's wake-up.
    double obs_net = NAN, cmd_rx = NAN, js_age = NAN;
    std::string label() const { return ms == 0 ? std::string("no delay") : node + " +" + std::to_string(static_cast<int>(ms)) + " ms"; }
  };
  testing::StallProbe probe(stall_margin_ms(cfg) * 1e-3);
  std::vector<Run> runs(4);
  const std::pair<const char*, double> setups[] = {{"", 0}, {"vision", 20}, {"vision", 50}, {"control", 10}};
  for (size_t k = 0; k < runs.size(); ++k) {
    runs[k].node = setups[k].first;
    runs[k].ms = setups[k].second;
  }
  // One setup's run: the system on fresh namespaces, the delay put in.
  auto run_one = [&](Run& r) {
    r.w = Window{};
    r.moving = r.explained = 0;
    r.st = Stalls{};
    NetRig rig(r.ms == 0 ? "delay_none" : "delay_" + r.node + "_" + std::to_string(static_cast<int>(r.ms)));
    ASSERT_TRUE(rig.start_system()) << "logs in " << rig.dir << rig.log_tails();
    if (r.ms > 0) {
      ASSERT_EQ(rig.net("delay " + r.node + " " + std::to_string(static_cast<int>(r.ms))), 0);
    }
    const bool reached = rig.wait_db(rig.ctl_db(), "SELECT COUNT(*) FROM cycles WHERE owner = 1 AND trajectory_time_s > " + std::to_string(kT1 + 0.5), 30s);
    EXPECT_TRUE(rig.all_alive());
    ASSERT_TRUE(reached) << r.label() << ": the recording did not reach trajectory time " << kT1;
    int64_t t0 = 0, t1 = 0;
    {
      Db db(rig.ctl_db());
      Db sdb(rig.servo_db());
      const auto range = db.rows("SELECT MIN(cycle_time_ns), MAX(cycle_time_ns) FROM cycles WHERE owner = 1 AND trajectory_time_s >= " +
                                 std::to_string(kT0) + " AND trajectory_time_s < " + std::to_string(kT1));
      ASSERT_FALSE(range.empty() || std::isnan(range[0][0]));
      t0 = static_cast<int64_t>(range[0][0]);
      t1 = static_cast<int64_t>(range[0][1]) + 1;
      r.w = window(db, t0, t1);
      const std::string in = "owner = 1 AND cycle_time_ns >= " + std::to_string(t0) + " AND cycle_time_ns < " + std::to_string(t1);
      r.moving = static_cast<long>(db.scalar("SELECT COUNT(*) FROM cycles WHERE status IN (1, 2) AND " + in));
      r.st = stalls(rig.js_file(), db, t0, t1, &probe);
      r.explained = stall_explained_cycles(db, rig.js_file(), in, t0, t1);
      EXPECT_GT(r.st.servo_samples, static_cast<long>(0.5 * (kT1 - kT0) / cfg.services.dds.joint_state_period_s)) << rig.js_file();
      r.obs_net = p50_of(db, "publish_to_monitor_ms", "observations", "publish_time_ns", t0, t1);
      r.cmd_rx = p50_of(db, "command_to_servo_receive_ms", "cycles", "cycle_time_ns", t0, t1, " AND owner = 1");
      r.js_age = p50_of(db, "1e-6 * (wake_time_ns - joint_state_stamp_ns)", "cycles", "cycle_time_ns", t0, t1, " AND owner = 1");
      char extra[256];
      std::snprintf(extra, sizeof extra, "; p50 vision publish -> control monitor %.2f ms, command -> servo receive %.2f ms, joint-state age %.2f ms; ",
                    r.obs_net, r.cmd_rx, r.js_age);
      rig.record(r.label() + ", trajectory 4-10 s: " + r.w.str() + "; status " + status_counts(db, in) + extra + r.st.str());
    }
    if (r.node == "control") {
      // Beyond every limit: 70 ms on the control computer's link. Joint states
      // arrive older than joint_state_max_age_s (the controller sends no
      // motion), commands older than their lifespan and than the servo's
      // command age (dropped or refused): the head is held until it is removed.
      const int64_t t_on = now_ns();
      int rc = -1;
      rig.record("forwarder: " + rig.net_out("delay control 70", &rc));  // the 10 ms forwarder's counters
      EXPECT_EQ(rc, 0);
      const int64_t t_in = now_ns();
      std::this_thread::sleep_for(2s);
      const int64_t t_off = now_ns();
      const std::string counters = rig.net_out("delay control 0", &rc);
      EXPECT_EQ(rc, 0);
      const bool again = rig.wait_db(rig.ctl_db(),
                                     "SELECT COUNT(*) FROM cycles WHERE owner = 1 AND status = 1 AND apply_result <= 1 AND cycle_time_ns > " +
                                         std::to_string(t_off),
                                     20s);
      std::this_thread::sleep_for(1500ms);
      Db db(rig.ctl_db());
      Db sdb(rig.servo_db());
      const std::string span = " > " + std::to_string(t_in + 300000000) + " AND ";
      const double applied = sdb.scalar("SELECT COUNT(*) FROM servo_applies WHERE result <= 1 AND apply_time_ns" + span + "apply_time_ns < " +
                                        std::to_string(t_off));
      const double refused = sdb.scalar("SELECT COUNT(*) FROM servo_applies WHERE result = 2 AND apply_time_ns" + span + "apply_time_ns < " +
                                        std::to_string(t_off));
      std::string qd_abs;
      for (int i = 1; i <= cfg.head->dof(); ++i) qd_abs += std::string(i > 1 ? ", " : "") + "ABS(qd" + std::to_string(i) + "_rad_s)";
      const double v_end = sdb.scalar("SELECT MAX(MAX(" + qd_abs + ")) FROM joint_states WHERE stamp_ns > " + std::to_string(t_in + 1000000000) +
                                      " AND stamp_ns < " + std::to_string(t_off));
      const std::string during = status_counts(db, "controller_id = 1 AND cycle_time_ns" + span + "cycle_time_ns < " + std::to_string(t_off));
      const double first_track = db.scalar("SELECT MIN(cycle_time_ns) FROM cycles WHERE owner = 1 AND status = 1 AND apply_result <= 1 AND cycle_time_ns > " +
                                           std::to_string(t_off));
      char line[900];
      std::snprintf(line, sizeof line,
                    "control +70 ms for 2 s (in place %.0f ms after the call): commands applied %.0f, refused stale %.0f; largest joint speed from 1 s on "
                    "%.2g rad/s; controller: %s; after removing it: first TRACKING applied cycle %.0f ms; forwarder: %s",
                    static_cast<double>(t_in - t_on) * 1e-6, applied, refused, v_end, during.c_str(), (first_track - static_cast<double>(t_off)) * 1e-6,
                    counters.c_str());
      rig.record(line);
      EXPECT_EQ(applied, 0) << "a command older than its limits was applied";
      EXPECT_LT(v_end, 1e-3) << "the head was not held while the joint states and commands were too old";
      EXPECT_TRUE(again) << "no tracking after the 70 ms delay was removed";
    } else if (r.ms > 0) {
      int rc = -1;
      rig.record("forwarder: " + rig.net_out("delay " + r.node + " 0", &rc));
      EXPECT_EQ(rc, 0);
    }
  };
  for (Run& r : runs) {
    run_one(r);
    if (::testing::Test::HasFatalFailure()) return;
  }
  // The rms compares each delayed window with the one without: one machine
  // stall in the four may widen them, once and capped; more is inconclusive
  // and only the spoiled run goes again (StallBudget::spoiled).
  testing::StallVerdict v;
  for (;;) {
    double stall_ms = 0;
    long n_stalls = 0;
    std::vector<std::pair<double, long>> each;
    for (const Run& r : runs) {
      stall_ms = std::max(stall_ms, r.st.machine_ms);
      n_stalls += r.st.machine_n;
      each.emplace_back(r.st.machine_ms, r.st.machine_n);
    }
    v = budget.judge(stall_ms, n_stalls);
    if (v.conclusive) break;
    if (!budget.retry()) return;
    Run& again = runs[budget.spoiled(each)];
    std::printf("delay test: %s runs again (machine stalls %ld, largest %.1f ms)\n", again.label().c_str(), again.st.machine_n,
                again.st.machine_ms);
    run_one(again);
    if (::testing::Test::HasFatalFailure()) return;
  }
  probe.stop();
  {
    const Run& base = runs[0];
    const double rms_widen = v.widened() ? slack.rms_deg(v.widen_ms, kT1 - kT0) : 0.0;
    ASSERT_GT(base.w.cycles, 150);
    // Allowed degradation against the run without delay, p50 and rms (the rms
    // widened only by the one excused machine stall). Measured over
    // five runs (docs/NETWORK.md): p50 +0.2-0.5 deg at vision +20 ms, +0.9-1.8 at
    // +50 ms, +0.1-0.8 at control +10 ms; rms +0.7-1.0, +1.8-2.4, +0.8-1.0.
    const double p50_slack[] = {0, 1.0, 2.5, 1.25}, rms_slack[] = {0, 1.5, 3.0, 1.5};
    for (size_t k = 1; k < runs.size(); ++k) {
      const Run& r = runs[k];
      SCOPED_TRACE(r.label());
      const auto n = static_cast<double>(r.w.cycles);
      EXPECT_GT(r.w.cycles, static_cast<long>(0.9 * (kT1 - kT0) / T));
      // TRACKING, or COASTING where the observation is older than stale_after_s
      // (120 ms: camera latency 40 ms + delay + frame interval 50 ms exceeds it at 50 ms).
      EXPECT_GE(r.moving + r.explained, static_cast<long>(0.97 * n))
          << r.moving << " moving, " << r.explained << " NO_JOINT_STATE inside a servo gap (" << r.st.str() << ")";
      EXPECT_GE(r.w.applied, static_cast<long>(0.9 * n));
      EXPECT_LT(r.w.p50_deg, base.w.p50_deg + p50_slack[k]);
      // The rms always, plus what the one excused stall can add.
      std::printf("%s: rms %.3f vs %.3f deg without delay: bound +%.2f + %.3f (stall %.1f ms)\n", r.label().c_str(), r.w.rms_deg,
                  base.w.rms_deg, rms_slack[k], rms_widen, v.widen_ms);
      EXPECT_LT(r.w.rms_deg, base.w.rms_deg + rms_slack[k] + rms_widen);
      // The delay is where it was put: the observations' network path (vision ->
      // control crosses both links) gains it; the commands (control -> servo)
      // and joint states (servo -> control) only when it is on the control link.
      const double tol = 2.0 + 0.1 * r.ms;
      EXPECT_NEAR(r.obs_net - base.obs_net, r.ms, tol);
      const double on_control = r.node == "control" ? r.ms : 0.0;
      EXPECT_NEAR(r.cmd_rx - base.cmd_rx, on_control, tol);
      // The joint state is taken at the controller's cycle: 5 ms steps.
      EXPECT_NEAR(r.js_age - base.js_age, on_control, tol + cfg.services.dds.joint_state_period_s * 1e3);
    }
  }
}

// 6. The control computer cut off for longer than the participant lease
// (Cyclone's default, 10 s: deploy/cyclonedds-robot-plain.xml does not set
// Discovery/LeaseDuration): the participants on either side forget each
// other. The head stops as for a short partition; after healing they find
// each other again through the unicast peer list (SPDP) and the system
// tracks again, nothing restarted, within a bounded time.
TEST(RobotNetwork, LongPartitionBeyondTheLeaseRecovers) {
  NETNS_PRECONDITIONS();
  NetRig rig("long_partition_control");
  ASSERT_TRUE(rig.start_system()) << "logs in " << rig.dir << rig.log_tails();
  std::this_thread::sleep_for(3s);  // mid-trajectory, the head moving
  Cut c;
  c.node = "control";
  c.length = 13s;  // the lease (10 s) plus a margin for its expiry to be noticed
  c.recovery_timeout = 40s;
  c.after = 2500ms;
  const double recovery_ms = cut_and_heal(rig, c);
  // Rediscovery waits for the next SPDP message of a participant (Cyclone
  // sends them to the peer list every SPDPInterval, 30 s by default, sooner
  // when the lease is shorter: lease - 2 s = 8 s here) and then for the
  // endpoint matching.
  char line[160];
  std::snprintf(line, sizeof line, "after a %.0f s partition (lease 10 s): tracking again %.0f ms after healing", 13.0, recovery_ms);
  rig.record(line);
  EXPECT_LT(recovery_ms, 15000.0);
}

// 7. One-way partitions. The control computer's outgoing packets dropped:
// its commands no longer arrive (it still receives the joint states and
// observations), the servo's age check stops the head. Then the servo
// computer's outgoing packets: the controller gets no joint state, goes
// NO_JOINT_STATE and commands zero velocities, which the servo (still
// receiving them) applies: the head stops. Each healed and recovered.
TEST(RobotNetwork, OneWayPartitionStopsTheHead) {
  NETNS_PRECONDITIONS();
  NetRig rig("one_way");
  ASSERT_TRUE(rig.start_system()) << "logs in " << rig.dir << rig.log_tails();
  // Each cut while the target moves fast (trajectory 4.5-6.5 s: 1-1.5 m/s;
  // 13.4 s: a stroke at 1.2 m/s), so that the stop is a real one.
  sleep_until_trajectory(rig, 4.5);
  Cut ctl;
  ctl.node = "control";
  ctl.dir = "out";
  ctl.length = 2s;
  ctl.after = 2500ms;
  ctl.commands_cut = true;
  ctl.joint_states_cut = false;
  cut_and_heal(rig, ctl);
  Cut servo = ctl;
  servo.node = "servo";
  servo.commands_cut = false;
  servo.joint_states_cut = true;
  sleep_until_trajectory(rig, 13.4);
  cut_and_heal(rig, servo);
}

}  // namespace
}  // namespace gaze
