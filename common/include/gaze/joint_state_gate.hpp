#pragma once
/// The controller service's intake of joint states (gaze/joint_state, every
/// 5 ms from the servo gateway), without middleware: validation, the sample
/// in use, its freshness, and its carry-over to the cycle instant.
///  - Refused (counted, with the reason): a wrong joint count, values not
///    finite, a sequence number not increasing for its DDS writer (SeqBook:
///    a restarted servo gateway is a new writer and is accepted at once).
///  - Freshness is measured on this process's CLOCK_MONOTONIC from the
///    sample's arrival, never from the servo computer's stamp: a clock step
///    of either computer cannot make a joint state look fresh or stale.
///    The stamp's transit (this computer's realtime at arrival - the stamp)
///    is tracked only to report clock steps of the servo computer.
/// Pure, no allocation after construction.
#include "gaze/clock_watch.hpp"
#include "gaze/seq_book.hpp"
#include "gaze/types.hpp"

#include <cstdint>

namespace gaze {

enum class JointStateVerdict : uint8_t { kAccepted, kWrongJointCount, kNotFinite, kSeqNotIncreasing };
const char* to_string(JointStateVerdict v);

class JointStateGate {
 public:
  /// n: joints of the model; max_age_s: older (since arrival) is not used;
  /// carry_max_s: the carry-over to the cycle instant is at most this long.
  JointStateGate(int n, double max_age_s, double carry_max_s = 0.010);
  /// One sample from `writer`, arrived at rx_mono_ns (this process's
  /// monotonic clock) and rx_rt_ns (its realtime clock).
  JointStateVerdict offer(uint64_t writer, uint64_t seq, uint32_t n_joints, const double* q_rad, const double* qd_radps,
                          int64_t stamp_rt_ns, int64_t rx_mono_ns, int64_t rx_rt_ns);
  bool have() const { return have_; }
  /// A sample arrived within max_age_s and its writer is alive.
  bool fresh(int64_t mono_now_ns, int32_t alive_writers) const;
  /// The sample in use carried to mono_now_ns with its measured velocity
  /// (at most carry_max_s). Zero when there is none.
  void position_at(int64_t mono_now_ns, VecJ& q_rad) const;
  const VecJ& q_rad() const { return q_; }
  const VecJ& qd_radps() const { return qd_; }
  int64_t stamp_rt_ns() const { return stamp_rt_ns_; }
  uint64_t seq() const { return seq_; }
  /// The servo computer's clock stepped (seen on the stamps' transit): how
  /// many times, the last step [ns].
  uint64_t writer_clock_steps() const { return transit_.steps(); }
  int64_t last_writer_step_ns() const { return transit_.last_step_ns(); }
  /// This computer's clock stepped by step_ns (ClockStepDetector).
  void local_clock_step(int64_t step_ns) { transit_.shift(step_ns); }

 private:
  int n_;
  int64_t max_age_ns_, carry_max_ns_;
  SeqBook seqs_;
  TransitTracker transit_;
  uint64_t transit_writer_ = 0;
  bool have_ = false;
  VecJ q_, qd_;
  int64_t stamp_rt_ns_ = 0, rx_mono_ns_ = 0;
  uint64_t seq_ = 0;
};

}  // namespace gaze
