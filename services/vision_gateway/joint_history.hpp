#pragma once
/// The head's recent joint states (gaze/joint_state, every 5 ms), to pose the
/// cameras at a frame's exposure instant: the cameras move with the head, and
/// the image is taken at one instant and processed later (docs/VISION.md
/// "Frames"). Pure code: no DDS, no OpenCV, no allocation after construction.
#include "gaze/types.hpp"

#include <array>
#include <cstdint>

namespace gaze::vision {

enum class JointLookup : uint8_t {
  kOk = 0,
  kEmpty,      ///< no joint state received yet
  kTooOld,     ///< the exposure is older than the history, or the samples around it are too far apart
  kNotYet,     ///< the newest sample is too old for the exposure (joint state stalled or late)
};
const char* to_string(JointLookup r);

class JointHistory {
 public:
  static constexpr int kCapacity = 512;  ///< 2.56 s at 5 ms
  explicit JointHistory(int n_joints) : n_joints_(n_joints) {}
  /// A sample this much older than the newest is a restart or a clock step
  /// back of the servo computer: the history starts again from it [ns].
  static constexpr int64_t kRestartBackNs = 500000000LL;
  /// Adds a sample (stamp on the servo computer's realtime clock [ns]);
  /// a sample not newer than the newest is ignored (returns false), unless it
  /// is more than kRestartBackNs older: then the history restarts with it
  /// (otherwise a clock stepped back would refuse every frame until the
  /// clock caught up again).
  bool add(int64_t stamp_ns, const double* position_rad, const double* velocity_radps, uint32_t n);
  /// The posture at t_ns: linear between the two samples around it, each within
  /// max_gap_ns of t; or, past the newest sample by at most max_gap_ns, the
  /// newest advanced by its velocity. No allocation.
  JointLookup at(int64_t t_ns, int64_t max_gap_ns, VecJ& q_rad) const;
  int64_t newest_ns() const { return count_ > 0 ? slots_[static_cast<size_t>(newest_)].stamp_ns : 0; }
  int size() const { return count_; }
  int joints() const { return n_joints_; }

 private:
  struct Slot {
    int64_t stamp_ns = 0;
    std::array<double, kMaxJoints> q{}, qd{};
  };
  const Slot& slot_back(int k) const {  // k = 0: newest
    return slots_[static_cast<size_t>((newest_ - k + kCapacity) % kCapacity)];
  }
  int n_joints_;
  std::array<Slot, kCapacity> slots_{};
  int newest_ = -1;
  int count_ = 0;
};

}  // namespace gaze::vision
