#include "gaze/clock_watch.hpp"

#include <cstdlib>

namespace gaze {

int64_t ClockStepDetector::check(int64_t mono_before_ns, int64_t rt_ns, int64_t mono_after_ns) {
  if (mono_after_ns - mono_before_ns > 100000) return 0;  // preempted between the reads: no information
  const int64_t offset = rt_ns - (mono_before_ns + (mono_after_ns - mono_before_ns) / 2);
  if (!have_) {
    have_ = true;
    offset_ns_ = offset;
    return 0;
  }
  const int64_t d = offset - offset_ns_;
  offset_ns_ = offset;  // slewing (NTP adjtime, at most 0.5 ms/s) follows along below the threshold
  if (std::llabs(d) <= threshold_ns_) return 0;
  ++steps_;
  last_step_ns_ = d;
  total_ns_ += d;
  return d;
}

TransitVerdict TransitTracker::observe(int64_t transit_ns, int64_t mono_ns) {
  if (!have_) {
    have_ = true;
    floor_ns_ = transit_ns;
    floor_mono_ns_ = mono_ns;
    excess_ns_ = 0;
    return TransitVerdict::kOnTime;
  }
  // The floor forgets slowly: the two clocks may drift apart (or slew).
  const int64_t dt = mono_ns - floor_mono_ns_;
  if (dt > 0) {
    floor_ns_ += static_cast<int64_t>(static_cast<double>(dt) * p_.forget_per_s);
    floor_mono_ns_ = mono_ns;
  }
  excess_ns_ = transit_ns - floor_ns_;
  if (p_.confirm <= 0) {
    // Step-free transits: above the floor by more than excess_max is late,
    // and stays late (a longer delay); below it by up to excess_max is a
    // faster sample (a new floor); further below is a stamp ahead of any
    // possible transit (a wrong or rogue stamp): refused, the floor kept.
    if (excess_ns_ < -p_.excess_max_ns) return TransitVerdict::kEarly;
    if (excess_ns_ < 0) floor_ns_ = transit_ns;
    return excess_ns_ <= p_.excess_max_ns ? TransitVerdict::kOnTime : TransitVerdict::kLate;
  }
  if (excess_ns_ >= -p_.step_min_ns && excess_ns_ <= p_.excess_max_ns) {
    if (excess_ns_ < 0) floor_ns_ = transit_ns;  // a new fastest sample
    late_run_ = 0;
    return TransitVerdict::kOnTime;
  }
  // Off the floor: late (a queue, a stalled receiver or sender give samples
  // of different lateness) or early (no sample travels faster than the
  // fastest so far). A clock step of either computer gives the same offset,
  // sample after sample: `confirm` agreeing samples re-base the floor.
  if (late_run_ > 0 && std::llabs(excess_ns_ - late_first_ns_) <= p_.agree_ns) {
    ++late_run_;
  } else {
    late_run_ = 1;
    late_first_ns_ = excess_ns_;
  }
  if (late_run_ >= p_.confirm) {
    last_step_ns_ = excess_ns_;
    stepped_ns_ += excess_ns_;
    ++steps_;
    floor_ns_ = transit_ns;
    excess_ns_ = 0;
    late_run_ = 0;
    return TransitVerdict::kStepRebased;
  }
  return excess_ns_ > 0 ? TransitVerdict::kLate : TransitVerdict::kEarly;
}
}  // namespace gaze
