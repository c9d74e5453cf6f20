#pragma once
// Text helpers of the simulator's CSV loaders (trajectory.cpp,
// base_motion_sim.cpp): one place for how a file is opened, how a line is
// split and how a bad field is named.
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace gaze::csv_text {

// Opens path into in; "" or why it cannot: "cannot open 'PATH': REASON"
// (built by appending, as quoted_field below).
inline std::string open_for_reading(const std::string& path, std::ifstream& in) {
  std::error_code ec;
  int err = 0;
  if (std::filesystem::is_directory(path, ec)) {
    err = static_cast<int>(std::errc::is_a_directory);
  } else {
    errno = 0;
    in.open(path);
    if (in) return "";
    err = errno;
  }
  std::string m = "cannot open '";
  m.append(path).append("'");
  if (err != 0) m.append(": ").append(std::error_code(err, std::generic_category()).message());
  return m;
}

// "'FIELD' WHAT (column COL)", built by appending: GCC 12 gives a false
// -Wrestrict on chained operator+ of temporaries at -O3.
inline std::string quoted_field(std::string_view field, const char* what, const char* column) {
  std::string m;
  m.reserve(field.size() + 48);
  m.append("'").append(field).append("' ").append(what).append(" (column ").append(column).append(")");
  return m;
}

// A number field into v: "" or why not, naming the column: not a number,
// out of range, not finite. A leading '+' is accepted (spreadsheets write
// one; from_chars rejects it).
inline std::string parse_number(std::string_view field, const char* column, double& v) {
  std::string_view text = field;
  if (text.size() > 1 && text.front() == '+' && text[1] != '-' && text[1] != '+') text.remove_prefix(1);
  const auto [ptr, err] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || err == std::errc::invalid_argument || ptr != text.data() + text.size()) {
    return quoted_field(field, "is not a number", column);
  }
  if (err == std::errc::result_out_of_range) return quoted_field(field, "is out of range", column);
  if (!std::isfinite(v)) return std::string("non-finite value in column ") + column;
  return "";
}

inline std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n\v\f");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n\v\f");
  return s.substr(first, last - first + 1);
}

inline std::vector<std::string_view> split_commas(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const auto comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma == std::string_view::npos ? comma : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

inline std::string format_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

}  // namespace gaze::csv_text
