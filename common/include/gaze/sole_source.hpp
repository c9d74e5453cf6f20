#pragma once
/// One head, one source per role: the writers (DDS publications) of a stream
/// on which a second live source must never be mixed in (the joint state of
/// one servo gateway, the observations of one vision source, the commands of
/// one controller per ownership strength and per controller id).
///  - A writer is live while its samples come within live_ns of each other
///    (the liveliness lease): a restarted service (a new writer, the old one
///    silent for longer) takes over at once.
///  - Two writers of the same role key live at once: an intrusion. The one
///    seen later is the intruder: its samples are refused (counted) from
///    then on; the intrusion is latched (the service stops the head and
///    says so; it does not resume by itself).
/// Pure, fixed size (the oldest silent entry is reused), no allocation.
#include <array>
#include <cstdint>

namespace gaze {

class SoleSource {
 public:
  enum class Verdict : uint8_t { kAccepted, kIntruder };
  static constexpr int kWriters = 8;

  explicit SoleSource(int64_t live_ns) : live_ns_(live_ns) {}

  /// One sample of `writer` (its DDS publication handle; 0: unknown, never
  /// judged) in role `key` at mono_ns (this process's monotonic clock).
  Verdict offer(uint64_t writer, uint64_t key, int64_t mono_ns);

  /// Every writer of the stream is gone or silent as DDS sees it (no alive
  /// writer): forgets them, so that a service restarted at once after a
  /// clean stop (its old writer deleted, its last sample within live_ns) is a
  /// restart, not a second source. A latched intrusion stays.
  void forget_all() {
    for (Entry& x : e_) x = Entry{};
  }
  bool intrusion() const { return intrusion_; }
  /// The first intrusion: the writer refused, the one it collided with, their role key.
  uint64_t intruder() const { return intruder_; }
  uint64_t incumbent() const { return incumbent_; }
  uint64_t intrusion_key() const { return intrusion_key_; }
  uint64_t refused() const { return refused_; }

 private:
  struct Entry {
    uint64_t writer = 0, key = 0;
    int64_t first_ns = 0, last_ns = 0;
    bool intruder = false;
  };
  Entry* find_or_add(uint64_t writer, uint64_t key, int64_t mono_ns);

  int64_t live_ns_;
  std::array<Entry, kWriters> e_{};
  bool intrusion_ = false;
  uint64_t intruder_ = 0, incumbent_ = 0, intrusion_key_ = 0, refused_ = 0;
};

}  // namespace gaze
