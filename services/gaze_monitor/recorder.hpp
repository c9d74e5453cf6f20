#pragma once
// The SQLite recording of gaze_monitor (schema: docs/RECORDING.md). WAL mode,
// synchronous NORMAL, one transaction per batch of control cycles, one
// prepared statement per table: a crash (even SIGKILL) loses at most the
// batch being written.
#include "cycle_join.hpp"
#include "sqlite.hpp"

#include "gaze_msgs.h"

#include <cstdint>
#include <string>

namespace gaze::monitor {

inline constexpr int kSchemaVersion = 1;
inline constexpr const char* kRecordingFile = "recording.sqlite";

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
  double pointing_error_rad = 0.0;              ///< valid with has_truth
};

/// Latencies of a cycle [ms]; NaN where a stamp is missing.
struct CycleLatencies {
  double capture_to_publish_ms, publish_to_receive_ms, receive_to_command_ms, capture_to_command_ms;
  double command_to_servo_receive_ms, command_to_servo_ms;
  double wake_lateness_us;
};
CycleLatencies latencies(const gaze_msgs_ControllerStatus& st, const gaze_msgs_ServoApply* apply);

const char* apply_result_name(uint32_t result);

class Recorder {
 public:
  struct Options {
    std::string path;
    bool overwrite = false;
    int batch_cycles = 33;       ///< cycles per transaction
    double max_batch_age_s = 2;  ///< a transaction is committed after this long whatever its size [s]
  };
  /// Creates the file and its schema. Throws SqliteError, or std::runtime_error
  /// when the file exists and overwrite is false.
  explicit Recorder(const Options& options);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  void meta(const std::string& key, const std::string& value);
  void cycle(const CycleRow& row);
  void observation(const gaze_msgs_TargetObservation& o, int64_t monitor_receive_ns);
  void truth(const gaze_msgs_TargetTruth& t);
  void joint_state(const gaze_msgs_JointState& js);
  void servo_apply(const gaze_msgs_ServoApply& a, int64_t monitor_receive_ns);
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
  const std::string& path() const { return db_.path(); }

 private:
  void begin();
  Options options_;
  Database db_;
  bool schema_ready_;  // the schema exists before the statements are prepared
  Statement meta_, cycle_, observation_, truth_, joint_state_, apply_, health_, qos_event_;
  bool in_transaction_ = false;
  int64_t batch_start_mono_ns_ = 0;
  int batch_cycles_now_ = 0;
  uint64_t cycles_written_ = 0, cycles_committed_ = 0, batch_rows_ = 0;
};

}  // namespace gaze::monitor
