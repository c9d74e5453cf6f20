#pragma once
// Text helpers of the core's CSV loaders (trajectory.cpp, egomotion.cpp):
// one place for how a line is split and how a bad field is named.
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace gaze::csv_text {

// "'FIELD' WHAT (column COL)", built by appending: GCC 12 gives a false
// -Wrestrict on chained operator+ of temporaries at -O3.
inline std::string quoted_field(std::string_view field, const char* what, const char* column) {
  std::string m;
  m.reserve(field.size() + 48);
  m.append("'").append(field).append("' ").append(what).append(" (column ").append(column).append(")");
  return m;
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
