#pragma once
/// The recorded observation log of vision_gateway (`--record`, `--source
/// replay`): CSV with the header `capture_time_s,seq,x_m,y_m,z_m,target_id`,
/// one row per published observation (docs/WIRE_FORMATS.md, section "Replay
/// log"). Logs of the first format, without the target_id column, are read as
/// target 0. capture_time_s is relative to the log's origin [s], positions in
/// frame B [m].
#include <array>
#include <cstdint>
#include <fstream>
#include <istream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze::vision {

/// The header written, and accepted.
inline constexpr const char* kReplayHeader = "capture_time_s,seq,x_m,y_m,z_m,target_id";
/// The header of the first format (no target_id column: every row is target 0), accepted.
inline constexpr const char* kReplayHeaderV1 = "capture_time_s,seq,x_m,y_m,z_m";

/// Raised for an unreadable or malformed log: "FILE:LINE: expected ..., got ...".
class ReplayLogError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ReplayRow {
  int64_t capture_offset_ns = 0;        ///< capture time after the log's origin [ns], >= 0, non-decreasing per target
  uint64_t seq = 0;                     ///< strictly increasing per target
  std::array<double, 3> position_m{};   ///< frame B [m], finite
  uint32_t target_id = 0;               ///< which target (0 in a log without the column)
};

/// Reads a whole log, rows in file order. Blank lines and lines starting with
/// '#' are skipped. Throws ReplayLogError naming the file and line for a bad
/// header, a wrong number of columns, a non-numeric, negative or non-finite
/// value, a target id that is not a u32, a capture time that goes back or a
/// sequence number that does not increase (both per target), or no rows.
std::vector<ReplayRow> load_replay_log(const std::string& path);
/// Same from a stream; `name` is used in the messages.
std::vector<ReplayRow> parse_replay_log(std::istream& in, const std::string& name);

/// One row as text (exact: nanoseconds and 17 significant digits), without newline.
std::string format_replay_row(const ReplayRow& row);

/// The rows ordered by capture time (stable: rows of equal times keep their
/// order, so each target's order is kept): the order in which to publish them.
void sort_by_capture_time(std::vector<ReplayRow>& rows);

/// Appends rows to a new log (header kReplayHeader written at open). Rows
/// that would make the log invalid (negative time, or time back or sequence
/// not increasing for their target) are refused.
class ReplayLogWriter {
 public:
  /// Throws ReplayLogError if the file cannot be created.
  explicit ReplayLogWriter(const std::string& path);
  /// false (nothing written) if the row would break the format's ordering rules.
  bool append(const ReplayRow& row);
  void flush();
  uint64_t rows() const { return rows_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::ofstream out_;
  uint64_t rows_ = 0;
  std::map<uint32_t, ReplayRow> last_;  ///< the last row of each target id
};

}  // namespace gaze::vision
