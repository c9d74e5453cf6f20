#pragma once
/// The controller's targets (docs/GOALS.md "Several targets"): one
/// TargetEstimator per recently seen target id, in a fixed number of slots
/// (goals.max_targets, allocated at construction, never resized). A new id
/// takes a free slot, else the slot of the target seen longest ago if that
/// was longer than target_memory_s and it is not the tracked one; otherwise
/// the observation is refused (counted as rejected_no_target_slot). Each
/// slot's estimator is fed by its own target's observations all the time
/// (its jump resets and rejections are its own counts); the slot remembers
/// when the newest fused observation was captured and arrived, and whether
/// the target was declared lost. The frame of what is fused (B, or W when
/// egomotion is compensated) is the caller's: a base pose, when given, takes
/// an observation from B into W. Pure, no allocation after construction.
#include "gaze/egomotion.hpp"
#include "gaze/target_estimator.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace gaze {

struct TargetSlot {
  bool used = false;
  uint32_t id = 0;
  TargetEstimator estimator;
  double last_capture_s = -1e300;  ///< capture time of the newest fused observation [s]
  double last_arrival_s = -1e300;  ///< its arrival [s]
  bool lost = false;               ///< declared lost (not seen for coast_s) and not seen since
  explicit TargetSlot(const EstimatorParams& p) : estimator(p) {}
};

class TargetBank {
 public:
  /// max_targets slots (>= 1; the caller checks the range). Allocates.
  TargetBank(const EstimatorParams& params, int max_targets, double target_memory_s);
  /// The slot of target id, or nullptr.
  TargetSlot* find(uint32_t id);
  const TargetSlot* find(uint32_t id) const;
  /// The slot of id, or a free or forgotten one taken for it (a taken slot's
  /// estimator restarts, its counts kept); nullptr (counted) if none. The
  /// slot of tracked_id (UINT32_MAX: none) is never taken.
  TargetSlot* claim(uint32_t id, double now_s, uint32_t tracked_id);
  /// Offers observation m, arrived at now_s, to slot s: into W with
  /// *base_at_capture first when given. On kFused the slot's times are set
  /// and it is no longer lost.
  MeasurementVerdict fuse(TargetSlot& s, const Measurement& m, double now_s, const BaseMotion* base_at_capture);
  /// The ideal-sensing reference: slot s knows its target exactly at t_s
  /// (frame B, or W through *base when given; the acceleration only rotated).
  void set_truth(TargetSlot& s, double t_s, const Eigen::Vector3d& p_m, const Eigen::Vector3d& v_mps,
                 const Eigen::Vector3d& a_mps2, const BaseMotion* base);
  /// Target id fused within target_memory_s before now_s.
  bool known(uint32_t id, double now_s) const;
  /// The estimator of target id, or the first slot's if id has none.
  const TargetEstimator& estimator_of(uint32_t id) const;
  /// Counts over every estimator since start (those of evicted targets and
  /// the observations refused for want of a slot included).
  EstimatorCounters counters() const;
  /// Every used slot's estimator starts afresh (its frame changed).
  void reset_all();
  std::vector<TargetSlot>& slots() { return slots_; }
  const std::vector<TargetSlot>& slots() const { return slots_; }

 private:
  EstimatorParams params_;
  double target_memory_s_;
  std::vector<TargetSlot> slots_;  ///< sized once; never resized
  EstimatorCounters evicted_counts_;  ///< counts of estimators whose slot went to a new target
  uint64_t rejected_no_slot_ = 0;
};

}  // namespace gaze
