#include "replay_log.hpp"

#include <cerrno>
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
  std::string line;
  long n = 0;
  bool header = false;
  auto fail = [&](const std::string& what) -> void {
    throw ReplayLogError(name + ":" + std::to_string(n) + ": " + what);
  };
  static const char* const kColumns[] = {"capture_time_s", "seq", "x_m", "y_m", "z_m"};
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    const std::vector<std::string> cells = split(t);
    if (!header) {
      if (trim(t) != kReplayHeader) {
        fail(std::string("expected the header '") + kReplayHeader + "', got '" + t + "'");
      }
      header = true;
      continue;
    }
    if (cells.size() != 5) {
      fail("expected 5 columns (" + std::string(kReplayHeader) + "), got " + std::to_string(cells.size()));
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
    if (!rows.empty()) {
      if (r.capture_offset_ns < rows.back().capture_offset_ns) {
        fail("capture_time_s: expected >= " + std::to_string(static_cast<double>(rows.back().capture_offset_ns) * 1e-9) +
             " (the previous row), got " + c0);
      }
      if (r.seq <= rows.back().seq) {
        fail("seq: expected > " + std::to_string(rows.back().seq) + " (the previous row), got " + c1);
      }
    }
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
  std::snprintf(buf, sizeof buf, "%" PRId64 ".%09" PRId64 ",%" PRIu64 ",%.17g,%.17g,%.17g", s, ns, row.seq,
                row.position_m[0], row.position_m[1], row.position_m[2]);
  return buf;
}

ReplayLogWriter::ReplayLogWriter(const std::string& path) : path_(path), out_(path) {
  if (!out_) throw ReplayLogError(path + ": cannot create the record file");
  out_ << kReplayHeader << '\n';
}

bool ReplayLogWriter::append(const ReplayRow& row) {
  if (row.capture_offset_ns < 0) return false;
  if (rows_ > 0 && (row.capture_offset_ns < last_.capture_offset_ns || row.seq <= last_.seq)) return false;
  out_ << format_replay_row(row) << '\n';
  last_ = row;
  ++rows_;
  return true;
}

void ReplayLogWriter::flush() { out_.flush(); }

}  // namespace gaze::vision
