#include "wire.hpp"

#include "gaze/target_position.hpp"

#include <bit>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace gaze::vision {
namespace {

// Byte offsets of the layout (docs/WIRE_FORMATS.md): v2 is v1 plus the target id at its end.
constexpr size_t kOffMagic = 0, kOffVersion = 4, kOffFlags = 5, kOffFrame = 6, kOffSeq = 8, kOffCapture = 16,
                 kOffX = 24, kOffTarget = 48;
static_assert(kOffTarget == kDatagramSizeV1 && kOffTarget + 4 == kDatagramSizeV2);
constexpr size_t kNoBook = kMaxTargetsPerSender;

// Explicit little-endian (de)serialisation: independent of the host's byte order.
void put_u16(uint8_t* p, uint16_t v) {
  for (int i = 0; i < 2; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
void put_u64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t get_u32(const uint8_t* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
uint64_t get_u64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

// a - b in seconds without signed overflow for any pair of int64 values.
double seconds_between(int64_t a, int64_t b) { return (static_cast<double>(a) - static_cast<double>(b)) * 1e-9; }

ParseResult reject(ParseResult r, RejectReason why) {
  r.reason = why;
  return r;
}

}  // namespace

const char* to_string(RejectReason r) {
  switch (r) {
    case RejectReason::kNone: return "accepted";
    case RejectReason::kWrongSize: return "wrong size";
    case RejectReason::kBadMagic: return "bad magic";
    case RejectReason::kBadVersion: return "unsupported version";
    case RejectReason::kUnknownFlags: return "unknown flags";
    case RejectReason::kBadFrame: return "unsupported frame";
    case RejectReason::kNotFinite: return "position not finite";
    case RejectReason::kOutOfRange: return "position out of range";
    case RejectReason::kBehindHead: return "position behind the head";
    case RejectReason::kClockSkew: return "capture time too far from now";
    case RejectReason::kTooManyTargets: return "too many targets";
    case RejectReason::kSequenceNotIncreasing: return "sequence not increasing";
    case RejectReason::kCaptureTimeBackwards: return "capture time went back";
  }
  return "unknown";
}

const char* short_name(RejectReason r) {
  switch (r) {
    case RejectReason::kNone: return "ok";
    case RejectReason::kWrongSize: return "size";
    case RejectReason::kBadMagic: return "magic";
    case RejectReason::kBadVersion: return "version";
    case RejectReason::kUnknownFlags: return "flags";
    case RejectReason::kBadFrame: return "frame";
    case RejectReason::kNotFinite: return "nan";
    case RejectReason::kOutOfRange: return "range";
    case RejectReason::kBehindHead: return "behind";
    case RejectReason::kClockSkew: return "skew";
    case RejectReason::kTooManyTargets: return "targets";
    case RejectReason::kSequenceNotIncreasing: return "seq";
    case RejectReason::kCaptureTimeBackwards: return "time";
  }
  return "unknown";
}

const TargetBook* WireState::find(uint32_t target_id) const {
  for (const TargetBook& b : books) {
    if (b.used && b.target_id == target_id) return &b;
  }
  return nullptr;
}

size_t WireState::used() const {
  size_t n = 0;
  for (const TargetBook& b : books) n += b.used ? 1 : 0;
  return n;
}

Datagram encode_observation(const WireObservation& obs) {
  Datagram d;
  uint8_t* b = d.data();
  d.length = obs.version == kWireVersion1 ? kDatagramSizeV1 : kDatagramSizeV2;
  put_u32(b + kOffMagic, kWireMagic);
  b[kOffVersion] = obs.version;
  b[kOffFlags] = obs.flags;
  put_u16(b + kOffFrame, obs.frame_id);
  put_u64(b + kOffSeq, obs.seq);
  put_u64(b + kOffCapture, static_cast<uint64_t>(obs.capture_time_ns));
  for (size_t i = 0; i < 3; ++i) put_u64(b + kOffX + 8 * i, std::bit_cast<uint64_t>(obs.position_m[i]));
  if (d.length == kDatagramSizeV2) put_u32(b + kOffTarget, obs.target_id);
  return d;
}

ParseResult parse_observation(const uint8_t* data, size_t len, const WireLimits& limits, WireState& state,
                              int64_t now_ns) {
  ParseResult r;
  char* d = r.detail;
  const size_t dn = sizeof r.detail;
  if ((len != kDatagramSizeV1 && len != kDatagramSizeV2) || data == nullptr) {
    std::snprintf(d, dn, "expected %zu (v1) or %zu (v2) bytes, got %zu", kDatagramSizeV1, kDatagramSizeV2,
                  data ? len : size_t{0});
    return reject(r, RejectReason::kWrongSize);
  }
  const uint32_t magic = get_u32(data + kOffMagic);
  if (magic != kWireMagic) {
    std::snprintf(d, dn, "expected 0x%08" PRIx32 " (\"GZOB\"), got 0x%08" PRIx32, kWireMagic, magic);
    return reject(r, RejectReason::kBadMagic);
  }
  WireObservation& o = r.obs;
  o.version = data[kOffVersion];
  const size_t want = datagram_size(o.version);
  if (want == 0) {
    std::snprintf(d, dn, "expected version %u or %u, got %u", unsigned{kWireVersion1}, unsigned{kWireVersion2},
                  unsigned{o.version});
    return reject(r, RejectReason::kBadVersion);
  }
  if (len != want) {
    std::snprintf(d, dn, "expected %zu bytes for version %u, got %zu", want, unsigned{o.version}, len);
    return reject(r, RejectReason::kWrongSize);
  }
  o.flags = data[kOffFlags];
  if ((o.flags & ~kFlagsKnown) != 0) {
    std::snprintf(d, dn, "expected flags within 0x%02x, got 0x%02x", unsigned{kFlagsKnown}, unsigned{o.flags});
    return reject(r, RejectReason::kUnknownFlags);
  }
  o.frame_id = get_u16(data + kOffFrame);
  if (o.frame_id != kFrameHeadBase) {
    std::snprintf(d, dn, "expected frame %u (head base B), got %u", unsigned{kFrameHeadBase}, unsigned{o.frame_id});
    return reject(r, RejectReason::kBadFrame);
  }
  o.seq = get_u64(data + kOffSeq);
  o.capture_time_ns = static_cast<int64_t>(get_u64(data + kOffCapture));
  o.target_id = o.version == kWireVersion2 ? get_u32(data + kOffTarget) : 0;
  for (size_t i = 0; i < 3; ++i) {
    o.position_m[i] = std::bit_cast<double>(get_u64(data + kOffX + 8 * i));
    if (!std::isfinite(o.position_m[i])) {
      std::snprintf(d, dn, "expected a finite %c, got %g", "xyz"[i], o.position_m[i]);
      return reject(r, RejectReason::kNotFinite);
    }
  }
  // The core's rule, shared with trajectory files (gaze::check_target_position).
  const Eigen::Vector3d p_m(o.position_m[0], o.position_m[1], o.position_m[2]);
  const TargetPositionFault fault = check_target_position(p_m, limits.max_range_m);
  if (fault != TargetPositionFault::kNone) {
    describe_target_position_fault(fault, p_m, limits.max_range_m, d, dn);
    return reject(r, fault == TargetPositionFault::kBehindHead ? RejectReason::kBehindHead : RejectReason::kOutOfRange);
  }
  const double skew_s = seconds_between(o.capture_time_ns, now_ns);
  if (!(std::abs(skew_s) <= limits.max_clock_skew_s)) {
    std::snprintf(d, dn, "expected capture time within %g s of now, got %+.3f s (clocks synchronised?)",
                  limits.max_clock_skew_s, skew_s);
    return reject(r, RejectReason::kClockSkew);
  }
  // The target's book: its own; else a free one; else the one silent longest,
  // if silent for over resync_after_s (it would resync anyway). Nothing is
  // written before the datagram is accepted.
  auto silent = [&](const TargetBook& b) { return seconds_between(now_ns, b.last_accept_ns) > limits.resync_after_s; };
  size_t slot = kNoBook;
  for (size_t i = 0; i < state.books.size() && slot == kNoBook; ++i) {
    if (state.books[i].used && state.books[i].target_id == o.target_id) slot = i;
  }
  const bool known = slot != kNoBook;
  for (size_t i = 0; i < state.books.size() && slot == kNoBook; ++i) {
    if (!state.books[i].used) slot = i;
  }
  if (slot == kNoBook) {  // all in use: the longest silent, the first of equals
    for (size_t i = 0; i < state.books.size(); ++i) {
      const TargetBook& b = state.books[i];
      if (silent(b) && (slot == kNoBook || b.last_accept_ns < state.books[slot].last_accept_ns)) slot = i;
    }
  }
  if (slot == kNoBook) {
    std::snprintf(d, dn, "expected at most %zu targets active within %g s, got another: target %" PRIu32,
                  kMaxTargetsPerSender, limits.resync_after_s, o.target_id);
    return reject(r, RejectReason::kTooManyTargets);
  }
  TargetBook& book = state.books[slot];
  if (known) {
    const bool restart = (o.flags & kFlagRestart) != 0;
    const bool seq_back = o.seq <= book.last_seq;
    const bool time_back = o.capture_time_ns < book.last_capture_ns;
    if ((seq_back || time_back) && !(restart || silent(book))) {
      if (seq_back) {
        std::snprintf(d, dn, "expected seq > %" PRIu64 " (target %" PRIu32 "), got %" PRIu64, book.last_seq,
                      o.target_id, o.seq);
        return reject(r, RejectReason::kSequenceNotIncreasing);
      }
      std::snprintf(d, dn, "expected capture time >= the previous one (target %" PRIu32 "), got %.6f s earlier",
                    o.target_id, seconds_between(book.last_capture_ns, o.capture_time_ns));
      return reject(r, RejectReason::kCaptureTimeBackwards);
    }
    r.resynced = seq_back || time_back;
  }
  book.used = true;
  book.target_id = o.target_id;
  book.last_seq = o.seq;
  book.last_capture_ns = o.capture_time_ns;
  book.last_accept_ns = now_ns;
  return r;
}

void WireCounters::count(const ParseResult& r) {
  if (r.accepted()) {
    ++accepted;
    if (r.resynced) ++resyncs;
    return;
  }
  const auto i = static_cast<size_t>(r.reason);
  if (i < rejected.size()) ++rejected[i];
}

uint64_t WireCounters::rejected_total() const {
  uint64_t n = 0;
  for (size_t i = 1; i < rejected.size(); ++i) n += rejected[i];
  return n;
}

}  // namespace gaze::vision
