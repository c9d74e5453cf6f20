#include "gaze/sole_source.hpp"

namespace gaze {

SoleSource::Entry* SoleSource::find_or_add(uint64_t writer, uint64_t key, int64_t mono_ns) {
  Entry* oldest = &e_[0];
  for (Entry& e : e_) {
    if (e.writer == writer) return &e;
    if (e.writer == 0 || e.last_ns < oldest->last_ns) oldest = &e;
  }
  // A table full of live writers: the oldest is forgotten (8 live writers on
  // one stream is an intrusion already reported).
  *oldest = Entry{writer, key, mono_ns, mono_ns, false};
  return oldest;
}

SoleSource::Verdict SoleSource::offer(uint64_t writer, uint64_t key, int64_t mono_ns) {
  if (writer == 0) return Verdict::kAccepted;
  Entry* self = find_or_add(writer, key, mono_ns);
  self->key = key;
  if (mono_ns - self->last_ns > live_ns_) self->first_ns = mono_ns;  // back after a silence: a new run
  self->last_ns = mono_ns;
  if (self->intruder) {
    ++refused_;
    return Verdict::kIntruder;
  }
  for (Entry& other : e_) {
    if (&other == self || other.writer == 0 || other.intruder || other.key != key) continue;
    if (mono_ns - other.last_ns > live_ns_) continue;  // silent: a restart, not a second source
    // Two live sources of one role: the later one is the intruder.
    Entry& late = other.first_ns > self->first_ns ? other : *self;
    Entry& early = &late == self ? other : *self;
    late.intruder = true;
    if (!intrusion_) {
      intrusion_ = true;
      intruder_ = late.writer;
      incumbent_ = early.writer;
      intrusion_key_ = key;
    }
    if (&late == self) {
      ++refused_;
      return Verdict::kIntruder;
    }
  }
  return Verdict::kAccepted;
}

}  // namespace gaze
