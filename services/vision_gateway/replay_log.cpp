#include "replay_log.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace gaze::vision {
namespace {

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream ss(line);
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

std::string trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

bool parse_double(const std::string& s, double& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && errno != ERANGE && std::isfinite(out);
}

bool parse_u64(const std::string& s, uint64_t& out) {
  if (s.empty() || s[0] < '0' || s[0] > '9') return false;  // strtoull would accept "-1"
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  if (end != s.c_str() + s.size() || errno == ERANGE) return false;
  out = static_cast<uint64_t>(v);
  return true;
}

}  // namespace

std::vector<ReplayRow> parse_replay_log(std::istream& in, const std::string& name) {
  std::vector<ReplayRow> rows;
  std::map<uint32_t, size_t> last_of;  // target id -> index of its last row
  std::string line;
  long n = 0;
  bool header = false;
  size_t columns = 0;
  auto fail = [&](const std::string& what) -> void {
    throw ReplayLogError(name + ":" + std::to_string(n) + ": " + what);
  };
  static const char* const kColumns[] = {"capture_time_s", "seq", "x_m", "y_m", "z_m", "target_id"};
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    const std::vector<std::string> cells = split(t);
    if (!header) {
      if (t == kReplayHeader) {
        columns = 6;
      } else if (t == kReplayHeaderV1) {
        columns = 5;
      } else {
        fail(std::string("expected the header '") + kReplayHeader + "' (or '" + kReplayHeaderV1 + "'), got '" + t + "'");
      }
      header = true;
      continue;
    }
    if (cells.size() != columns) {
      fail("expected " + std::to_string(columns) + " columns (" + (columns == 6 ? kReplayHeader : kReplayHeaderV1) +
           "), got " + std::to_string(cells.size()));
    }
    ReplayRow r;
    double t_s = 0.0;
    const std::string c0 = trim(cells[0]);
    if (!parse_double(c0, t_s) || t_s < 0.0 || t_s > 1e9) {
      fail("capture_time_s: expected a finite number of seconds in [0, 1e9], got '" + c0 + "'");
    }
    r.capture_offset_ns = std::llround(t_s * 1e9);
    const std::string c1 = trim(cells[1]);
    if (!parse_u64(c1, r.seq)) fail("seq: expected an unsigned integer, got '" + c1 + "'");
    for (size_t i = 0; i < 3; ++i) {
      const std::string c = trim(cells[2 + i]);
      if (!parse_double(c, r.position_m[i])) {
        fail(std::string(kColumns[2 + i]) + ": expected a finite number of metres, got '" + c + "'");
      }
    }
    if (columns == 6) {
      const std::string c5 = trim(cells[5]);
      uint64_t id = 0;
      if (!parse_u64(c5, id) || id > UINT32_MAX) fail("target_id: expected an integer in [0, 4294967295], got '" + c5 + "'");
      r.target_id = static_cast<uint32_t>(id);
    }
    const auto last = last_of.find(r.target_id);
    if (last != last_of.end()) {
      const ReplayRow& p = rows[last->second];
      const std::string of = " (the previous row of target " + std::to_string(r.target_id) + "), got ";
      if (r.capture_offset_ns < p.capture_offset_ns) {
        fail("capture_time_s: expected >= " + std::to_string(static_cast<double>(p.capture_offset_ns) * 1e-9) + of + c0);
      }
      if (r.seq <= p.seq) fail("seq: expected > " + std::to_string(p.seq) + of + c1);
    }
    last_of[r.target_id] = rows.size();
    rows.push_back(r);
  }
  if (!header) throw ReplayLogError(name + ": expected the header '" + std::string(kReplayHeader) + "', got an empty file");
  if (rows.empty()) throw ReplayLogError(name + ": expected at least one observation row, got none");
  return rows;
}

std::vector<ReplayRow> load_replay_log(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ReplayLogError(path + ": cannot open the replay log");
  return parse_replay_log(in, path);
}

std::string format_replay_row(const ReplayRow& row) {
  char buf[160];
  const int64_t s = row.capture_offset_ns / 1000000000LL;
  const int64_t ns = row.capture_offset_ns % 1000000000LL;
  std::snprintf(buf, sizeof buf, "%" PRId64 ".%09" PRId64 ",%" PRIu64 ",%.17g,%.17g,%.17g,%" PRIu32, s, ns, row.seq,
                row.position_m[0], row.position_m[1], row.position_m[2], row.target_id);
  return buf;
}

void sort_by_capture_time(std::vector<ReplayRow>& rows) {
  std::stable_sort(rows.begin(), rows.end(),
                   [](const ReplayRow& a, const ReplayRow& b) { return a.capture_offset_ns < b.capture_offset_ns; });
}

ReplayLogWriter::ReplayLogWriter(const std::string& path) : path_(path), out_(path) {
  if (!out_) throw ReplayLogError(path + ": cannot create the record file");
  out_ << kReplayHeader << '\n';
}

bool ReplayLogWriter::append(const ReplayRow& row) {
  if (row.capture_offset_ns < 0) return false;
  const auto last = last_.find(row.target_id);
  if (last != last_.end() && (row.capture_offset_ns < last->second.capture_offset_ns || row.seq <= last->second.seq)) {
    return false;
  }
  out_ << format_replay_row(row) << '\n';
  last_[row.target_id] = row;
  ++rows_;
  return true;
}

void ReplayLogWriter::flush() { out_.flush(); }

}  // namespace gaze::vision
