#pragma once
// Joining the streams of the distributed controller into per-cycle records:
// the true target interpolated at any instant, the joint state nearest to an
// instant, and the control cycles waiting for their ServoApply. Fixed-size
// rings: nothing here allocates after construction.
#include "gaze_msgs.h"

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <cstdint>

namespace gaze::monitor {

/// gaze/target_truth over the last kCapacity samples (10 s at 10 ms).
class TruthBuffer {
 public:
  static constexpr size_t kCapacity = 1024;
  struct Sample {
    int64_t stamp_ns = 0;
    double trajectory_time_s = 0.0;
    Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  };
  /// Appends a sample. A stamp older than the newest one is dropped (false),
  /// unless it is more than 1 s older: the source restarted, the buffer is cleared.
  bool add(const Sample& s);
  /// The truth at stamp_ns: linear interpolation between the samples around
  /// it; outside the samples held, the nearest one if it is within
  /// max_hold_ns, else false.
  bool at(int64_t stamp_ns, int64_t max_hold_ns, Sample& out) const;
  bool empty() const { return size_ == 0; }
  int64_t newest_stamp_ns() const { return size_ ? get(size_ - 1).stamp_ns : 0; }

 private:
  const Sample& get(size_t i) const { return ring_[(first_ + i) % kCapacity]; }
  std::array<Sample, kCapacity> ring_{};
  size_t first_ = 0, size_ = 0;
};

/// gaze/joint_state velocities over the last kCapacity samples (640 ms at 5 ms).
class JointStateBuffer {
 public:
  static constexpr size_t kCapacity = 128;
  struct Sample {
    int64_t stamp_ns = 0;
    uint32_t n_joints = 0;
    std::array<double, gaze_msgs_MAX_JOINTS> velocity_rad_s{};
  };
  void add(const gaze_msgs_JointState& js);
  /// The sample whose stamp is nearest to stamp_ns, if within max_gap_ns.
  const Sample* nearest(int64_t stamp_ns, int64_t max_gap_ns) const;

 private:
  std::array<Sample, kCapacity> ring_{};
  size_t next_ = 0, size_ = 0;
};

/// A control cycle waiting for the ServoApply of its command.
struct PendingCycle {
  bool used = false;
  int64_t received_mono_ns = 0;     ///< when the monitor took the status [monotonic ns]
  int64_t monitor_receive_ns = 0;   ///< same on the realtime clock [ns]
  gaze_msgs_ControllerStatus status{};
  bool has_apply = false;
  gaze_msgs_ServoApply apply{};
};

/// The cycles waiting for their ServoApply, joined by (controller_id,
/// cycle == command_seq), plus the applies that arrived before their status.
class PendingCycles {
 public:
  static constexpr size_t kCapacity = 256;      ///< ~2.5 s of two controllers
  static constexpr size_t kOrphanCapacity = 64;

  /// Stores a status; returns its slot, or nullptr when every slot is used
  /// (the caller finalizes oldest() first). An apply that came first is attached.
  PendingCycle* add(const gaze_msgs_ControllerStatus& st, int64_t now_mono_ns, int64_t now_ns);
  /// Attaches an apply to its cycle; keeps it as an orphan when the status has
  /// not arrived yet. Returns the cycle, or nullptr.
  PendingCycle* attach(const gaze_msgs_ServoApply& ap, int64_t now_mono_ns);
  /// The slot received first, or nullptr when empty.
  PendingCycle* oldest();
  /// Orphan applies older than max_age_ns are dropped.
  void expire_orphans(int64_t now_mono_ns, int64_t max_age_ns);
  void release(PendingCycle& c) { c.used = false; }
  std::array<PendingCycle, kCapacity>& slots() { return slots_; }
  size_t size() const;

 private:
  struct Orphan {
    bool used = false;
    int64_t received_mono_ns = 0;
    gaze_msgs_ServoApply apply{};
  };
  std::array<PendingCycle, kCapacity> slots_{};
  std::array<Orphan, kOrphanCapacity> orphans_{};
  size_t next_orphan_ = 0;
};

}  // namespace gaze::monitor
