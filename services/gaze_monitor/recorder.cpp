#include "recorder.hpp"

#include "gaze/servo_core.hpp"

#include "gaze/dds/dds.hpp"
#include "gaze/dds/service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <numbers>
#include <stdexcept>

namespace gaze::monitor {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

// Per-joint columns: prefix1suffix .. prefix8suffix.
std::vector<Column> joint_columns(const char* prefix, const char* suffix) {
  static std::deque<std::string> names;  // owns the strings the Columns point to (stable addresses)
  std::vector<Column> cols;
  for (int i = 1; i <= gaze_msgs_MAX_JOINTS; ++i) {
    names.push_back(std::string(prefix) + std::to_string(i) + suffix);
    cols.push_back({names.back().c_str(), "REAL"});
  }
  return cols;
}

std::vector<Column> concat(std::initializer_list<std::vector<Column>> parts) {
  std::vector<Column> out;
  for (const auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

const std::vector<Column>& cycle_columns() {
  static const std::vector<Column> cols = [] {
    auto q = joint_columns("q", "_rad");
    auto qd = joint_columns("qd", "_rad_s");
    auto qd_cmd = joint_columns("qd_cmd", "_rad_s");
    auto w = joint_columns("w", "");
    return concat({
        {{"controller_id", "INTEGER"}, {"cycle", "INTEGER"}, {"owner", "INTEGER"}, {"chain_complete", "INTEGER"},
         {"status", "INTEGER"}, {"status_name", "TEXT"},
         {"cycle_time_ns", "INTEGER"}, {"wake_time_ns", "INTEGER"}, {"command_publish_time_ns", "INTEGER"},
         {"monitor_receive_time_ns", "INTEGER"}, {"wake_lateness_us", "REAL"}, {"compute_time_us", "REAL"},
         {"observation_is_new", "INTEGER"}, {"observation_seq", "INTEGER"}, {"observation_capture_time_ns", "INTEGER"},
         {"observation_publish_time_ns", "INTEGER"}, {"observation_receive_time_ns", "INTEGER"},
         {"observation_age_s", "REAL"},
         {"servo_receive_time_ns", "INTEGER"}, {"servo_apply_time_ns", "INTEGER"}, {"apply_result", "INTEGER"},
         {"apply_result_name", "TEXT"},
         {"capture_to_publish_ms", "REAL"}, {"publish_to_receive_ms", "REAL"}, {"receive_to_command_ms", "REAL"},
         {"capture_to_command_ms", "REAL"}, {"command_to_servo_receive_ms", "REAL"}, {"command_to_servo_ms", "REAL"},
         {"estimate_x_m", "REAL"}, {"estimate_y_m", "REAL"}, {"estimate_z_m", "REAL"},
         {"prediction_x_m", "REAL"}, {"prediction_y_m", "REAL"}, {"prediction_z_m", "REAL"},
         {"theta_pan_rad", "REAL"}, {"theta_tilt_rad", "REAL"}, {"theta_f_pan_rad", "REAL"}, {"theta_f_tilt_rad", "REAL"},
         {"dtheta_pan_rad", "REAL"}, {"dtheta_tilt_rad", "REAL"}, {"kp_pan_per_s", "REAL"}, {"kp_tilt_per_s", "REAL"},
         {"kff_pan", "REAL"}, {"kff_tilt", "REAL"}, {"k0", "REAL"}, {"h0", "REAL"},
         {"n_joints", "INTEGER"}, {"joint_state_stamp_ns", "INTEGER"}},
        q, qd, qd_cmd, w,
        {{"joint_state_qd_stamp_ns", "INTEGER"}, {"trajectory_time_s", "REAL"}, {"truth_x_m", "REAL"},
         {"truth_y_m", "REAL"}, {"truth_z_m", "REAL"}, {"pointing_error_rad", "REAL"}, {"pointing_error_deg", "REAL"},
         {"observations_accepted", "INTEGER"}, {"observations_rejected", "INTEGER"}, {"joint_states_rejected", "INTEGER"},
         // The goal in force (docs/GOALS.md) and what the pointing error above was judged against.
         {"goal_client_id", "INTEGER"}, {"goal_seq", "INTEGER"}, {"goal_mode", "TEXT"}, {"goal_state", "TEXT"},
         {"tracked_target_id", "INTEGER"}, {"goal_error_deg", "REAL"}, {"pointing_error_judge", "TEXT"},
         {"target0_pointing_error_deg", "REAL"}},
    });
  }();
  return cols;
}

const std::vector<Column>& observation_columns() {
  static const std::vector<Column> cols = {
      {"seq", "INTEGER"}, {"frame_id", "INTEGER"}, {"source", "INTEGER"}, {"capture_time_ns", "INTEGER"},
      {"publish_time_ns", "INTEGER"}, {"monitor_receive_time_ns", "INTEGER"}, {"x_m", "REAL"}, {"y_m", "REAL"},
      {"z_m", "REAL"}, {"capture_to_publish_ms", "REAL"}, {"publish_to_monitor_ms", "REAL"}, {"target_id", "INTEGER"},
      {"cov_xx_m2", "REAL"}, {"cov_xy_m2", "REAL"}, {"cov_xz_m2", "REAL"}, {"cov_yy_m2", "REAL"}, {"cov_yz_m2", "REAL"},
      {"cov_zz_m2", "REAL"}};
  return cols;
}

const std::vector<Column>& truth_columns() {
  static const std::vector<Column> cols = {
      {"stamp_ns", "INTEGER"}, {"trajectory_time_s", "REAL"}, {"x_m", "REAL"}, {"y_m", "REAL"}, {"z_m", "REAL"}};
  return cols;
}

const std::vector<Column>& base_motion_columns() {
  static const std::vector<Column> cols = {
      {"stamp_ns", "INTEGER"},      {"seq", "INTEGER"},         {"trajectory_time_s", "REAL"},
      {"x_m", "REAL"},              {"y_m", "REAL"},            {"z_m", "REAL"},
      {"roll_rad", "REAL"},         {"pitch_rad", "REAL"},      {"yaw_rad", "REAL"},
      {"wx_rad_s", "REAL"},         {"wy_rad_s", "REAL"},       {"wz_rad_s", "REAL"},
      {"vx_m_s", "REAL"},           {"vy_m_s", "REAL"},         {"vz_m_s", "REAL"},
      {"monitor_receive_time_ns", "INTEGER"}};
  return cols;
}

const std::vector<Column>& goal_columns() {
  static const std::vector<Column> cols = {
      {"client_id", "INTEGER"}, {"goal_seq", "INTEGER"}, {"stamp_ns", "INTEGER"}, {"monitor_receive_time_ns", "INTEGER"},
      {"mode", "TEXT"}, {"target_id", "INTEGER"}, {"frame", "INTEGER"}, {"x_m", "REAL"}, {"y_m", "REAL"},
      {"z_m", "REAL"}, {"pan_rad", "REAL"}, {"tilt_rad", "REAL"}, {"relative", "INTEGER"}, {"lock_mask", "INTEGER"}};
  return cols;
}

const std::vector<Column>& gaze_event_columns() {
  static const std::vector<Column> cols = {
      {"stamp_ns", "INTEGER"}, {"event_seq", "INTEGER"}, {"controller_id", "INTEGER"}, {"type", "TEXT"},
      {"client_id", "INTEGER"}, {"goal_seq", "INTEGER"}, {"mode", "TEXT"}, {"reason", "INTEGER"}, {"text", "TEXT"},
      {"error_deg", "REAL"}, {"target_id", "INTEGER"}, {"monitor_receive_time_ns", "INTEGER"}};
  return cols;
}

const std::vector<Column>& joint_state_columns() {
  static const std::vector<Column> cols = concat({
      {{"stamp_ns", "INTEGER"}, {"seq", "INTEGER"}, {"mode", "INTEGER"}, {"applied_command_seq", "INTEGER"},
       {"applied_controller_id", "INTEGER"}, {"n_joints", "INTEGER"}},
      joint_columns("q", "_rad"),
      joint_columns("qd", "_rad_s"),
  });
  return cols;
}

const std::vector<Column>& apply_columns() {
  static const std::vector<Column> cols = {
      {"command_seq", "INTEGER"}, {"controller_id", "INTEGER"}, {"command_stamp_ns", "INTEGER"},
      {"receive_time_ns", "INTEGER"}, {"apply_time_ns", "INTEGER"}, {"monitor_receive_time_ns", "INTEGER"},
      {"result", "INTEGER"}, {"result_name", "TEXT"}, {"command_to_receive_ms", "REAL"}, {"command_to_apply_ms", "REAL"},
      {"tick_wait_ms", "REAL"}, {"on_arrival", "INTEGER"}};
  return cols;
}

const std::vector<Column>& health_columns() {
  static const std::vector<Column> cols = {
      {"snapshot_id", "INTEGER"}, {"stamp_ns", "INTEGER"}, {"monitor_receive_time_ns", "INTEGER"},
      {"service", "TEXT"}, {"instance_id", "INTEGER"}, {"state", "TEXT"}, {"topic", "TEXT"},
      {"deadline_missed", "INTEGER"}, {"liveliness_lost", "INTEGER"}, {"sample_lost", "INTEGER"},
      {"incompatible_qos", "INTEGER"}, {"rejected", "INTEGER"}, {"samples", "INTEGER"}, {"alive_writers", "INTEGER"}};
  return cols;
}

const std::vector<Column>& qos_event_columns() {
  static const std::vector<Column> cols = {
      {"time_ns", "INTEGER"}, {"service", "TEXT"}, {"instance_id", "INTEGER"}, {"topic", "TEXT"},
      {"counter", "TEXT"}, {"old_value", "INTEGER"}, {"new_value", "INTEGER"}};
  return cols;
}

double ms_between(int64_t from_ns, int64_t to_ns) {
  if (from_ns <= 0 || to_ns <= 0) return std::nan("");
  return static_cast<double>(to_ns - from_ns) * 1e-6;
}

namespace fs = std::filesystem;

// DIR/recording.NNNNNN.sqlite -> NNNNNN; 0 for any other name.
uint64_t segment_index_of(const fs::path& p, const fs::path& live) {
  const std::string name = p.filename().string();
  const std::string stem = live.stem().string() + ".";  // "recording."
  const std::string ext = live.extension().string();    // ".sqlite"
  if (name.size() != stem.size() + 6 + ext.size() || name.rfind(stem, 0) != 0 ||
      name.compare(name.size() - ext.size(), ext.size(), ext) != 0) {
    return 0;
  }
  const std::string digits = name.substr(stem.size(), 6);
  if (digits.find_first_not_of("0123456789") != std::string::npos) return 0;
  return std::stoull(digits);
}

std::vector<fs::path> closed_segments(const std::string& live_path) {
  const fs::path live(live_path);
  std::vector<std::pair<uint64_t, fs::path>> found;
  std::error_code ec;
  const fs::path dir = live.has_parent_path() ? live.parent_path() : fs::path(".");
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (const uint64_t i = segment_index_of(e.path(), live); i > 0) found.emplace_back(i, e.path());
  }
  std::sort(found.begin(), found.end());
  std::vector<fs::path> out;
  for (auto& f : found) out.push_back(f.second);
  return out;
}

uint64_t size_or_zero(const std::string& path) {
  std::error_code ec;
  const auto n = fs::file_size(path, ec);
  return ec ? 0 : static_cast<uint64_t>(n);
}

void remove_db(const std::string& path) {
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(path + suffix);
}

std::string mcap_path_of(const std::string& db_path) { return fs::path(db_path).replace_extension(".mcap").string(); }

std::string prepare_path(const Recorder::Options& o) {
  const std::vector<fs::path> old = closed_segments(o.path);
  // The MCAP files of an earlier recording there (with or without MCAP now): also a recording.
  const std::string mcap = mcap_path_of(o.path);
  const std::vector<fs::path> old_mcap = closed_segments(mcap);
  if (fs::exists(o.path) || !old.empty() || fs::exists(mcap) || !old_mcap.empty()) {
    if (!o.overwrite) {
      throw std::runtime_error(o.path + ": a recording exists already; choose another --out folder or pass --overwrite");
    }
    remove_db(o.path);
    for (const fs::path& p : old) remove_db(p.string());
    fs::remove(mcap);
    for (const fs::path& p : old_mcap) fs::remove(p);
  }
  return o.path;
}

// Text fields of IDL samples are fixed arrays: never trust their terminator.
template <size_t N>
std::string_view bounded(const char (&s)[N]) {
  return std::string_view(s, strnlen(s, N));
}

bool create_schema(Database& db) {
  db.exec("PRAGMA journal_mode=WAL");
  db.exec("PRAGMA synchronous=NORMAL");
  db.exec("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)");
  db.exec(create_table_sql("cycles", cycle_columns()));
  db.exec(create_table_sql("observations", observation_columns()));
  db.exec(create_table_sql("truth", truth_columns()));
  db.exec(create_table_sql("joint_states", joint_state_columns()));
  db.exec(create_table_sql("base_motion", base_motion_columns()));
  db.exec(create_table_sql("servo_applies", apply_columns()));
  db.exec(create_table_sql("health", health_columns()));
  db.exec(create_table_sql("qos_events", qos_event_columns()));
  db.exec(create_table_sql("goals", goal_columns()));
  db.exec(create_table_sql("gaze_events", gaze_event_columns()));
  db.exec("CREATE INDEX IF NOT EXISTS cycles_by_controller ON cycles (controller_id, cycle)");
  db.exec("CREATE INDEX IF NOT EXISTS cycles_by_time ON cycles (cycle_time_ns)");
  db.exec("CREATE INDEX IF NOT EXISTS health_by_service ON health (service, instance_id, snapshot_id)");
  return true;
}

}  // namespace

const char* apply_result_name(uint32_t result) { return gaze::servo::verdict_name(result); }

const char* goal_mode_name(uint32_t mode) {
  return mode < static_cast<uint32_t>(kGoalModeCount) ? to_string(static_cast<GoalMode>(mode)) : "UNKNOWN";
}
const char* goal_state_name(uint32_t state) {
  return state <= static_cast<uint32_t>(GoalState::kSuspended) ? to_string(static_cast<GoalState>(state)) : "UNKNOWN";
}
const char* gaze_event_type_name(uint32_t type) {
  return type <= static_cast<uint32_t>(GazeEventType::kEgomotionResumed) ? to_string(static_cast<GazeEventType>(type))
                                                                          : "UNKNOWN";
}

CycleLatencies latencies(const gaze_msgs_ControllerStatus& st, const gaze_msgs_ServoApply* apply) {
  CycleLatencies l{};
  const bool obs = st.observation_seq != 0;
  const double none = std::nan("");
  l.capture_to_publish_ms = obs ? ms_between(st.observation_capture_time_ns, st.observation_publish_time_ns) : none;
  l.publish_to_receive_ms = obs ? ms_between(st.observation_publish_time_ns, st.observation_receive_time_ns) : none;
  l.receive_to_command_ms = obs ? ms_between(st.observation_receive_time_ns, st.command_publish_time_ns) : none;
  l.capture_to_command_ms = obs ? ms_between(st.observation_capture_time_ns, st.command_publish_time_ns) : none;
  const bool applied = apply && (apply->result == gaze_msgs_APPLY_OK || apply->result == gaze_msgs_APPLY_CLAMPED);
  l.command_to_servo_receive_ms = apply ? ms_between(st.command_publish_time_ns, apply->receive_time_ns) : none;
  l.command_to_servo_ms = applied ? ms_between(st.command_publish_time_ns, apply->apply_time_ns) : none;
  l.wake_lateness_us = st.wake_time_ns > 0 && st.cycle_time_ns > 0
                           ? static_cast<double>(st.wake_time_ns - st.cycle_time_ns) * 1e-3
                           : none;
  return l;
}

std::vector<std::string> recording_segments(const std::string& db_path) {
  std::vector<std::string> out;
  if (fs::path(db_path).filename() == kRecordingFile) {
    for (const fs::path& p : closed_segments(db_path)) out.push_back(p.string());
  }
  out.push_back(db_path);
  return out;
}

struct Recorder::Segment {
  explicit Segment(const std::string& path)
      : db(path, Database::Mode::kCreate),
        schema_ready(create_schema(db)),
        meta(db.prepare("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)")),
        cycle(db.prepare(insert_sql("cycles", cycle_columns()))),
        observation(db.prepare(insert_sql("observations", observation_columns()))),
        truth(db.prepare(insert_sql("truth", truth_columns()))),
        joint_state(db.prepare(insert_sql("joint_states", joint_state_columns()))),
        base_motion(db.prepare(insert_sql("base_motion", base_motion_columns()))),
        apply(db.prepare(insert_sql("servo_applies", apply_columns()))),
        health(db.prepare(insert_sql("health", health_columns()))),
        qos_event(db.prepare(insert_sql("qos_events", qos_event_columns()))),
        goal(db.prepare(insert_sql("goals", goal_columns()))),
        gaze_event(db.prepare(insert_sql("gaze_events", gaze_event_columns()))) {}
  Database db;        // declared first: closed after its statements
  bool schema_ready;  // the schema exists before the statements are prepared
  Statement meta, cycle, observation, truth, joint_state, base_motion, apply, health, qos_event, goal, gaze_event;
};

Recorder::Recorder(const Options& options) : options_(options) {
  if (options_.joint_state_every_n < 1) {
    throw std::invalid_argument("Recorder: joint_state_every_n must be >= 1, got " +
                                std::to_string(options_.joint_state_every_n));
  }
  prepare_path(options_);
  folder_ = fs::absolute(fs::path(options_.path)).parent_path();
  if (options_.mcap) mcap_path_ = mcap_path_of(options_.path);
  open_segment();
  open_mcap();  // throws McapError (a bad folder): start-up fails like SQLite's
  meta("schema_version", std::to_string(kSchemaVersion));
  meta("joint_state_every_n", std::to_string(options_.joint_state_every_n));
  meta("recording_max_bytes", std::to_string(options_.max_bytes));
  meta("recording_max_age_s", std::to_string(options_.max_age_s));
  meta("segment_index", "0");  // replayed, then overwritten, in every new segment
}

void Recorder::open_segment() {
  seg_ = std::make_unique<Segment>(options_.path);
  segment_start_mono_ns_ = service::monotonic_ns();
  data_in_segment_ = false;
  if (meta_rows_.empty()) return;
  begin();
  for (const auto& [k, v] : meta_rows_) seg_->meta.text(k).text(v).execute();
  seg_->meta.text("segment_index").text(std::to_string(next_segment_index_ - 1)).execute();
  seg_->meta.text("segments_deleted").text(std::to_string(segments_deleted_)).execute();
  commit_batch();
}

uint64_t Recorder::live_bytes() const {
  return size_or_zero(options_.path) + size_or_zero(options_.path + "-wal") + (mcap_ ? mcap_->bytes() : 0);
}

uint64_t Recorder::disk_bytes() const {
  uint64_t n = live_bytes();
  for (const Closed& c : closed_) n += c.bytes + c.mcap_bytes;
  return n;
}

void Recorder::open_mcap() {
  if (!options_.mcap) return;
  mcap_ = std::make_unique<McapRecording>(mcap_path_, options_.mcap_options);
}

void Recorder::close_mcap() {
  if (!mcap_) return;
  try {
    mcap_->close(meta_rows_);
  } catch (const McapError& e) {
    spdlog::error("recording: {} (the MCAP file has no summary; its complete chunks stay readable)", e.what());
    ++mcap_failures_;
  }
  mcap_.reset();
}

template <class F>
void Recorder::to_mcap(F&& f) {
  if (!mcap_) return;
  try {
    f(*mcap_);
  } catch (const McapError& e) {
    // Disk full or the like: SQLite goes on; the MCAP file keeps its complete chunks.
    spdlog::error("recording: {}; no more MCAP in this segment (SQLite goes on; a new MCAP segment starts with the next "
                  "SQLite segment)", e.what());
    ++mcap_failures_;
    mcap_.reset();
  }
}

void Recorder::enforce_retention(int64_t now_mono_ns, uint64_t room_bytes) {
  auto total_closed = [&] {
    uint64_t n = 0;
    for (const Closed& c : closed_) n += c.bytes + c.mcap_bytes;
    return n;
  };
  while (!closed_.empty()) {
    const Closed& oldest = closed_.front();
    const bool too_big = options_.max_bytes > 0 && total_closed() + room_bytes > options_.max_bytes;
    const bool too_old = options_.max_age_s > 0 &&
                         static_cast<double>(now_mono_ns - oldest.start_mono_ns) * 1e-9 > options_.max_age_s;
    if (!too_big && !too_old) break;
    std::error_code ec;
    fs::remove(oldest.path, ec);
    if (ec) spdlog::error("recording: cannot delete the old segment {}: {}", oldest.path, ec.message());
    else spdlog::info("recording: deleted the oldest segment {} ({})", oldest.path, too_big ? "size limit" : "age limit");
    if (!oldest.mcap_path.empty()) {
      fs::remove(oldest.mcap_path, ec);
      if (ec) spdlog::error("recording: cannot delete the old segment {}: {}", oldest.mcap_path, ec.message());
    }
    ++segments_deleted_;
    closed_.erase(closed_.begin());
  }
}

void Recorder::rotate_if_due(int64_t now_mono_ns) {
  if (!rotating() || in_transaction_ || closing_) return;
  const uint64_t segment_bytes = options_.max_bytes / kSegmentsPerLimit;
  const double segment_s = options_.max_age_s / kSegmentsPerLimit;
  const uint64_t live = live_bytes();
  const double age_s = static_cast<double>(now_mono_ns - segment_start_mono_ns_) * 1e-9;
  const bool full = data_in_segment_ && options_.max_bytes > 0 && live >= segment_bytes;
  const bool old = data_in_segment_ && options_.max_age_s > 0 && age_s >= segment_s;
  if (full || old) {
    rotate(now_mono_ns, full ? "size" : "age");
  } else {
    const uint64_t deleted = segments_deleted_;
    enforce_retention(now_mono_ns, options_.max_bytes > 0 ? std::max(live, segment_bytes) : 0);
    if (segments_deleted_ != deleted) seg_->meta.text("segments_deleted").text(std::to_string(segments_deleted_)).execute();
  }
}

void Recorder::rotate(int64_t now_mono_ns, const char* why) {
  const double age_s = static_cast<double>(now_mono_ns - segment_start_mono_ns_) * 1e-9;
  seg_.reset();  // closes the file: checkpoints the WAL and removes -wal/-shm
  char name[32];
  std::snprintf(name, sizeof name, ".%06llu", static_cast<unsigned long long>(next_segment_index_));
  const fs::path live_path(options_.path);
  const fs::path closed_path =
      live_path.parent_path() / (live_path.stem().string() + name + live_path.extension().string());
  fs::rename(live_path, closed_path);
  closed_.push_back({closed_path.string(), size_or_zero(closed_path.string()), segment_start_mono_ns_, "", 0});
  ++next_segment_index_;
  // The live MCAP file goes with it, also one whose writer failed (its complete chunks stay readable).
  close_mcap();
  std::error_code ec;
  if (!mcap_path_.empty() && fs::exists(mcap_path_, ec)) {
    const fs::path mcap_live(mcap_path_);
    const fs::path mcap_closed = mcap_live.parent_path() / (mcap_live.stem().string() + name + ".mcap");
    fs::rename(mcap_live, mcap_closed, ec);
    if (ec) spdlog::error("recording: cannot rename {}: {}", mcap_path_, ec.message());
    closed_.back().mcap_path = ec ? mcap_path_ : mcap_closed.string();
    closed_.back().mcap_bytes = size_or_zero(closed_.back().mcap_path);
  }
  spdlog::info("recording: segment {} closed ({} bytes, {:.0f} s; {})", closed_path.string(), closed_.back().bytes, age_s,
               why);
  // Room for a full live segment, so the total stays within max_bytes.
  enforce_retention(now_mono_ns, options_.max_bytes / kSegmentsPerLimit);
  open_segment();
  try {
    open_mcap();
  } catch (const McapError& e) {
    spdlog::error("recording: {}; no MCAP in this segment (SQLite goes on)", e.what());
    ++mcap_failures_;
  }
}

Recorder::~Recorder() {
  closing_ = true;
  try {
    commit();
  } catch (const std::exception& e) {
    spdlog::error("recording: last commit failed: {}", e.what());
  }
  close_mcap();
}

void Recorder::begin() {
  if (in_transaction_) return;
  if (!seg_) open_segment();  // a segment that could not be opened (a full disk) is tried again
  seg_->db.exec("BEGIN");
  in_transaction_ = true;
  batch_start_mono_ns_ = service::monotonic_ns();
}

void Recorder::commit() {
  guarded([&] { commit_batch(); }, false);
}

void Recorder::commit_batch() {
  if (!in_transaction_) return;
  seg_->db.exec("COMMIT");
  in_transaction_ = false;
  cycles_committed_ = cycles_written_;
  batch_cycles_now_ = 0;
  batch_rows_ = 0;
  rotate_if_due(service::monotonic_ns());
}

void Recorder::check_room(int64_t now_mono_ns) {
  if (now_mono_ns - last_room_check_mono_ns_ < 1000000000) return;
  last_room_check_mono_ns_ = now_mono_ns;
  std::error_code ec;
  const fs::space_info room = fs::space(folder_, ec);
  if (ec) {
    free_bytes_ = UINT64_MAX;  // not known: no resume on an old figure
    return;
  }
  free_bytes_ = room.available;
  const bool low = options_.low_free_bytes > 0 && free_bytes_ < options_.low_free_bytes;
  if (low && !low_space_) {
    spdlog::warn("recording: disk LOW, {:.1f} MB free under {} (below monitor.recording_low_free_mb = {:.0f} MB); the "
                 "recording pauses when it is full: make room, or lower monitor.recording_max_mb",
                 static_cast<double>(free_bytes_) * 1e-6, folder_.string(),
                 static_cast<double>(options_.low_free_bytes) * 1e-6);
  } else if (!low && low_space_) {
    spdlog::info("recording: disk space back, {:.1f} MB free under {}", static_cast<double>(free_bytes_) * 1e-6,
                 folder_.string());
  }
  low_space_ = low;
}

void Recorder::maybe_commit(int64_t now_mono_ns) {
  check_room(now_mono_ns);
  if (paused_) {
    try_resume(now_mono_ns);
    return;
  }
  to_mcap([&](McapRecording& m) { m.poll(now_mono_ns); });  // a chunk older than mcap_chunk_s is finished
  guarded([&] {
    if (!in_transaction_) {
      rotate_if_due(now_mono_ns);  // the age limit also applies when nothing is written
      return;
    }
    // Full batches commit in cycle(); this bounds the age of a batch when cycles stop.
    if (static_cast<double>(now_mono_ns - batch_start_mono_ns_) * 1e-9 >= options_.max_batch_age_s) commit_batch();
  }, false);
}

template <class F>
void Recorder::guarded(F&& f, bool a_sample) {
  if (paused_) {
    if (a_sample) ++samples_dropped_;
    return;
  }
  try {
    f();
  } catch (const SqliteError& e) {
    pause(e.what());
    if (a_sample) ++samples_dropped_;  // the one that failed
  } catch (const std::filesystem::filesystem_error& e) {  // a rotation's rename
    pause(e.what());
    if (a_sample) ++samples_dropped_;
  }
}

void Recorder::pause(const std::string& why) {
  // The open batch is lost (rolled back: SQLite may have done it already).
  samples_dropped_ += batch_rows_ + static_cast<uint64_t>(batch_cycles_now_);
  cycles_written_ = cycles_committed_;
  if (in_transaction_ && seg_) {
    try {
      seg_->db.exec("ROLLBACK");
    } catch (const SqliteError&) {
      // already rolled back by SQLite
    }
  }
  in_transaction_ = false;
  batch_cycles_now_ = 0;
  batch_rows_ = 0;
  paused_ = true;
  ++pauses_;
  paused_since_mono_ns_ = service::monotonic_ns();
  last_resume_try_mono_ns_ = paused_since_mono_ns_;
  spdlog::error("recording PAUSED: {}; the open batch and every sample until it can write again are dropped and "
                "counted (tried again every second once {} MB are free; monitor.recording_max_mb bounds a recording)",
                why, kResumeFreeBytes / 1000000);
}

void Recorder::try_resume(int64_t now_mono_ns) {
  if (now_mono_ns - last_resume_try_mono_ns_ < 1000000000) return;
  last_resume_try_mono_ns_ = now_mono_ns;
  // check_room() has just looked (maybe_commit calls it first); not known: stay paused.
  if (free_bytes_ == UINT64_MAX || free_bytes_ < kResumeFreeBytes) return;
  const double paused_s = static_cast<double>(now_mono_ns - paused_since_mono_ns_) * 1e-9;
  paused_ = false;
  guarded([&] {
    begin();
    seg_->meta.text("recording_pauses").text(std::to_string(pauses_)).execute();
    seg_->meta.text("samples_dropped").text(std::to_string(samples_dropped_)).execute();
    commit_batch();
  }, false);
  if (paused_) return;  // still failing: paused again (logged)
  spdlog::warn("recording resumed after {:.1f} s paused: {} samples dropped so far ({} pauses)", paused_s, samples_dropped_,
               pauses_);
  if (options_.mcap && !mcap_) {
    // The MCAP side failed with the disk: a new MCAP segment, with the SQLite one.
    guarded([&] { rotate(now_mono_ns, "resumed"); }, false);
  }
}

void Recorder::meta(const std::string& key, const std::string& value) {
  meta_rows_[key] = value;  // kept while paused: written into the next segment
  guarded([&] {
    begin();
    seg_->meta.text(key).text(value).execute();
  });
}

void Recorder::cycle(const CycleRow& r) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    const gaze_msgs_ControllerStatus& s = *r.status;
    const gaze_msgs_ServoApply* a = r.apply;
    const CycleLatencies l = latencies(s, a);
    const uint32_t n = s.n_joints;
    Statement& st = seg_->cycle;
    st.i64(s.controller_id).i64(static_cast<int64_t>(s.cycle)).i64(r.owner ? 1 : 0).i64(a ? 1 : 0);
    st.i64(s.status).text(bounded(s.status_text));
    st.i64(s.cycle_time_ns).i64(s.wake_time_ns).i64(s.command_publish_time_ns).i64(r.monitor_receive_ns);
    st.f64(l.wake_lateness_us).f64(s.compute_time_us);
    const bool obs = s.observation_seq != 0;
    st.i64(s.observation_is_new ? 1 : 0).i64(static_cast<int64_t>(s.observation_seq));
    st.i64_if(obs, s.observation_capture_time_ns).i64_if(obs, s.observation_publish_time_ns);
    st.i64_if(obs, s.observation_receive_time_ns).f64_if(obs, s.observation_age_s);
    st.i64_if(a, a ? a->receive_time_ns : 0).i64_if(a && a->apply_time_ns > 0, a ? a->apply_time_ns : 0);
    st.i64_if(a, a ? a->result : 0);
    if (a) st.text(apply_result_name(a->result));
    else st.null();
    st.f64(l.capture_to_publish_ms).f64(l.publish_to_receive_ms).f64(l.receive_to_command_ms).f64(l.capture_to_command_ms);
    st.f64(l.command_to_servo_receive_ms).f64(l.command_to_servo_ms);
    for (double v : s.estimate_m) st.f64(v);
    for (double v : s.prediction_m) st.f64(v);
    st.f64(s.theta_rad[0]).f64(s.theta_rad[1]).f64(s.theta_f_rad[0]).f64(s.theta_f_rad[1]);
    st.f64(s.dtheta_rad[0]).f64(s.dtheta_rad[1]).f64(s.kp_per_s[0]).f64(s.kp_per_s[1]);
    st.f64(s.kff[0]).f64(s.kff[1]).f64(s.k0).f64(s.h0);
    st.i64(n).i64(s.joint_state_stamp_ns);
    for (uint32_t i = 0; i < gaze_msgs_MAX_JOINTS; ++i) st.f64_if(i < n, s.q_rad[i]);
    const JointStateBuffer::Sample* js = r.joint_state;
    for (uint32_t i = 0; i < gaze_msgs_MAX_JOINTS; ++i) st.f64_if(js && i < js->n_joints && i < n, js ? js->velocity_rad_s[i] : 0.0);
    for (uint32_t i = 0; i < gaze_msgs_MAX_JOINTS; ++i) st.f64_if(i < n, s.qd_cmd_rad_s[i]);
    for (uint32_t i = 0; i < gaze_msgs_MAX_JOINTS; ++i) st.f64_if(i < n, s.w[i]);
    st.i64_if(js, js ? js->stamp_ns : 0);
    st.f64_if(r.has_truth, r.truth.trajectory_time_s);
    for (int i = 0; i < 3; ++i) st.f64_if(r.has_truth, r.truth.position_m[i]);
    const bool judged = std::isfinite(r.pointing_error_rad);
    st.f64_if(judged, r.pointing_error_rad).f64_if(judged, r.pointing_error_rad * kDeg);
    st.i64(static_cast<int64_t>(s.observations_accepted)).i64(static_cast<int64_t>(s.observations_rejected));
    st.i64(static_cast<int64_t>(s.joint_states_rejected));
    st.i64(s.goal_client_id).i64(static_cast<int64_t>(s.goal_seq));
    st.text(goal_mode_name(static_cast<uint32_t>(s.goal_mode))).text(goal_state_name(static_cast<uint32_t>(s.goal_state)));
    st.i64(s.tracked_target_id).f64(s.goal_error_rad * kDeg).text(to_string(r.judge));
    st.f64_if(std::isfinite(r.target0_pointing_error_rad), r.target0_pointing_error_rad * kDeg);
    st.execute();
    to_mcap([&](McapRecording& m) { m.status(s, r.monitor_receive_ns); });
    ++cycles_written_;
    if (++batch_cycles_now_ >= options_.batch_cycles) commit_batch();
  });
}

void Recorder::goal(const gaze_msgs_GazeGoal& g, int64_t monitor_receive_ns) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    Statement& st = seg_->goal;
    st.i64(g.client_id).i64(static_cast<int64_t>(g.goal_seq)).i64(g.stamp_ns).i64(monitor_receive_ns);
    st.text(goal_mode_name(static_cast<uint32_t>(g.mode))).i64(g.target_id).i64(static_cast<int64_t>(g.frame));
    for (double v : g.point_m) st.f64(v);
    st.f64(g.angles_rad[0]).f64(g.angles_rad[1]).i64(g.relative ? 1 : 0).i64(g.lock_mask);
    st.execute();
    ++batch_rows_;
    to_mcap([&](McapRecording& m) { m.goal(g, monitor_receive_ns); });
  });
}

void Recorder::gaze_event(const gaze_msgs_GazeEvent& e, int64_t monitor_receive_ns) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    Statement& st = seg_->gaze_event;
    st.i64(e.stamp_ns).i64(static_cast<int64_t>(e.event_seq)).i64(e.controller_id);
    st.text(gaze_event_type_name(static_cast<uint32_t>(e.type))).i64(e.client_id).i64(static_cast<int64_t>(e.goal_seq));
    st.text(goal_mode_name(static_cast<uint32_t>(e.mode))).i64(e.reason).text(bounded(e.text));
    st.f64(e.error_rad * kDeg).i64(e.target_id).i64(monitor_receive_ns);
    st.execute();
    ++batch_rows_;
    to_mcap([&](McapRecording& m) { m.gaze_event(e, monitor_receive_ns); });
  });
}

void Recorder::observation(const gaze_msgs_TargetObservation& o, int64_t monitor_receive_ns) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    seg_->observation.i64(static_cast<int64_t>(o.seq)).i64(o.frame_id).i64(o.source).i64(o.capture_time_ns);
    seg_->observation.i64(o.publish_time_ns).i64(monitor_receive_ns);
    seg_->observation.f64(o.position_m[0]).f64(o.position_m[1]).f64(o.position_m[2]);
    seg_->observation.f64(ms_between(o.capture_time_ns, o.publish_time_ns)).f64(ms_between(o.publish_time_ns, monitor_receive_ns));
    seg_->observation.i64(o.target_id);
    for (double c : o.covariance_m2) seg_->observation.f64(c);
    seg_->observation.execute();
    ++batch_rows_;
    to_mcap([&](McapRecording& m) { m.observation(o, monitor_receive_ns); });
  });
}

void Recorder::truth(const gaze_msgs_TargetTruth& t) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    seg_->truth.i64(t.stamp_ns).f64(t.trajectory_time_s).f64(t.position_m[0]).f64(t.position_m[1]).f64(t.position_m[2]);
    seg_->truth.execute();
    ++batch_rows_;
    to_mcap([&](McapRecording& m) { m.truth(t, dds::now_ns()); });  // (no receive time here: when it is written)
  });
}

void Recorder::base_motion(const gaze_msgs_BaseMotion& b, int64_t monitor_receive_ns) {
  guarded([&] {
    if (base_motions_seen_++ % static_cast<uint64_t>(options_.joint_state_every_n) != 0) return;
    ++base_motions_written_;
    begin();
    data_in_segment_ = true;
    // R_wb row-major; Z-Y-X (yaw, pitch, roll) angles of B in W.
    const double* R = b.orientation_wb;
    const double yaw = std::atan2(R[3], R[0]);
    const double pitch = std::asin(std::clamp(-R[6], -1.0, 1.0));
    const double roll = std::atan2(R[7], R[8]);
    Statement& st = seg_->base_motion;
    st.i64(b.stamp_ns).i64(static_cast<int64_t>(b.seq)).f64(b.trajectory_time_s);
    st.f64(b.position_m[0]).f64(b.position_m[1]).f64(b.position_m[2]).f64(roll).f64(pitch).f64(yaw);
    st.f64(b.angular_velocity_w_rad_s[0]).f64(b.angular_velocity_w_rad_s[1]).f64(b.angular_velocity_w_rad_s[2]);
    st.f64(b.linear_velocity_w_m_s[0]).f64(b.linear_velocity_w_m_s[1]).f64(b.linear_velocity_w_m_s[2]).i64(monitor_receive_ns);
    st.execute();
    ++batch_rows_;
    to_mcap([&](McapRecording& m) { m.base_motion(b, monitor_receive_ns); });
  });
}

void Recorder::joint_state(const gaze_msgs_JointState& js) {
  guarded([&] {
    if (joint_states_seen_++ % static_cast<uint64_t>(options_.joint_state_every_n) != 0) return;
    ++joint_states_written_;
    begin();
    data_in_segment_ = true;
    Statement& st = seg_->joint_state;
    st.i64(js.stamp_ns).i64(static_cast<int64_t>(js.seq)).i64(js.mode).i64(static_cast<int64_t>(js.applied_command_seq));
    st.i64(js.applied_controller_id).i64(js.n_joints);
    for (uint32_t i = 0; i < gaze_msgs_MAX_JOINTS; ++i) st.f64_if(i < js.n_joints, js.position_rad[i]);
    for (uint32_t i = 0; i < gaze_msgs_MAX_JOINTS; ++i) st.f64_if(i < js.n_joints, js.velocity_rad_s[i]);
    st.execute();
    ++batch_rows_;
    to_mcap([&](McapRecording& m) { m.joint_state(js, dds::now_ns()); });  // and its ROS mirror
  });
}

void Recorder::servo_apply(const gaze_msgs_ServoApply& a, int64_t monitor_receive_ns) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    seg_->apply.i64(static_cast<int64_t>(a.command_seq)).i64(a.controller_id).i64(a.command_stamp_ns).i64(a.receive_time_ns);
    seg_->apply.i64_if(a.apply_time_ns > 0, a.apply_time_ns).i64(monitor_receive_ns).i64(a.result).text(apply_result_name(a.result));
    seg_->apply.f64(ms_between(a.command_stamp_ns, a.receive_time_ns)).f64(ms_between(a.command_stamp_ns, a.apply_time_ns));
    // Applied between two ticks (on its arrival): before the tick it would have waited for.
    const bool known = a.tick_wait_ns > 0 && a.apply_time_ns > 0 && a.receive_time_ns > 0;
    seg_->apply.f64_if(a.tick_wait_ns > 0, static_cast<double>(a.tick_wait_ns) * 1e-6)
        .i64_if(known, a.apply_time_ns - a.receive_time_ns < a.tick_wait_ns ? 1 : 0);
    seg_->apply.execute();
    ++batch_rows_;
    to_mcap([&](McapRecording& m) { m.servo_apply(a, monitor_receive_ns); });
  });
}

void Recorder::health(int64_t snapshot_id, const gaze_msgs_ServiceHealth& h, int64_t monitor_receive_ns) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    for (uint32_t i = 0; i < h.n_topics && i < gaze_msgs_MAX_HEALTH_TOPICS; ++i) {
      const gaze_msgs_TopicHealth& t = h.topics[i];
      seg_->health.i64(snapshot_id).i64(h.stamp_ns).i64(monitor_receive_ns).text(bounded(h.service)).i64(h.instance_id);
      seg_->health.text(bounded(h.state)).text(bounded(t.topic));
      seg_->health.i64(static_cast<int64_t>(t.deadline_missed)).i64(static_cast<int64_t>(t.liveliness_lost));
      seg_->health.i64(static_cast<int64_t>(t.sample_lost)).i64(static_cast<int64_t>(t.incompatible_qos));
      seg_->health.i64(static_cast<int64_t>(t.rejected)).i64(static_cast<int64_t>(t.samples)).i64(t.alive_writers);
      seg_->health.execute();
      ++batch_rows_;
    }
    to_mcap([&](McapRecording& m) { m.health(h, monitor_receive_ns); });  // the whole sample, one message
  });
}

void Recorder::qos_event(int64_t time_ns, const char* service, uint32_t instance_id, const char* topic,
                         const char* counter, int64_t old_value, int64_t new_value) {
  guarded([&] {
    begin();
    data_in_segment_ = true;
    seg_->qos_event.i64(time_ns).text(service).i64(instance_id).text(topic).text(counter);
    seg_->qos_event.i64_if(old_value >= 0, old_value).i64(new_value).execute();
    ++batch_rows_;
  });
}

}  // namespace gaze::monitor
