// The monitor's MCAP recording, judged by an independent reader: the four
// real services on DDS domain 100 (loopback), the simulated camera on figure8
// for a few seconds, gaze_monitor with the shipped configuration
// (monitor.mcap: true, chunks of 1 MiB or 1 s). Then npm's @mcap/core reads
// DIR/rec/recording.mcap (tests/mcap_reader/check.js): the indexed reader
// through the footer, summary (CRC), statistics and chunk/message indexes, the
// streaming reader over the whole file, every channel with its schema, every
// message decoded with it (omgidl for our types, ros2msg for the
// sensor_msgs/msg/JointState mirror), and the counts and values against the
// SQLite recording of the same run, read here with sqlite3 (not the monitor's
// code). A second run kills the monitor with SIGKILL: the cut file reads up to
// its last complete chunk and loses at most one chunk interval. A third test
// drives the writer alone (McapRecording, synthetic samples) through its edge
// cases, judged by the same reader: no message at all, chunks finished by size
// (4 KiB), chunks finished by age (50 ms), and a full disk (/dev/full).
// Skipped (with the reason) only where node or the npm modules are missing.
#include "mcap_recording.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/service.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sqlite3.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <thread>

namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using gaze::testing::ProcessGroup;
using json = nlohmann::json;

constexpr int kDomain = 100;
std::string bin(const std::string& exe) { return std::string(GAZE_BIN_DIR) + "/" + exe; }
std::string reader_dir() { return gaze::testing::source_dir() + "/tests/mcap_reader"; }

std::string missing_tools() {
  if (std::system("command -v node >/dev/null 2>&1") != 0) return "node not installed (scripts/install-deps.sh)";
  if (!fs::exists(reader_dir() + "/node_modules/@mcap/core/package.json")) {
    return "@mcap/core not installed (scripts/install-deps.sh: npm ci --prefix tests/mcap_reader)";
  }
  return "";
}

int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

// The SQLite recording, read with sqlite3 alone.
class Db {
 public:
  explicit Db(const std::string& path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) db_ = nullptr;
  }
  ~Db() {
    if (db_) sqlite3_close(db_);
  }
  bool ok() const { return db_ != nullptr; }
  // Each row's columns as doubles or strings (integers as text: int64 stamps do not fit a double).
  std::vector<std::vector<json>> rows(const std::string& sql) const {
    std::vector<std::vector<json>> out;
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
      ADD_FAILURE() << sql << ": " << sqlite3_errmsg(db_);
      return out;
    }
    while (sqlite3_step(st) == SQLITE_ROW) {
      std::vector<json> r;
      for (int i = 0; i < sqlite3_column_count(st); ++i) {
        switch (sqlite3_column_type(st, i)) {
          case SQLITE_INTEGER: r.emplace_back(std::to_string(sqlite3_column_int64(st, i))); break;
          case SQLITE_FLOAT: r.emplace_back(sqlite3_column_double(st, i)); break;
          case SQLITE_NULL: r.emplace_back(nullptr); break;
          default: r.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(st, i)));
        }
      }
      out.push_back(std::move(r));
    }
    sqlite3_finalize(st);
    return out;
  }
  int count(const std::string& sql) const {
    const auto r = rows(sql);
    return r.empty() ? -1 : std::stoi(r[0][0].get<std::string>());
  }

 private:
  sqlite3* db_ = nullptr;
};

void write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

struct System {
  size_t servo, ctl, mon, vis;
};

// The four services; the camera runs for vision_s; the monitor records into dir/rec.
System start_system(ProcessGroup& g, const std::string& dir, double vision_s) {
  System s{};
  s.servo = g.start("servo_gateway", {bin("servo_gateway"), "--no-realtime"}, dir + "/servo_gateway.log");
  s.ctl = g.start("gaze_controller", {bin("gaze_controller"), "--no-realtime"}, dir + "/gaze_controller.log");
  s.mon = g.start("gaze_monitor",
                  {bin("gaze_monitor"), "--out", dir + "/rec", "--prometheus", "off", "--web", "off", "--plot-script", "",
                   "--overwrite", "--quiet"},
                  dir + "/gaze_monitor.log");
  s.vis = g.start("vision_gateway",
                  {bin("vision_gateway"), "--source", "sim", "--trajectory", "figure8", "--min-readers", "2",
                   "--duration", std::to_string(vision_s)},
                  dir + "/vision_gateway.log");
  return s;
}

// node check.js MODE: its output; rc 0 when every check passed.
std::pair<int, std::string> run_reader(const std::string& mode, const std::string& mcap, const std::string& expect_path,
                                       const std::string& dir) {
  const std::string out = dir + "/check_" + mode + ".out";
  const std::string command = "cd " + reader_dir() + " && timeout 60 node check.js " + mode + " " + mcap + " " +
                              expect_path + " > " + out + " 2>&1";
  const int rc = std::system(command.c_str());
  return {rc, ProcessGroup::read_file(out)};
}

// The head model's joints of config/gaze.yaml (the URDF's, in order): the mirror's JointState.name.
std::vector<std::string> joint_names() {
  const gaze::GazeConfig cfg = gaze::load_config(gaze::testing::source_dir() + "/config/gaze.yaml");
  std::vector<std::string> out;
  for (const gaze::Joint& j : cfg.head->joints()) out.push_back(j.name);
  return out;
}

class Mcap : public ::testing::Test {
 protected:
  void SetUp() override {
    if (const std::string why = missing_tools(); !why.empty()) GTEST_SKIP() << why;
    gaze::testing::use_loopback_domain(kDomain);
  }
  void TearDown() override {
    if (IsSkipped()) return;
    EXPECT_TRUE(gaze::testing::wait_none_left(kDomain, 5000ms).empty()) << "processes left behind";
  }
};

TEST_F(Mcap, RecordingReadsIndexedAndStreamingDecodesAndMatchesTheSqliteRows) {
  const std::string dir = gaze::testing::test_dir("mcap_full");
  ProcessGroup g;
  const System sys = start_system(g, dir, 4.0);
  // The camera's run, then the monitor stopped the ordinary way (SIGTERM: summary and footer written).
  ASSERT_NE(g.wait(sys.vis, 30000ms), -1) << ProcessGroup::read_file(dir + "/vision_gateway.log");
  std::this_thread::sleep_for(500ms);
  const int st = g.stop(sys.mon, 10000ms);
  g.stop_all(3000ms);
  const std::string log = ProcessGroup::read_file(dir + "/gaze_monitor.log");
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << log;
  ASSERT_NE(log.find("recording.mcap (chunks of 1048576 bytes or 1 s)"), std::string::npos) << log;
  const std::string mcap = dir + "/rec/recording.mcap";
  ASSERT_TRUE(fs::exists(mcap)) << log;

  const Db db(dir + "/rec/recording.sqlite");
  ASSERT_TRUE(db.ok());
  json expect;
  const std::pair<const char*, const char*> tables[] = {
      {"gaze/controller_status", "cycles"}, {"gaze/servo_apply", "servo_applies"},
      {"gaze/target_truth", "truth"},       {"gaze/target_observation", "observations"},
      {"gaze/joint_state", "joint_states"}, {"/head0/joint_states", "joint_states"},
      {"gaze/base_motion", "base_motion"},  {"gaze/gaze_goal", "goals"},
      {"gaze/gaze_event", "gaze_events"}};
  for (const auto& [topic, table] : tables) expect["counts"][topic] = db.count(std::string("SELECT count(*) FROM ") + table);
  expect["nonzero"] = {"gaze/controller_status", "gaze/servo_apply", "gaze/target_truth", "gaze/target_observation",
                       "gaze/joint_state", "/head0/joint_states"};
  expect["health_rows"] = db.count("SELECT count(*) FROM health");
  expect["health_snapshots"] = db.count("SELECT count(DISTINCT snapshot_id) FROM health");
  EXPECT_GT(expect["counts"]["gaze/joint_state"].get<int>(), 500) << "about 200 Hz for 4 s";
  json js = json::array();
  for (const auto& r : db.rows("SELECT stamp_ns, n_joints, q1_rad, q2_rad, q3_rad, q4_rad, q5_rad, q6_rad, q7_rad, q8_rad, "
                               "qd1_rad_s, qd2_rad_s, qd3_rad_s, qd4_rad_s, qd5_rad_s, qd6_rad_s, qd7_rad_s, qd8_rad_s "
                               "FROM joint_states")) {
    const int n = std::stoi(r[1].get<std::string>());
    json pos = json::array(), vel = json::array();
    for (int i = 0; i < n; ++i) {
      pos.push_back(r[2 + static_cast<size_t>(i)]);
      vel.push_back(r[10 + static_cast<size_t>(i)]);
    }
    js.push_back({{"stamp_ns", r[0]}, {"position", pos}, {"velocity", vel}});
  }
  expect["joint_states"] = js;
  expect["joint_names"] = joint_names();
  expect["ros_topic"] = "/head0/joint_states";
  expect["robot_description_topic"] = "/head0/robot_description";
  expect["urdf_path"] = gaze::load_config(gaze::testing::source_dir() + "/config/gaze.yaml").model.urdf_path;
  json cycles = json::array();
  for (const auto& r : db.rows("SELECT controller_id, cycle FROM cycles")) {
    cycles.push_back({std::stoll(r[0].get<std::string>()), std::stoll(r[1].get<std::string>())});
  }
  expect["cycles"] = cycles;
  write_file(dir + "/expect.json", expect.dump());

  const auto [rc, out] = run_reader("full", mcap, dir + "/expect.json", dir);
  EXPECT_EQ(rc, 0) << out;
  std::cout << out;
}

TEST_F(Mcap, AKilledMonitorLeavesEveryCompleteChunkReadable) {
  const std::string dir = gaze::testing::test_dir("mcap_kill");
  ProcessGroup g;
  const System sys = start_system(g, dir, 30.0);
  const std::string mcap = dir + "/rec/recording.mcap";
  // Until the first chunk is written (the file grows past its schemas and
  // channels), then 3 s more: about three more chunks, the kill in the fourth.
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  auto size = [&] {
    std::error_code ec;
    const auto n = fs::file_size(mcap, ec);
    return ec ? uintmax_t{0} : n;
  };
  while (std::chrono::steady_clock::now() < deadline && size() == 0) std::this_thread::sleep_for(50ms);
  std::this_thread::sleep_for(200ms);
  const uintmax_t schemas_only = size();
  while (std::chrono::steady_clock::now() < deadline && size() <= schemas_only) std::this_thread::sleep_for(50ms);
  ASSERT_GT(size(), schemas_only) << "no chunk written\n" << ProcessGroup::read_file(dir + "/gaze_monitor.log");
  std::this_thread::sleep_for(3000ms);
  ASSERT_TRUE(g.alive(sys.mon)) << ProcessGroup::read_file(dir + "/gaze_monitor.log");
  const int64_t kill_ns = realtime_ns();
  g.signal(sys.mon, SIGKILL);
  const int st = g.wait(sys.mon, 5000ms);
  g.stop_all(3000ms);
  ASSERT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL);

  const Db db(dir + "/rec/recording.sqlite");
  ASSERT_TRUE(db.ok());
  json expect;
  json stamps = json::array();
  for (const auto& r : db.rows("SELECT stamp_ns FROM joint_states ORDER BY rowid")) stamps.push_back(r[0]);
  expect["joint_state_stamps"] = stamps;
  expect["kill_time_ns"] = std::to_string(kill_ns);
  expect["chunk_s"] = 1.0;        // monitor.mcap_chunk_s of config/gaze.yaml
  expect["chunk_bytes"] = 1048576;  // monitor.mcap_chunk_bytes
  expect["slack_s"] = 0.5;        // the monitor's loop (20 ms waits) and a loaded machine
  expect["joint_state_hz"] = 200;
  write_file(dir + "/expect.json", expect.dump());

  const auto [rc, out] = run_reader("cut", mcap, dir + "/expect.json", dir);
  EXPECT_EQ(rc, 0) << out;
  std::cout << out;
}

TEST_F(Mcap, TheWriterAloneNoMessagesChunksBySizeAndByAgeAndAFullDisk) {
  using gaze::monitor::McapError;
  using gaze::monitor::McapRecording;
  const std::string dir = gaze::testing::test_dir("mcap_writer");
  McapRecording::Options o;
  o.joint_names = joint_names();
  auto joint_state = [](uint64_t seq) {
    gaze_msgs_JointState js{};
    js.stamp_ns = static_cast<int64_t>(1'700'000'000'000'000'000LL + seq * 5'000'000);
    js.seq = seq;
    js.n_joints = 6;
    for (int i = 0; i < 6; ++i) js.position_rad[i] = 0.001 * static_cast<double>(seq) + i;
    return js;
  };
  auto expect_of = [](int joint_states, int statuses, int min_chunks) {
    json e;
    e["counts"] = {{"gaze/joint_state", joint_states}, {"/head0/joint_states", joint_states},
                   {"gaze/controller_status", statuses}, {"gaze/health", 0}};
    e["min_chunks"] = min_chunks;
    e["reference"] = "written";
    return e;
  };
  struct Case {
    std::string name;
    uint64_t chunk_bytes;
    double chunk_s;
    int joint_states, statuses, min_chunks;
    std::chrono::milliseconds pause;
  };
  const Case cases[] = {
      {"empty", 1 << 20, 1.0, 0, 0, 0, 0ms},
      // ~240 bytes a joint state with its mirror: 3000 of them in chunks of 4 KiB, about 170.
      {"by_size", 4096, 60.0, 3000, 100, 150, 0ms},
      // 20 joint states 30 ms apart, chunks of 50 ms: about 10.
      {"by_age", 1 << 20, 0.05, 20, 0, 5, 30ms},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    o.writer.chunk_bytes = c.chunk_bytes;
    o.writer.chunk_s = c.chunk_s;
    const std::string path = dir + "/" + c.name + ".mcap";
    {
      McapRecording rec(path, o);
      gaze_msgs_ControllerStatus st{};
      st.n_joints = 6;
      for (int i = 0; i < std::max(c.joint_states, c.statuses); ++i) {
        if (i < c.joint_states) rec.joint_state(joint_state(static_cast<uint64_t>(i)), 1'700'000'000'000'000'000LL + i);
        if (i < c.statuses) {
          st.cycle = static_cast<uint64_t>(i);
          rec.status(st, 1'700'000'000'000'000'000LL + i);
        }
        if (c.pause > 0ms) {
          std::this_thread::sleep_for(c.pause);
          rec.poll(gaze::service::monotonic_ns());
        }
      }
      rec.close({{"case", c.name}});
    }
    write_file(dir + "/" + c.name + ".json", expect_of(c.joint_states, c.statuses, c.min_chunks).dump());
    const auto [rc, out] = run_reader("full", path, dir + "/" + c.name + ".json", dir);
    EXPECT_EQ(rc, 0) << out;
    std::cout << "--- " << c.name << "\n" << out;
  }
  // A full disk: a clear error (the Recorder then stops the MCAP side and SQLite goes on).
  try {
    McapRecording rec("/dev/full", o);
    ADD_FAILURE() << "no error writing to /dev/full";
  } catch (const McapError& e) {
    EXPECT_NE(std::string(e.what()).find("write to /dev/full failed"), std::string::npos) << e.what();
  }
}

}  // namespace
