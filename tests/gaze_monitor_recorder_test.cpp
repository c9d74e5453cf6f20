// The monitor's recording retention (recorder.hpp, "Retention"), without DDS
// or threads: synthetic samples written straight into a Recorder.
#include "recorder.hpp"
#include "report.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/service.hpp"

#include <gtest/gtest.h>
#include <sys/statvfs.h>
#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

namespace {

namespace fs = std::filesystem;
using gaze::monitor::Recorder;

class RecorderRetention : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("gaze_recorder_test_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  Recorder::Options options(uint64_t max_bytes, double max_age_s = 0, int every_n = 1) const {
    Recorder::Options o;
    o.path = (dir_ / gaze::monitor::kRecordingFile).string();
    o.max_bytes = max_bytes;
    o.max_age_s = max_age_s;
    o.joint_state_every_n = every_n;
    return o;
  }

  // What is really on disk in the folder (every file, -wal included).
  uint64_t disk_bytes() const {
    uint64_t n = 0;
    for (const auto& e : fs::directory_iterator(dir_)) n += e.file_size();
    return n;
  }
  std::vector<std::string> files() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_)) out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
  }

  static gaze_msgs_JointState joint_state(uint64_t seq) {
    gaze_msgs_JointState js{};
    js.stamp_ns = static_cast<int64_t>(1'000'000'000 + seq * 5'000'000);
    js.seq = seq;
    js.n_joints = 6;
    for (int i = 0; i < 6; ++i) {
      js.position_rad[i] = 0.001 * static_cast<double>(seq + i);
      js.velocity_rad_s[i] = -0.002 * static_cast<double>(seq + i);
    }
    return js;
  }

  // rows in one table of one SQLite file
  static int64_t count(const std::string& path, const std::string& sql) {
    sqlite3* db = nullptr;
    EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK) << path;
    sqlite3_stmt* st = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    int64_t n = -1;
    if (sqlite3_step(st) == SQLITE_ROW) n = sqlite3_column_int64(st, 0);
    sqlite3_finalize(st);
    sqlite3_close(db);
    return n;
  }

  fs::path dir_;
};

constexpr uint64_t kMaxBytes = 2'000'000;
// One batch of 200 joint states (~30 KB) plus the WAL's frame headers: what
// the live segment can exceed its share by before the commit that rotates it.
constexpr uint64_t kSlackBytes = 200'000;

// Fails when rotation is disabled (rotate_if_due returning early, a limit not
// passed on): then there is one file, far above the limit.
TEST_F(RecorderRetention, RotatesAtTheSizeLimitDeletesTheOldestAndStaysBounded) {
  uint64_t peak = 0;
  {
    Recorder rec(options(kMaxBytes));
    for (uint64_t seq = 0; seq < 80'000; ++seq) {
      rec.joint_state(joint_state(seq));
      if (seq % 200 == 199) {
        rec.commit();
        peak = std::max(peak, disk_bytes());
        ASSERT_LE(disk_bytes(), kMaxBytes + kSlackBytes) << "after " << seq + 1 << " joint states";
        ASSERT_LE(rec.disk_bytes(), kMaxBytes + kSlackBytes);
      }
    }
    // ~12 MB written in all: six times the limit.
    EXPECT_GE(rec.segments_closed(), 15u);
    EXPECT_GE(rec.segments_deleted(), 11u);
    EXPECT_EQ(rec.segments_closed() - rec.segments_deleted() + 1, gaze::monitor::recording_segments(rec.path()).size());
  }
  // The disk really was used up to the limit (no early, over-eager deletion).
  EXPECT_GE(peak, kMaxBytes * 6 / 10);
  // The newest segments are kept, numbered without a gap; the oldest are gone.
  const std::vector<std::string> segs = gaze::monitor::recording_segments((dir_ / "recording.sqlite").string());
  ASSERT_GE(segs.size(), 3u);
  EXPECT_FALSE(fs::exists(dir_ / "recording.000001.sqlite"));
  EXPECT_EQ(fs::path(segs.back()).filename(), "recording.sqlite");
  for (size_t i = 0; i + 1 < segs.size(); ++i) {
    EXPECT_LE(fs::file_size(segs[i]), kMaxBytes / gaze::monitor::kSegmentsPerLimit + kSlackBytes) << segs[i];
  }
  // Each segment is a whole recording: its joint states follow the previous segment's.
  int64_t next_seq = -1;
  for (const std::string& s : segs) {
    EXPECT_EQ(count(s, "SELECT COUNT(*) FROM meta WHERE key = 'schema_version'"), 1) << s;
    if (count(s, "SELECT COUNT(*) FROM joint_states") == 0) continue;  // the live one, just rotated
    const int64_t first = count(s, "SELECT MIN(seq) FROM joint_states");
    const int64_t last = count(s, "SELECT MAX(seq) FROM joint_states");
    if (next_seq >= 0) {
      EXPECT_EQ(first, next_seq) << s;
    }
    next_seq = last + 1;
  }
  EXPECT_EQ(next_seq, 80'000);  // nothing lost at the newest end
  EXPECT_LE(disk_bytes(), kMaxBytes + kSlackBytes);
}

// MCAP beside SQLite (options.mcap): a .mcap segment beside each SQLite
// segment, closed (its footer and trailing magic written) and renamed with it,
// deleted with it, and its bytes counted in the limit. Fails when the MCAP
// segments do not rotate (one file far above the limit), are not deleted with
// their SQLite segment (orphans), or are left without their summary.
TEST_F(RecorderRetention, McapSegmentsRotateAndAreDeletedWithTheirSqliteSegments) {
  auto o = options(kMaxBytes);
  o.mcap = true;
  o.mcap_options.joint_names = {"j1", "j2", "j3", "j4", "j5", "j6"};
  o.mcap_options.writer.chunk_bytes = 64 * 1024;
  {
    Recorder rec(o);
    ASSERT_NE(rec.mcap(), nullptr);
    for (uint64_t seq = 0; seq < 80'000; ++seq) {
      rec.joint_state(joint_state(seq));
      if (seq % 200 == 199) {
        rec.commit();
        ASSERT_LE(disk_bytes(), kMaxBytes + kSlackBytes) << "after " << seq + 1 << " joint states";
        ASSERT_LE(rec.disk_bytes(), kMaxBytes + kSlackBytes);
      }
    }
    EXPECT_GE(rec.segments_closed(), 8u);
    EXPECT_GE(rec.segments_deleted(), 4u);
    EXPECT_EQ(rec.mcap_failures(), 0u);
  }
  // Every SQLite segment kept has its MCAP segment of the same number, and no other MCAP file is left.
  std::vector<std::string> sqlite_stems, mcap_stems;
  for (const std::string& f : files()) {
    const fs::path p(f);
    if (p.extension() == ".sqlite") sqlite_stems.push_back(p.stem().string());
    if (p.extension() == ".mcap") mcap_stems.push_back(p.stem().string());
  }
  EXPECT_EQ(sqlite_stems, mcap_stems);
  ASSERT_GE(mcap_stems.size(), 3u);
  EXPECT_FALSE(fs::exists(dir_ / "recording.000001.mcap"));
  // Each MCAP segment is a whole file: the leading and trailing magic (the summary and footer were written).
  const unsigned char magic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
  for (const std::string& stem : mcap_stems) {
    const fs::path p = dir_ / (stem + ".mcap");
    FILE* f = std::fopen(p.c_str(), "rb");
    ASSERT_NE(f, nullptr) << p;
    unsigned char head[8] = {}, tail[8] = {};
    EXPECT_EQ(std::fread(head, 1, 8, f), 8u);
    std::fseek(f, -8, SEEK_END);
    EXPECT_EQ(std::fread(tail, 1, 8, f), 8u);
    std::fclose(f);
    EXPECT_EQ(std::memcmp(head, magic, 8), 0) << p;
    EXPECT_EQ(std::memcmp(tail, magic, 8), 0) << p << ": no footer";
  }
  EXPECT_LE(disk_bytes(), kMaxBytes + kSlackBytes);
}

TEST_F(RecorderRetention, WithoutLimitsItIsOneFileThatGrows) {
  {
    Recorder rec(options(0));
    for (uint64_t seq = 0; seq < 30'000; ++seq) {
      rec.joint_state(joint_state(seq));
      if (seq % 200 == 199) rec.commit();
    }
    EXPECT_EQ(rec.segments_closed(), 0u);
  }
  EXPECT_EQ(files(), std::vector<std::string>{"recording.sqlite"});
  EXPECT_GT(disk_bytes(), kMaxBytes);
}

TEST_F(RecorderRetention, DeletesSegmentsOlderThanTheAgeLimit) {
  const double max_age_s = 0.8;  // segments of 0.2 s
  Recorder rec(options(0, max_age_s));
  const auto start = std::chrono::steady_clock::now();
  uint64_t seq = 0;
  while (std::chrono::steady_clock::now() - start < std::chrono::milliseconds(3000)) {
    for (int i = 0; i < 20; ++i) rec.joint_state(joint_state(seq++));
    rec.commit();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_GE(rec.segments_closed(), 8u);
  EXPECT_GE(rec.segments_deleted(), 4u);
  // Kept: segments started within max_age_s, at most kSegmentsPerLimit + the live one.
  const auto segs = gaze::monitor::recording_segments(rec.path());
  EXPECT_LE(segs.size(), static_cast<size_t>(gaze::monitor::kSegmentsPerLimit + 1));
  EXPECT_FALSE(fs::exists(dir_ / "recording.000001.sqlite"));
}

TEST_F(RecorderRetention, DownsamplingKeepsOneJointStateInN) {
  {
    Recorder rec(options(0, 0, 10));
    for (uint64_t seq = 0; seq < 1000; ++seq) rec.joint_state(joint_state(seq));
    EXPECT_EQ(rec.joint_states_seen(), 1000u);
    EXPECT_EQ(rec.joint_states_written(), 100u);
  }
  const std::string db = (dir_ / "recording.sqlite").string();
  EXPECT_EQ(count(db, "SELECT COUNT(*) FROM joint_states"), 100);
  EXPECT_EQ(count(db, "SELECT COUNT(*) FROM joint_states WHERE seq % 10 != 0"), 0);
  EXPECT_EQ(count(db, "SELECT MIN(seq) FROM joint_states"), 0);
  EXPECT_EQ(count(db, "SELECT MAX(seq) FROM joint_states"), 990);
  EXPECT_EQ(count(db, "SELECT COUNT(*) FROM meta WHERE key = 'joint_state_every_n' AND value = '10'"), 1);
}

TEST_F(RecorderRetention, OverwriteRemovesOldSegmentsAndWithoutItRefuses) {
  {
    Recorder rec(options(kMaxBytes));
    for (uint64_t seq = 0; seq < 20'000; ++seq) {
      rec.joint_state(joint_state(seq));
      if (seq % 200 == 199) rec.commit();
    }
    ASSERT_GE(rec.segments_closed(), 1u);
  }
  // Only the closed segments left: still a recording.
  fs::remove(dir_ / "recording.sqlite");
  EXPECT_THROW(Recorder rec(options(kMaxBytes)), std::runtime_error);
  Recorder::Options o = options(kMaxBytes);
  o.overwrite = true;
  { Recorder rec(o); }
  EXPECT_EQ(files(), std::vector<std::string>{"recording.sqlite"});
}

// The report of a finished run covers every segment kept, oldest first.
TEST_F(RecorderRetention, TheReportCoversTheSegmentsKept) {
  const gaze::GazeConfig config = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
  const int dof = config.head->dof();
  {
    Recorder rec(options(kMaxBytes));
    rec.meta("trajectory", "synthetic");
    gaze_msgs_ControllerStatus st{};
    st.controller_id = 1;
    st.n_joints = static_cast<uint32_t>(dof);
    std::strncpy(st.status_text, "TRACKING", sizeof st.status_text - 1);
    st.status = 1;
    for (uint64_t c = 0; c < 12'000; ++c) {
      st.cycle = c;
      st.cycle_time_ns = static_cast<int64_t>(2'000'000'000 + c * 30'000'000);
      st.command_publish_time_ns = st.cycle_time_ns + 100'000;
      for (int i = 0; i < dof; ++i) st.q_rad[i] = 0.01 * std::sin(0.01 * static_cast<double>(c) + i);
      gaze::monitor::CycleRow row;
      row.status = &st;
      row.owner = true;
      row.monitor_receive_ns = st.cycle_time_ns;
      rec.cycle(row);  // commits every batch_cycles
    }
    ASSERT_GE(rec.segments_deleted(), 1u);
  }
  const std::string db = (dir_ / "recording.sqlite").string();
  const auto segs = gaze::monitor::recording_segments(db);
  ASSERT_GE(segs.size(), 2u);
  int64_t kept = 0;
  for (const std::string& s : segs) kept += count(s, "SELECT COUNT(*) FROM cycles");
  const nlohmann::json j = gaze::monitor::summarize_recording(db, config);
  EXPECT_EQ(j["cycles"].get<int64_t>(), kept);
  EXPECT_LT(kept, 12'000);
  EXPECT_EQ(j["recording_segments"].get<int64_t>(), static_cast<int64_t>(segs.size()));
  EXPECT_GE(j["recording_segments_deleted"].get<int64_t>(), 1);
  // Its duration runs from the oldest kept cycle to the last one.
  EXPECT_NEAR(j["duration_s"].get<double>(), static_cast<double>(kept - 1) * 0.030, 1e-6);
}

}  // namespace

namespace {

TEST_F(RecorderRetention, TheFreeSpaceUnderTheRecordingIsTheFileSystemsAndLowBelowTheThreshold) {
  // The reference: statvfs of the folder, read here just before and just after
  // the recorder looks (other tests write meanwhile): within that, and 1 MB.
  auto statvfs_free = [&] {
    struct statvfs v {};
    EXPECT_EQ(statvfs(dir_.c_str(), &v), 0);
    return static_cast<double>(v.f_bavail) * static_cast<double>(v.f_frsize);
  };
  const double free_ref = statvfs_free();
  for (const bool low : {false, true}) {
    auto o = options(0);
    o.overwrite = true;
    // A threshold far below and far above what this disk has free.
    o.low_free_bytes = low ? static_cast<uint64_t>(free_ref * 2 + 1e9) : static_cast<uint64_t>(free_ref * 0.5);
    Recorder rec(o);
    EXPECT_EQ(rec.free_bytes(), UINT64_MAX) << "known before it was looked at";
    const double before = statvfs_free();
    rec.maybe_commit(gaze::service::monotonic_ns());
    const double after = statvfs_free();
    EXPECT_GE(static_cast<double>(rec.free_bytes()), std::min(before, after) - 1e6);
    EXPECT_LE(static_cast<double>(rec.free_bytes()), std::max(before, after) + 1e6);
    EXPECT_EQ(rec.low_space(), low) << rec.free_bytes() << " bytes free, threshold " << o.low_free_bytes;
  }
  auto never = options(0);
  never.overwrite = true;
  never.low_free_bytes = 0;  // 0: never low
  Recorder rec(never);
  rec.maybe_commit(gaze::service::monotonic_ns());
  EXPECT_FALSE(rec.low_space());
}

// A full disk under the recording (a 6 MB tmpfs filled to the last byte):
// the recorder pauses instead of throwing (the monitor used to exit 1 and
// restart every second until there was room, its metrics and web view gone
// with it), drops and counts what comes meanwhile, resumes once there is
// room, and starts a new MCAP segment (the old one keeps its complete
// chunks). Judged on the files: every sample before and after the fault is
// there, and the rows missing are exactly the ones it counted. Root only (a
// mount); fails when a write error escapes, when it never resumes, or when
// the count is wrong.
TEST_F(RecorderRetention, AFullDiskPausesTheRecordingWhichResumesWhenThereIsRoom) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root (a tmpfs mount)";
  if (std::system(("mount -t tmpfs -o size=6m gaze-full-disk-test " + dir_.string() + " 2>/dev/null").c_str()) != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here (no CAP_SYS_ADMIN?)";
  }
  struct Unmount {
    fs::path d;
    ~Unmount() { std::system(("umount " + d.string() + " 2>/dev/null").c_str()); }
  } unmount{dir_};
  auto o = options(0);
  o.mcap = true;
  o.mcap_options.joint_names = {"j1", "j2", "j3", "j4", "j5", "j6"};
  o.mcap_options.writer.chunk_bytes = 16 * 1024;
  o.low_free_bytes = 1000000;  // 1 MB of the 6 MB tmpfs
  const fs::path fill = dir_ / "fill";
  uint64_t dropped = 0, seq = 0;
  {
    Recorder rec(o);
    auto write = [&](uint64_t n) {
      for (uint64_t k = 0; k < n; ++k, ++seq) {
        rec.joint_state(joint_state(seq));
        if (seq % 200 == 199) rec.commit();
      }
      rec.commit();
    };
    write(2000);
    ASSERT_FALSE(rec.paused());
    // Fill the file system to the last byte.
    {
      FILE* f = std::fopen(fill.c_str(), "wb");
      ASSERT_NE(f, nullptr);
      std::vector<char> block(64 * 1024, 'x');
      while (std::fwrite(block.data(), 1, block.size(), f) == block.size()) {
      }
      std::fclose(f);
    }
    write(20000);  // ~3 MB of rows: far more than any page SQLite has left
    EXPECT_TRUE(rec.paused());
    rec.maybe_commit(gaze::service::monotonic_ns() + 1'000'000'000);
    EXPECT_TRUE(rec.low_space()) << "a full disk not seen as low: " << rec.free_bytes() << " bytes free";
    EXPECT_EQ(rec.pauses(), 1u);
    EXPECT_GT(rec.samples_dropped(), 10000u);
    // Still full: no resume, however often it is asked.
    rec.maybe_commit(gaze::service::monotonic_ns() + 2'000'000'000);
    EXPECT_TRUE(rec.paused());
    fs::remove(fill);
    rec.maybe_commit(gaze::service::monotonic_ns() + 4'000'000'000);
    EXPECT_FALSE(rec.paused()) << "not resumed with the disk free again";
    EXPECT_FALSE(rec.low_space()) << rec.free_bytes() << " bytes free of 6 MB";
    write(2000);
    EXPECT_FALSE(rec.paused());
    dropped = rec.samples_dropped();
  }
  // What the files hold, independently of the recorder's counters.
  const auto segs = gaze::monitor::recording_segments((dir_ / gaze::monitor::kRecordingFile).string());
  int64_t rows = 0;
  bool first_kept = false, last_kept = false;
  for (const std::string& s : segs) {
    rows += count(s, "SELECT COUNT(*) FROM joint_states");
    first_kept = first_kept || count(s, "SELECT COUNT(*) FROM joint_states WHERE seq < 2000") == 2000;
    last_kept = last_kept || count(s, "SELECT COUNT(*) FROM joint_states WHERE seq >= 22000") == 2000;
  }
  EXPECT_EQ(static_cast<uint64_t>(rows) + dropped, seq) << "rows missing that were not counted as dropped";
  EXPECT_TRUE(first_kept) << "samples committed before the disk filled were lost";
  EXPECT_TRUE(last_kept) << "samples after the disk had room again are missing";
  // The MCAP side: the failed file was closed with its segment, and a whole new one was written after the resume.
  ASSERT_TRUE(fs::exists(dir_ / "recording.000001.mcap"));
  ASSERT_TRUE(fs::exists(dir_ / "recording.mcap"));
  const unsigned char magic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
  FILE* f = std::fopen((dir_ / "recording.mcap").c_str(), "rb");
  ASSERT_NE(f, nullptr);
  unsigned char head[8] = {}, tail[8] = {};
  EXPECT_EQ(std::fread(head, 1, 8, f), 8u);
  std::fseek(f, -8, SEEK_END);
  EXPECT_EQ(std::fread(tail, 1, 8, f), 8u);
  std::fclose(f);
  EXPECT_EQ(std::memcmp(head, magic, 8), 0);
  EXPECT_EQ(std::memcmp(tail, magic, 8), 0) << "the MCAP segment after the resume has no footer";
}

}  // namespace
