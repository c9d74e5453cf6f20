#include "joint_history.hpp"

#include <algorithm>

namespace gaze::vision {

const char* to_string(JointLookup r) {
  switch (r) {
    case JointLookup::kOk: return "ok";
    case JointLookup::kEmpty: return "no joint state yet";
    case JointLookup::kTooOld: return "no joint state around the exposure";
    case JointLookup::kNotYet: return "joint state late or stalled";
  }
  return "?";
}

bool JointHistory::add(int64_t stamp_ns, const double* position_rad, const double* velocity_radps, uint32_t n) {
  if (static_cast<int>(n) < n_joints_) return false;
  if (count_ > 0 && stamp_ns <= newest_ns()) {
    if (newest_ns() - stamp_ns <= kRestartBackNs) return false;
    count_ = 0;  // a restart or a clock step back: the old samples are of another time line
    newest_ = -1;
  }
  newest_ = (newest_ + 1) % kCapacity;
  Slot& s = slots_[static_cast<size_t>(newest_)];
  s.stamp_ns = stamp_ns;
  for (int j = 0; j < n_joints_; ++j) {
    s.q[static_cast<size_t>(j)] = position_rad[j];
    s.qd[static_cast<size_t>(j)] = velocity_radps != nullptr ? velocity_radps[j] : 0.0;
  }
  count_ = std::min(count_ + 1, kCapacity);
  return true;
}

JointLookup JointHistory::at(int64_t t_ns, int64_t max_gap_ns, VecJ& q_rad) const {
  if (count_ == 0) return JointLookup::kEmpty;
  q_rad.resize(n_joints_);
  const Slot& newest = slot_back(0);
  if (t_ns >= newest.stamp_ns) {
    const int64_t ahead_ns = t_ns - newest.stamp_ns;
    if (ahead_ns > max_gap_ns) return JointLookup::kNotYet;
    const double dt_s = static_cast<double>(ahead_ns) * 1e-9;
    for (int j = 0; j < n_joints_; ++j) {
      q_rad[j] = newest.q[static_cast<size_t>(j)] + newest.qd[static_cast<size_t>(j)] * dt_s;
    }
    return JointLookup::kOk;
  }
  for (int k = 1; k < count_; ++k) {
    const Slot& a = slot_back(k);
    if (a.stamp_ns > t_ns) continue;
    const Slot& b = slot_back(k - 1);
    if (t_ns - a.stamp_ns > max_gap_ns || b.stamp_ns - t_ns > max_gap_ns) return JointLookup::kTooOld;
    const double w = static_cast<double>(t_ns - a.stamp_ns) / static_cast<double>(b.stamp_ns - a.stamp_ns);
    for (int j = 0; j < n_joints_; ++j) {
      const auto i = static_cast<size_t>(j);
      q_rad[j] = a.q[i] + w * (b.q[i] - a.q[i]);
    }
    return JointLookup::kOk;
  }
  return JointLookup::kTooOld;
}

}  // namespace gaze::vision
