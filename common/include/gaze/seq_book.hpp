#pragma once
/// The last sequence number seen from each sender (a DDS publication, i.e. a
/// writer of one process), for the services that must refuse samples going
/// back or repeating. Keyed by the sender's identity, not by an id in the
/// payload, so that a restarted sender (a new writer, counting from 1 again)
/// is accepted at once while one sender's own sequence must increase.
/// Fixed size (the oldest entry is reused), no allocation.
#include <array>
#include <cstddef>
#include <cstdint>

namespace gaze {

class SeqBook {
 public:
  static constexpr size_t kSenders = 8;
  /// True if seq is newer than this sender's last one (or the sender is new);
  /// then records it. Sender 0 (unknown identity) is never remembered.
  bool accept(uint64_t sender, uint64_t seq) {
    for (size_t i = 0; i < kSenders; ++i) {
      if (sender_[i] == sender && sender != 0) {
        if (seq <= seq_[i]) return false;
        seq_[i] = seq;
        return true;
      }
    }
    sender_[next_] = sender;
    seq_[next_] = seq;
    next_ = (next_ + 1) % kSenders;
    return true;
  }
  /// The last sequence accepted from this sender (0: none).
  uint64_t last(uint64_t sender) const {
    for (size_t i = 0; i < kSenders; ++i) {
      if (sender_[i] == sender && sender != 0) return seq_[i];
    }
    return 0;
  }

 private:
  std::array<uint64_t, kSenders> sender_{};
  std::array<uint64_t, kSenders> seq_{};
  size_t next_ = 0;
};

}  // namespace gaze
