#include "cycle_join.hpp"

#include <cstdlib>

namespace gaze::monitor {

bool TruthBuffer::add(const Sample& s) {
  if (size_ > 0) {
    const int64_t newest = newest_stamp_ns();
    if (s.stamp_ns <= newest) {
      if (newest - s.stamp_ns <= 1'000'000'000LL) return false;
      first_ = 0;
      size_ = 0;
    }
  }
  if (size_ == kCapacity) {
    first_ = (first_ + 1) % kCapacity;
    --size_;
  }
  ring_[(first_ + size_) % kCapacity] = s;
  ++size_;
  return true;
}

bool TruthBuffer::at(int64_t stamp_ns, int64_t max_hold_ns, Sample& out) const {
  if (size_ == 0) return false;
  const Sample& oldest = get(0);
  const Sample& newest = get(size_ - 1);
  if (stamp_ns <= oldest.stamp_ns || stamp_ns >= newest.stamp_ns) {
    const Sample& near = stamp_ns <= oldest.stamp_ns ? oldest : newest;
    if (std::llabs(stamp_ns - near.stamp_ns) > max_hold_ns) return false;
    out = near;
    out.stamp_ns = stamp_ns;
    return true;
  }
  // First sample with a stamp >= stamp_ns (exists: stamp_ns < newest).
  size_t lo = 0, hi = size_ - 1;
  while (lo < hi) {
    const size_t mid = (lo + hi) / 2;
    if (get(mid).stamp_ns < stamp_ns) lo = mid + 1;
    else hi = mid;
  }
  const Sample& b = get(lo);
  const Sample& a = get(lo - 1);  // lo >= 1 since stamp_ns > oldest
  if (b.stamp_ns - a.stamp_ns > 2 * max_hold_ns + 1) {
    // A gap in the stream: interpolate only if one end is close enough.
    const Sample& near = (stamp_ns - a.stamp_ns) <= (b.stamp_ns - stamp_ns) ? a : b;
    if (std::llabs(stamp_ns - near.stamp_ns) > max_hold_ns) return false;
  }
  const double f = static_cast<double>(stamp_ns - a.stamp_ns) / static_cast<double>(b.stamp_ns - a.stamp_ns);
  out.stamp_ns = stamp_ns;
  out.trajectory_time_s = a.trajectory_time_s + f * (b.trajectory_time_s - a.trajectory_time_s);
  out.position_m = a.position_m + f * (b.position_m - a.position_m);
  return true;
}

void JointStateBuffer::add(const gaze_msgs_JointState& js) {
  Sample& s = ring_[next_];
  s.stamp_ns = js.stamp_ns;
  s.n_joints = js.n_joints;
  for (size_t i = 0; i < s.velocity_rad_s.size(); ++i) s.velocity_rad_s[i] = i < js.n_joints ? js.velocity_rad_s[i] : 0.0;
  next_ = (next_ + 1) % kCapacity;
  if (size_ < kCapacity) ++size_;
}

const JointStateBuffer::Sample* JointStateBuffer::nearest(int64_t stamp_ns, int64_t max_gap_ns) const {
  const Sample* best = nullptr;
  int64_t best_gap = max_gap_ns + 1;
  for (size_t i = 0; i < size_; ++i) {
    const int64_t gap = std::llabs(ring_[i].stamp_ns - stamp_ns);
    if (gap < best_gap) {
      best_gap = gap;
      best = &ring_[i];
    }
  }
  return best;
}

PendingCycle* PendingCycles::add(const gaze_msgs_ControllerStatus& st, int64_t now_mono_ns, int64_t now_ns) {
  PendingCycle* slot = nullptr;
  for (PendingCycle& c : slots_) {
    if (!c.used) {
      slot = &c;
      break;
    }
  }
  if (!slot) return nullptr;
  slot->used = true;
  slot->received_mono_ns = now_mono_ns;
  slot->monitor_receive_ns = now_ns;
  slot->status = st;
  slot->has_apply = false;
  for (Orphan& o : orphans_) {
    if (o.used && o.apply.controller_id == st.controller_id && o.apply.command_seq == st.cycle) {
      slot->apply = o.apply;
      slot->has_apply = true;
      o.used = false;
      break;
    }
  }
  return slot;
}

PendingCycle* PendingCycles::attach(const gaze_msgs_ServoApply& ap, int64_t now_mono_ns) {
  for (PendingCycle& c : slots_) {
    if (c.used && !c.has_apply && c.status.controller_id == ap.controller_id && c.status.cycle == ap.command_seq) {
      c.apply = ap;
      c.has_apply = true;
      return &c;
    }
  }
  Orphan& o = orphans_[next_orphan_];
  next_orphan_ = (next_orphan_ + 1) % kOrphanCapacity;
  o.used = true;
  o.received_mono_ns = now_mono_ns;
  o.apply = ap;
  return nullptr;
}

PendingCycle* PendingCycles::oldest() {
  PendingCycle* best = nullptr;
  for (PendingCycle& c : slots_) {
    if (c.used && (!best || c.received_mono_ns < best->received_mono_ns)) best = &c;
  }
  return best;
}

void PendingCycles::expire_orphans(int64_t now_mono_ns, int64_t max_age_ns) {
  for (Orphan& o : orphans_) {
    if (o.used && now_mono_ns - o.received_mono_ns > max_age_ns) o.used = false;
  }
}

size_t PendingCycles::size() const {
  size_t n = 0;
  for (const PendingCycle& c : slots_) n += c.used ? 1 : 0;
  return n;
}

}  // namespace gaze::monitor
