#pragma once
/// Log lines out of the pure core, without a logging library in it: a core
/// component formats a line into a fixed buffer (no allocation) and hands it
/// to the sink its service gave it (the service forwards it to spdlog; a test
/// keeps the lines). A null sink drops them.
#include <cstdarg>
#include <cstdint>
#include <cstdio>

namespace gaze {

enum class LogLevel : uint8_t { kDebug, kInfo, kWarn, kError };

class LogSink {
 public:
  virtual ~LogSink() = default;
  /// line: terminated, without a trailing newline; valid during the call only.
  virtual void write(LogLevel level, const char* line) = 0;
};

/// printf-style into a 512-byte buffer (longer lines are cut), then to sink.
#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
inline void logf(LogSink* sink, LogLevel level, const char* format, ...) {
  if (!sink) return;
  char line[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(line, sizeof line, format, args);
  va_end(args);
  sink->write(level, line);
}

/// At most one line per interval (bad input can come every cycle): allow()
/// says whether this one goes out; suppressed() how many were held back
/// before it. Times on a monotonic clock [ns].
class LogLimiter {
 public:
  explicit LogLimiter(double interval_s = 1.0) : interval_ns_(static_cast<int64_t>(interval_s * 1e9)) {}
  bool allow(int64_t now_ns) {
    if (now_ns - last_ns_ >= interval_ns_) {
      last_ns_ = now_ns;
      reported_ = pending_;
      pending_ = 0;
      return true;
    }
    ++pending_;
    return false;
  }
  /// The lines suppressed before the one allow() just let through.
  uint64_t suppressed() const { return reported_; }

 private:
  int64_t interval_ns_;
  int64_t last_ns_ = INT64_MIN / 2;
  uint64_t pending_ = 0, reported_ = 0;
};

}  // namespace gaze
