#pragma once
/// The controller service's intake of joint states (gaze/joint_state, every
/// 5 ms from the servo gateway), without middleware: validation, the sample
/// in use, its freshness, and its carry-over to the cycle instant.
///  - Refused (counted, with the reason): a wrong joint count, values not
///    finite, a sequence number not increasing for its DDS writer (SeqBook:
///    a restarted servo gateway is a new writer and is accepted at once).
///  - Freshness is measured on this process's CLOCK_MONOTONIC from the
///    sample's arrival; a sample that arrived more than max_age_s later than
///    its writer's transit floor (step-free: this computer's realtime at
///    arrival minus its clock steps, minus the stamp minus the servo
///    computer's clock steps) is refused as late (a slower network). A clock
///    step of either computer therefore neither makes a joint state look
///    fresh nor stale; it is reported.
/// Pure, no allocation after construction.
#include "gaze/clock_watch.hpp"
#include "gaze/seq_book.hpp"
#include "gaze/types.hpp"

#include <cstdint>

namespace gaze {

enum class JointStateVerdict : uint8_t { kAccepted, kWrongJointCount, kNotFinite, kSeqNotIncreasing, kLate };
const char* to_string(JointStateVerdict v);

class JointStateGate {
 public:
  /// n: joints of the model; max_age_s: older (since arrival) is not used;
  /// carry_max_s: the carry-over to the cycle instant is at most this long.
  JointStateGate(int n, double max_age_s, double carry_max_s = 0.010);
  /// One sample from `writer`, arrived at rx_mono_ns (this process's
  /// monotonic clock) and rx_rt_ns (its realtime clock).
  /// sender_steps_ns: the sum of the servo computer's clock steps (in the
  /// sample); local_steps_ns: this computer's (ClockStepDetector::total_ns).
  JointStateVerdict offer(uint64_t writer, uint64_t seq, uint32_t n_joints, const double* q_rad, const double* qd_radps,
                          int64_t stamp_rt_ns, int64_t sender_steps_ns, int64_t rx_mono_ns, int64_t rx_rt_ns,
                          int64_t local_steps_ns = 0);
  bool have() const { return have_; }
  /// A sample arrived within max_age_s and its writer is alive.
  bool fresh(int64_t mono_now_ns, int32_t alive_writers) const;
  /// The sample in use carried to mono_now_ns with its measured velocity:
  /// over the time since its arrival plus its own transit (sampling instant
  /// -> arrival, step-free, within [0, carry_max_s]), at most carry_max_s in
  /// all. Zero when there is none.
  void position_at(int64_t mono_now_ns, VecJ& q_rad) const;
  const VecJ& q_rad() const { return q_; }
  const VecJ& qd_radps() const { return qd_; }
  int64_t stamp_rt_ns() const { return stamp_rt_ns_; }
  uint64_t seq() const { return seq_; }
  /// The servo computer's clock stepped (seen on the stamps' transit): how
  /// many times, the last step [ns].
  uint64_t writer_clock_steps() const { return writer_steps_; }
  int64_t last_writer_step_ns() const { return last_writer_step_ns_; }
  /// How far the last sample was above its writer's transit floor [ns].
  int64_t excess_ns() const { return transit_.excess_ns(); }

 private:
  int n_;
  int64_t max_age_ns_, carry_max_ns_;
  SeqBook seqs_;
  TransitTracker transit_;
  uint64_t transit_writer_ = 0;
  int64_t sender_steps_ns_ = 0, last_writer_step_ns_ = 0;
  uint64_t writer_steps_ = 0;
  bool have_ = false;
  VecJ q_, qd_;
  int64_t stamp_rt_ns_ = 0, rx_mono_ns_ = 0, transit_ns_ = 0;
  uint64_t seq_ = 0;
};

}  // namespace gaze
