#include "gaze/joint_state_gate.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gaze {

const char* to_string(JointStateVerdict v) {
  switch (v) {
    case JointStateVerdict::kAccepted: return "accepted";
    case JointStateVerdict::kWrongJointCount: return "wrong joint count";
    case JointStateVerdict::kNotFinite: return "not finite";
    case JointStateVerdict::kSeqNotIncreasing: return "sequence number not increasing";
    case JointStateVerdict::kLate: return "arrived late or stamped ahead (more than joint_state_max_age_s off its writer's transit floor)";
  }
  return "unknown";
}

JointStateGate::JointStateGate(int n, double max_age_s, double carry_max_s)
    : n_(n),
      max_age_ns_(static_cast<int64_t>(max_age_s * 1e9)),
      carry_max_ns_(static_cast<int64_t>(carry_max_s * 1e9)),
      transit_() {
  if (n <= 0 || !(max_age_s > 0.0) || !(carry_max_s >= 0.0)) {
    throw std::invalid_argument("JointStateGate: needs joints, a positive max age and a non-negative carry-over");
  }
  q_ = VecJ::Zero(n);
  qd_ = VecJ::Zero(n);
  TransitParams tp;
  tp.excess_max_ns = max_age_ns_;
  tp.confirm = 0;          // step-free transits: late stays late
  tp.forget_per_s = 1e-4;  // only the clocks' frequency drift
  transit_ = TransitTracker(tp);
}

JointStateVerdict JointStateGate::offer(uint64_t writer, uint64_t seq, uint32_t n_joints, const double* q_rad,
                                        const double* qd_radps, int64_t stamp_rt_ns, int64_t sender_steps_ns, int64_t rx_mono_ns,
                                        int64_t rx_rt_ns, int64_t local_steps_ns) {
  if (n_joints != static_cast<uint32_t>(n_)) return JointStateVerdict::kWrongJointCount;
  for (int i = 0; i < n_; ++i) {
    if (!std::isfinite(q_rad[i]) || !std::isfinite(qd_radps[i])) return JointStateVerdict::kNotFinite;
  }
  if (!seqs_.accept(writer, seq)) return JointStateVerdict::kSeqNotIncreasing;
  if (writer != transit_writer_) {
    TransitParams tp;
    tp.excess_max_ns = max_age_ns_;
    tp.confirm = 0;
    tp.forget_per_s = 1e-4;
    transit_ = TransitTracker(tp);
    transit_writer_ = writer;
    sender_steps_ns_ = sender_steps_ns;
  }
  if (sender_steps_ns != sender_steps_ns_) {
    ++writer_steps_;
    last_writer_step_ns_ = sender_steps_ns - sender_steps_ns_;
    sender_steps_ns_ = sender_steps_ns;
  }
  const int64_t transit = (rx_rt_ns - local_steps_ns) - (stamp_rt_ns - sender_steps_ns);
  if (transit_.observe(transit, rx_mono_ns) != TransitVerdict::kOnTime) return JointStateVerdict::kLate;
  for (int i = 0; i < n_; ++i) {
    q_[i] = q_rad[i];
    qd_[i] = qd_radps[i];
  }
  stamp_rt_ns_ = stamp_rt_ns;
  rx_mono_ns_ = rx_mono_ns;
  transit_ns_ = std::clamp(transit, int64_t{0}, carry_max_ns_);
  seq_ = seq;
  have_ = true;
  return JointStateVerdict::kAccepted;
}

bool JointStateGate::fresh(int64_t mono_now_ns, int32_t alive_writers) const {
  return have_ && alive_writers > 0 && mono_now_ns - rx_mono_ns_ <= max_age_ns_;
}

void JointStateGate::position_at(int64_t mono_now_ns, VecJ& q_rad) const {
  if (!have_) {
    q_rad.setZero();
    return;
  }
  const double age_s =
      static_cast<double>(std::clamp(mono_now_ns - rx_mono_ns_ + transit_ns_, int64_t{0}, carry_max_ns_)) * 1e-9;
  q_rad = q_ + qd_ * age_s;
}

}  // namespace gaze
