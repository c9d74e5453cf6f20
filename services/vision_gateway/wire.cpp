#include "wire.hpp"

#include <bit>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace gaze::vision {
namespace {

// Byte offsets of the v1 layout (docs/WIRE_FORMATS.md).
constexpr size_t kOffMagic = 0, kOffVersion = 4, kOffFlags = 5, kOffFrame = 6, kOffSeq = 8, kOffCapture = 16,
                 kOffX = 24;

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
    case RejectReason::kSequenceNotIncreasing: return "seq";
    case RejectReason::kCaptureTimeBackwards: return "time";
  }
  return "unknown";
}

std::array<uint8_t, kDatagramSize> encode_observation(const WireObservation& obs) {
  std::array<uint8_t, kDatagramSize> b{};
  put_u32(&b[kOffMagic], kWireMagic);
  b[kOffVersion] = kWireVersion;
  b[kOffFlags] = obs.flags;
  put_u16(&b[kOffFrame], obs.frame_id);
  put_u64(&b[kOffSeq], obs.seq);
  put_u64(&b[kOffCapture], static_cast<uint64_t>(obs.capture_time_ns));
  for (size_t i = 0; i < 3; ++i) put_u64(&b[kOffX + 8 * i], std::bit_cast<uint64_t>(obs.position_m[i]));
  return b;
}

ParseResult parse_observation(const uint8_t* data, size_t len, const WireLimits& limits, WireState& state,
                              int64_t now_ns) {
  ParseResult r;
  char* d = r.detail;
  const size_t dn = sizeof r.detail;
  if (len != kDatagramSize || data == nullptr) {
    std::snprintf(d, dn, "expected %zu bytes, got %zu", kDatagramSize, data ? len : size_t{0});
    return reject(r, RejectReason::kWrongSize);
  }
  const uint32_t magic = get_u32(data + kOffMagic);
  if (magic != kWireMagic) {
    std::snprintf(d, dn, "expected 0x%08" PRIx32 " (\"GZOB\"), got 0x%08" PRIx32, kWireMagic, magic);
    return reject(r, RejectReason::kBadMagic);
  }
  if (data[kOffVersion] != kWireVersion) {
    std::snprintf(d, dn, "expected version %u, got %u", unsigned{kWireVersion}, unsigned{data[kOffVersion]});
    return reject(r, RejectReason::kBadVersion);
  }
  WireObservation& o = r.obs;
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
  double norm2 = 0.0;
  for (size_t i = 0; i < 3; ++i) {
    o.position_m[i] = std::bit_cast<double>(get_u64(data + kOffX + 8 * i));
    if (!std::isfinite(o.position_m[i])) {
      std::snprintf(d, dn, "expected a finite %c, got %g", "xyz"[i], o.position_m[i]);
      return reject(r, RejectReason::kNotFinite);
    }
    norm2 += o.position_m[i] * o.position_m[i];
  }
  const double norm = std::sqrt(norm2);
  if (norm > limits.max_range_m) {
    std::snprintf(d, dn, "expected |p| <= %g m, got %g m", limits.max_range_m, norm);
    return reject(r, RejectReason::kOutOfRange);
  }
  if (o.position_m[0] <= 0.0) {
    std::snprintf(d, dn, "expected x > 0 m (in front of the head), got %g m", o.position_m[0]);
    return reject(r, RejectReason::kBehindHead);
  }
  const double skew_s = seconds_between(o.capture_time_ns, now_ns);
  if (!(std::abs(skew_s) <= limits.max_clock_skew_s)) {
    std::snprintf(d, dn, "expected capture time within %g s of now, got %+.3f s (clocks synchronised?)",
                  limits.max_clock_skew_s, skew_s);
    return reject(r, RejectReason::kClockSkew);
  }
  if (state.have_last) {
    const bool restart = (o.flags & kFlagRestart) != 0;
    const bool silence = seconds_between(now_ns, state.last_accept_ns) > limits.resync_after_s;
    const bool seq_back = o.seq <= state.last_seq;
    const bool time_back = o.capture_time_ns < state.last_capture_ns;
    if ((seq_back || time_back) && !(restart || silence)) {
      if (seq_back) {
        std::snprintf(d, dn, "expected seq > %" PRIu64 ", got %" PRIu64, state.last_seq, o.seq);
        return reject(r, RejectReason::kSequenceNotIncreasing);
      }
      std::snprintf(d, dn, "expected capture time >= the previous one, got %.6f s earlier",
                    seconds_between(state.last_capture_ns, o.capture_time_ns));
      return reject(r, RejectReason::kCaptureTimeBackwards);
    }
    r.resynced = seq_back || time_back;
  }
  state.have_last = true;
  state.last_seq = o.seq;
  state.last_capture_ns = o.capture_time_ns;
  state.last_accept_ns = now_ns;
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
