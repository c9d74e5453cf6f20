#pragma once
// The SQLite recording of gaze_monitor (schema: docs/RECORDING.md). WAL mode,
// synchronous NORMAL, one transaction per batch of control cycles, one
// prepared statement per table: a crash (even SIGKILL) loses at most the
// batch being written.
//
// Retention (docs/RECORDING.md "Retention"): with a size limit (max_bytes) or
// an age limit (max_age_s), the recording is a series of segments, each a
// whole recording with the schema and every meta row. The live segment is
// always DIR/recording.sqlite; once it holds limit / kSegmentsPerLimit (bytes
// of file + WAL, or seconds) it is closed and renamed DIR/recording.NNNNNN.sqlite
// (NNNNNN counts up from 1) and a new live segment starts. Closed segments are
// deleted oldest first so that the closed ones plus a full live one stay
// within max_bytes, and as soon as a segment's start is older than max_age_s.
// Checked at every commit (about once a second).
//
// MCAP (options.mcap, docs/MONITORING.md "MCAP recordings"): every sample
// written to SQLite also goes to DIR/recording.mcap (McapRecording), a segment
// of its own beside each SQLite segment: closed (summary written) and renamed
// DIR/recording.NNNNNN.mcap with it, deleted with it, and counted in the disk
// use of the limits. A failing MCAP write (disk full) is logged and ends the
// MCAP side only: SQLite goes on (mcap_failures()).
#include "cycle_join.hpp"
#include "mcap_recording.hpp"
#include "sqlite.hpp"

#include "gaze/run_metrics.hpp"

#include "gaze_msgs.h"

#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace gaze::monitor {

inline constexpr int kSchemaVersion = 2;  // 2: the goal columns of cycles, the goals and gaze_events tables
inline constexpr const char* kRecordingFile = "recording.sqlite";
inline constexpr const char* kMcapFile = "recording.mcap";  ///< beside it, with options.mcap
/// A limit is split into this many segments: deleting the oldest frees a quarter.
inline constexpr int kSegmentsPerLimit = 4;

/// The closed segments next to a live recording DIR/recording.sqlite
/// (DIR/recording.NNNNNN.sqlite), oldest first, then db_path itself: the
/// files a report of the run covers. Any other path: just db_path.
std::vector<std::string> recording_segments(const std::string& db_path);

/// One finished control cycle: the status, its apply (if it came) and what
/// the monitor derived from the other streams.
struct CycleRow {
  const gaze_msgs_ControllerStatus* status = nullptr;
  int64_t monitor_receive_ns = 0;
  const gaze_msgs_ServoApply* apply = nullptr;  ///< nullptr: latency chain incomplete
  bool owner = false;                          ///< its controller's commands reach the servos
  const JointStateBuffer::Sample* joint_state = nullptr;  ///< nearest to joint_state_stamp_ns (measured velocities)
  bool has_truth = false;
  TruthBuffer::Sample truth;                    ///< at joint_state_stamp_ns
  /// Against the goal in force (gaze::judge_goal; NaN: nothing judged, or no truth for a target goal).
  double pointing_error_rad = std::numeric_limits<double>::quiet_NaN();
  GoalJudge judge = GoalJudge::kNone;           ///< how pointing_error_rad was judged
  double target0_pointing_error_rad = std::numeric_limits<double>::quiet_NaN();  ///< against the true target 0 (NaN: no truth)
};

/// Latencies of a cycle [ms]; NaN where a stamp is missing.
struct CycleLatencies {
  double capture_to_publish_ms, publish_to_receive_ms, receive_to_command_ms, capture_to_command_ms;
  double command_to_servo_receive_ms, command_to_servo_ms;
  double wake_lateness_us;
};
CycleLatencies latencies(const gaze_msgs_ControllerStatus& st, const gaze_msgs_ServoApply* apply);

const char* apply_result_name(uint32_t result);
/// Names of the IDL's goal modes, goal states and event types ("UNKNOWN" outside them).
const char* goal_mode_name(uint32_t mode);
const char* goal_state_name(uint32_t state);
const char* gaze_event_type_name(uint32_t type);

class Recorder {
 public:
  struct Options {
    std::string path;
    bool overwrite = false;
    int batch_cycles = 33;       ///< cycles per transaction
    double max_batch_age_s = 2;  ///< a transaction is committed after this long whatever its size [s]
    uint64_t max_bytes = 0;      ///< disk use of all segments [bytes]; 0: no size limit
    double max_age_s = 0;        ///< oldest data kept [s]; 0: no age limit
    int joint_state_every_n = 1; ///< record 1 in N joint states and 1 in N base motions (the first, then every Nth)
    uint64_t low_free_bytes = 0; ///< free space under the folder below this: low_space() [bytes]; 0: never
    bool mcap = false;           ///< also write DIR/recording.mcap (the path's folder, extension .mcap)
    McapRecording::Options mcap_options;  ///< its chunking, joint names and ROS namespace
  };
  /// Creates the file and its schema. Throws SqliteError, or std::runtime_error
  /// when the file exists and overwrite is false.
  /// With a limit, closed segments DIR/recording.NNNNNN.sqlite are removed
  /// with it (overwrite) or also count as an existing recording.
  explicit Recorder(const Options& options);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  void meta(const std::string& key, const std::string& value);
  void cycle(const CycleRow& row);
  void observation(const gaze_msgs_TargetObservation& o, int64_t monitor_receive_ns);
  void truth(const gaze_msgs_TargetTruth& t);
  void joint_state(const gaze_msgs_JointState& js);
  /// gaze/base_motion (a moving base), 1 in joint_state_every_n.
  void base_motion(const gaze_msgs_BaseMotion& b, int64_t monitor_receive_ns);
  void servo_apply(const gaze_msgs_ServoApply& a, int64_t monitor_receive_ns);
  /// gaze/gaze_goal (what applications asked for) and gaze/gaze_event (what the controllers answered).
  void goal(const gaze_msgs_GazeGoal& g, int64_t monitor_receive_ns);
  void gaze_event(const gaze_msgs_GazeEvent& e, int64_t monitor_receive_ns);
  /// One row per topic of the sample (n_topics must be <= MAX_HEALTH_TOPICS).
  void health(int64_t snapshot_id, const gaze_msgs_ServiceHealth& h, int64_t monitor_receive_ns);
  /// old_value < 0: first sighting (stored as NULL).
  void qos_event(int64_t time_ns, const char* service, uint32_t instance_id, const char* topic, const char* counter,
                 int64_t old_value, int64_t new_value);

  /// Commits a batch older than max_batch_age_s (a full batch commits when its last cycle is written).
  void maybe_commit(int64_t now_mono_ns);
  void commit();
  uint64_t cycles_written() const { return cycles_written_; }
  uint64_t cycles_committed() const { return cycles_committed_; }
  uint64_t joint_states_seen() const { return joint_states_seen_; }
  uint64_t joint_states_written() const { return joint_states_written_; }
  uint64_t base_motions_written() const { return base_motions_written_; }
  /// Segments closed (renamed) and deleted so far; the live segment's index (0 first).
  uint64_t segments_closed() const { return next_segment_index_ - 1; }
  uint64_t segments_deleted() const { return segments_deleted_; }
  const std::string& path() const { return options_.path; }
  /// Bytes on disk of the closed segments plus the live one (file + WAL).
  uint64_t disk_bytes() const;
  bool rotating() const { return options_.max_bytes > 0 || options_.max_age_s > 0; }
  /// The live MCAP segment's path ("" without options.mcap), and its writer (nullptr: none, or failed).
  const std::string& mcap_path() const { return mcap_path_; }
  const McapRecording* mcap() const { return mcap_.get(); }
  uint64_t mcap_failures() const { return mcap_failures_; }
  /// A write that failed (a full disk: SQLITE_FULL; any SqliteError) pauses
  /// the recording instead of ending the monitor: the open batch is rolled
  /// back, every sample until it can write again is dropped and counted, and
  /// once a second, when kResumeFreeBytes are free in the folder, it resumes
  /// (a new MCAP segment with a new SQLite segment when the MCAP side failed
  /// too). The metrics, the web view and the health topic go on meanwhile.
  bool paused() const { return paused_; }
  uint64_t pauses() const { return pauses_; }
  uint64_t samples_dropped() const { return samples_dropped_; }  ///< rows (and cycles) lost to pauses
  static constexpr uint64_t kResumeFreeBytes = 4000000;
  /// Free space under the recording's folder, looked at once a second (in
  /// maybe_commit, also while paused) [bytes]; UINT64_MAX before the first look.
  uint64_t free_bytes() const { return free_bytes_; }
  /// free_bytes() below options.low_free_bytes: logged once when it comes, and when it goes.
  bool low_space() const { return low_space_; }

 private:
  struct Segment;
  void begin();  ///< opens the segment first if it could not be opened
  void commit_batch();
  /// Runs f, a write; an SqliteError (or a rotation's filesystem_error) pauses the recording. While paused: dropped, counted.
  template <class F>
  void guarded(F&& f, bool a_sample = true);
  void pause(const std::string& why);
  void try_resume(int64_t now_mono_ns);
  void check_room(int64_t now_mono_ns);  ///< free_bytes_, low_space_: once a second
  void open_segment();
  void rotate_if_due(int64_t now_mono_ns);
  void rotate(int64_t now_mono_ns, const char* why);  ///< closes the live segment (and MCAP file), opens the next
  void enforce_retention(int64_t now_mono_ns, uint64_t room_bytes);
  uint64_t live_bytes() const;  ///< the live segment: SQLite file + WAL, and the MCAP file
  void open_mcap();
  void close_mcap();  ///< summary and footer written; errors logged
  /// Runs f on the MCAP recording, if there is one; a McapError ends the MCAP side (logged, counted).
  template <class F>
  void to_mcap(F&& f);
  Options options_;
  std::unique_ptr<Segment> seg_;
  std::unique_ptr<McapRecording> mcap_;
  std::string mcap_path_;
  uint64_t mcap_failures_ = 0;
  std::map<std::string, std::string> meta_rows_;  // replayed into every new segment
  struct Closed {
    std::string path;
    uint64_t bytes;
    int64_t start_mono_ns;
    std::string mcap_path;  ///< "" without MCAP
    uint64_t mcap_bytes = 0;
  };
  std::vector<Closed> closed_;  // oldest first
  uint64_t next_segment_index_ = 1, segments_deleted_ = 0;
  int64_t segment_start_mono_ns_ = 0;
  uint64_t joint_states_seen_ = 0, joint_states_written_ = 0;
  uint64_t base_motions_seen_ = 0, base_motions_written_ = 0;
  bool in_transaction_ = false;
  bool data_in_segment_ = false;  // a segment rotates only once it holds more than its meta rows
  bool closing_ = false;          // the destructor's commit never starts a new segment
  int64_t batch_start_mono_ns_ = 0;
  int batch_cycles_now_ = 0;
  uint64_t cycles_written_ = 0, cycles_committed_ = 0, batch_rows_ = 0;
  bool paused_ = false;
  uint64_t pauses_ = 0, samples_dropped_ = 0;
  int64_t paused_since_mono_ns_ = 0, last_resume_try_mono_ns_ = 0;
  std::filesystem::path folder_;  ///< the recording's folder (fs::space)
  uint64_t free_bytes_ = UINT64_MAX;
  bool low_space_ = false;
  int64_t last_room_check_mono_ns_ = std::numeric_limits<int64_t>::min() / 2;  // the first call looks
};

}  // namespace gaze::monitor
