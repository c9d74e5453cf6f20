#pragma once
/// Time on a robot network: every age and timeout is measured on the
/// CLOCK_MONOTONIC of the process that judges it; realtime stamps from other
/// computers only feed the latency chain. Two helpers make that safe:
///
///  - ClockStepDetector watches this process's CLOCK_REALTIME against its
///    CLOCK_MONOTONIC and reports a step (NTP, PTP, a user setting the clock).
///  - TransitTracker follows, per sender, the apparent transit of its stamps
///    (local realtime at receipt - sender's realtime stamp): clock offset plus
///    network delay. Its floor (the minimum, slowly forgotten) is the
///    sender's baseline; a sample far above the floor arrived late (it sat in
///    a queue, or this process was stalled), one far below it is stamped
///    ahead of any possible transit; a run of samples that all move
///    by the same amount is a clock step of either computer, and the floor is
///    re-based on it instead of refusing every sample from then on.
/// Pure, no allocation, no clock reads: callers pass the instants.
#include <cstdint>

namespace gaze {

class ClockStepDetector {
 public:
  /// threshold_ns: a change of (realtime - monotonic) larger than this is a step.
  explicit ClockStepDetector(int64_t threshold_ns = 1000000) : threshold_ns_(threshold_ns) {}
  /// One reading: monotonic before, realtime, monotonic after (the pair of
  /// monotonic reads bounds a preemption between them; a reading whose
  /// monotonic reads are more than 100 us apart is ignored). Returns the step
  /// [ns] (realtime moved by this much relative to monotonic) or 0.
  int64_t check(int64_t mono_before_ns, int64_t rt_ns, int64_t mono_after_ns);
  uint64_t steps() const { return steps_; }
  int64_t last_step_ns() const { return last_step_ns_; }
  /// The sum of every step so far [ns]: realtime - this is step-free. Sent
  /// with every stamp (JointCommand, JointState: clock_steps_ns), so that a
  /// receiver can take a sender's steps out of its stamps.
  int64_t total_ns() const { return total_ns_; }
  /// realtime - monotonic as last read [ns].
  int64_t offset_ns() const { return offset_ns_; }

 private:
  int64_t threshold_ns_;
  bool have_ = false;
  int64_t offset_ns_ = 0;
  uint64_t steps_ = 0;
  int64_t last_step_ns_ = 0;
  int64_t total_ns_ = 0;
};

enum class TransitVerdict : uint8_t {
  kOnTime,       ///< within excess_max of the sender's floor
  kLate,         ///< more than excess_max above the floor: arrived late (or a step not yet confirmed)
  kEarly,        ///< more than step_min below the floor: stamped ahead (a step not yet confirmed)
  kStepRebased,  ///< a clock step (either side) was recognised; the floor moved; this sample is on time
};

struct TransitParams {
  int64_t excess_max_ns = 45000000;   ///< later than this above the floor: late [ns]
  int64_t step_min_ns = 5000000;      ///< a floor move of at least this is a clock step [ns]
  int64_t agree_ns = 5000000;         ///< consecutive late samples within this of each other: a step [ns]
  int confirm = 2;                    ///< consecutive agreeing off-floor samples that confirm a step; 0: never
                                      ///< (the transits are step-free: both ends' steps taken out): a late
                                      ///< sample is late however many follow (a longer network delay)
  double forget_per_s = 1e-3;         ///< the floor rises this much per second of monotonic time (drift) [s/s];
                                      ///< step-free use: 1e-4 (two free-running clocks drift < 100 ppm)
};

class TransitTracker {
 public:
  TransitTracker() = default;
  explicit TransitTracker(const TransitParams& p) : p_(p) {}
  /// A sample with apparent transit `transit_ns` (local realtime at receipt
  /// minus the sender's stamp), received at monotonic `mono_ns`.
  TransitVerdict observe(int64_t transit_ns, int64_t mono_ns);
  /// How far the last sample was above the floor [ns] (negative: below).
  int64_t excess_ns() const { return excess_ns_; }
  int64_t floor_ns() const { return floor_ns_; }
  bool primed() const { return have_; }
  /// This computer's clock stepped by step_ns (ClockStepDetector): every
  /// later transit moves by as much, so does the floor.
  void shift(int64_t step_ns) {
    if (have_) floor_ns_ += step_ns;
    stepped_ns_ += step_ns;
  }
  /// The sum of every step so far (recognised or shifted) [ns]: transit -
  /// stepped_ns() is the transit as it was before any step, i.e. the network
  /// delay when the clocks agreed at the start.
  int64_t stepped_ns() const { return stepped_ns_; }
  /// The last step recognised [ns] (transit moved by this much) and how many.
  int64_t last_step_ns() const { return last_step_ns_; }
  uint64_t steps() const { return steps_; }
  void reset() { *this = TransitTracker(p_); }

 private:
  TransitParams p_;
  bool have_ = false;
  int64_t floor_ns_ = 0;
  int64_t floor_mono_ns_ = 0;
  int64_t excess_ns_ = 0;
  int late_run_ = 0;
  int64_t late_first_ns_ = 0;
  int64_t last_step_ns_ = 0;
  int64_t stepped_ns_ = 0;
  uint64_t steps_ = 0;
};

}  // namespace gaze
