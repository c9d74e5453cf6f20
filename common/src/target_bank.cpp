#include "gaze/target_bank.hpp"

namespace gaze {

TargetBank::TargetBank(const EstimatorParams& params, int max_targets, double target_memory_s)
    : params_(params), target_memory_s_(target_memory_s) {
  slots_.reserve(static_cast<size_t>(max_targets));
  for (int i = 0; i < max_targets; ++i) slots_.emplace_back(params_);
}

TargetSlot* TargetBank::find(uint32_t id) {
  for (TargetSlot& s : slots_) {
    if (s.used && s.id == id) return &s;
  }
  return nullptr;
}

const TargetSlot* TargetBank::find(uint32_t id) const {
  for (const TargetSlot& s : slots_) {
    if (s.used && s.id == id) return &s;
  }
  return nullptr;
}

TargetSlot* TargetBank::claim(uint32_t id, double now_s, uint32_t tracked_id) {
  TargetSlot* s = find(id);
  if (s == nullptr) {
    // A new target: a free estimator, else the one whose target was seen
    // longest ago, if that is longer than target_memory_s and it is not the
    // one being tracked. Never a recently seen target's.
    for (TargetSlot& x : slots_) {
      if (!x.used) {
        s = &x;
        break;
      }
    }
    if (s == nullptr) {
      for (TargetSlot& x : slots_) {
        if (x.id == tracked_id || x.last_arrival_s >= now_s - target_memory_s_) continue;
        if (s == nullptr || x.last_arrival_s < s->last_arrival_s) s = &x;
      }
    }
    if (s == nullptr) {
      ++rejected_no_slot_;
      return nullptr;
    }
    if (s->used) {
      evicted_counts_ += s->estimator.counters();
      s->estimator = TargetEstimator(params_);
    }
    s->used = true;
    s->id = id;
    s->last_capture_s = -1e300;
    s->last_arrival_s = -1e300;
    s->lost = false;
  }
  return s;
}

MeasurementVerdict TargetBank::fuse(TargetSlot& s, const Measurement& m, double now_s, const BaseMotion* base_at_capture) {
  MeasurementVerdict v;
  if (base_at_capture != nullptr) {
    // Into W with the base where it was when the frame was captured.
    Measurement mw = m;
    mw.p_m = to_world(*base_at_capture, m.p_m);
    mw.cov_m2 = base_at_capture->R_wb * m.cov_m2 * base_at_capture->R_wb.transpose();
    v = s.estimator.add_measurement(mw, now_s);
  } else {
    v = s.estimator.add_measurement(m, now_s);
  }
  if (v == MeasurementVerdict::kFused) {
    s.last_capture_s = m.capture_time_s;
    s.last_arrival_s = now_s;
    s.lost = false;
  }
  return v;
}

void TargetBank::set_truth(TargetSlot& s, double t_s, const Eigen::Vector3d& p_m, const Eigen::Vector3d& v_mps,
                           const Eigen::Vector3d& a_mps2, const BaseMotion* base) {
  if (base != nullptr) {
    // The filter runs in W (docs/CORE.md "Egomotion compensation"); the
    // acceleration is only rotated (the base's own acceleration is not known).
    const BaseMotion& b = *base;
    s.estimator.set_truth(t_s, to_world(b, p_m), world_velocity(b, p_m, v_mps), b.R_wb * a_mps2);
  } else {
    s.estimator.set_truth(t_s, p_m, v_mps, a_mps2);
  }
  s.last_capture_s = t_s;
  s.last_arrival_s = t_s;
  s.lost = false;
}

bool TargetBank::known(uint32_t id, double now_s) const {
  const TargetSlot* s = find(id);
  return s != nullptr && s->last_arrival_s >= now_s - target_memory_s_;
}

const TargetEstimator& TargetBank::estimator_of(uint32_t id) const {
  if (const TargetSlot* s = find(id)) return s->estimator;
  return slots_.front().estimator;
}

EstimatorCounters TargetBank::counters() const {
  EstimatorCounters c = evicted_counts_;
  for (const TargetSlot& s : slots_) c += s.estimator.counters();
  c.rejected_no_target_slot += rejected_no_slot_;
  return c;
}

void TargetBank::reset_all() {
  for (TargetSlot& s : slots_) {
    if (s.used) s.estimator.reset();
  }
}

}  // namespace gaze
