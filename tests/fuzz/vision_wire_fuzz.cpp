// libFuzzer harness of the vision UDP parser, parse_observation (wire format
// v1, docs/WIRE_FORMATS.md). Each input is read as one datagram (with a fresh
// WireState and with one kept across inputs) and as a stream of datagrams
// (fuzz_inputs.hpp). After every parse the invariants of docs/FUZZING.md are
// checked against an independent reading of the bytes; a violation prints what
// and aborts, so that libFuzzer keeps the input as a crash artifact.
// Built with -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
// (tests/fuzz/CMakeLists.txt).
#include "fuzz_inputs.hpp"
#include "wire.hpp"

#include <bit>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

namespace {

namespace gv = gaze::vision;
using gv::fuzz::kFuzzNowNs;
using gv::fuzz::kMsNs;

static_assert(std::endian::native == std::endian::little, "the reference reading below uses memcpy on a little-endian host");

[[noreturn]] void violated(const char* check, const char* where, const gv::ParseResult& r, size_t len, int64_t now_ns,
                           const gv::WireState& before) {
  std::fprintf(stderr,
               "INVARIANT VIOLATED (%s): %s\n  len %zu, now %" PRId64 ", reason '%s', detail '%.96s', resynced %d\n"
               "  state before: have_last %d, last_seq %" PRIu64 ", last_capture %" PRId64 ", last_accept %" PRId64 "\n",
               where, check, len, now_ns, gv::to_string(r.reason), r.detail, r.resynced ? 1 : 0, before.have_last ? 1 : 0,
               before.last_seq, before.last_capture_ns, before.last_accept_ns);
  std::abort();
}

#define FUZZ_CHECK(cond)                                        \
  do {                                                          \
    if (!(cond)) violated(#cond, where, r, len, now_ns, before); \
  } while (0)

bool same_state(const gv::WireState& a, const gv::WireState& b) {
  return a.have_last == b.have_last && a.last_seq == b.last_seq && a.last_capture_ns == b.last_capture_ns &&
         a.last_accept_ns == b.last_accept_ns;
}

// The outcome of one documented check, read independently of wire.cpp:
// integers exact (__int128), norms in long double. kUnsure: within rounding of
// the limit, where the parser's double arithmetic may decide either way.
enum class Check { kPass, kFail, kUnsure };

Check compare_le(long double value, long double limit, long double tol) {
  if (value <= limit - tol) return Check::kPass;
  if (value > limit + tol) return Check::kFail;
  return Check::kUnsure;
}

struct Reference {
  bool sure = true;                       // false: a check was within rounding of its limit
  gv::RejectReason reason = gv::RejectReason::kNone;
  bool resync = false;
};

// The validation table of docs/WIRE_FORMATS.md, in its order.
Reference reference(const uint8_t* d, size_t len, const gv::WireLimits& lim, const gv::WireState& st, int64_t now_ns) {
  Reference ref;
  auto fail = [&](gv::RejectReason why) {
    ref.reason = why;
    return ref;
  };
  if (len != gv::kDatagramSize) return fail(gv::RejectReason::kWrongSize);
  if (std::memcmp(d, "GZOB", 4) != 0) return fail(gv::RejectReason::kBadMagic);
  if (d[4] != 1) return fail(gv::RejectReason::kBadVersion);
  if ((d[5] & 0xfe) != 0) return fail(gv::RejectReason::kUnknownFlags);
  if (d[6] != 0 || d[7] != 0) return fail(gv::RejectReason::kBadFrame);
  uint64_t seq = 0;
  int64_t capture = 0;
  double p[3];
  std::memcpy(&seq, d + 8, 8);
  std::memcpy(&capture, d + 16, 8);
  std::memcpy(p, d + 24, 24);
  for (double v : p) {
    if (std::isnan(v) || std::isinf(v)) return fail(gv::RejectReason::kNotFinite);
  }
  const long double norm = std::sqrt(static_cast<long double>(p[0]) * p[0] + static_cast<long double>(p[1]) * p[1] +
                                     static_cast<long double>(p[2]) * p[2]);
  // The parser's double sum and sqrt are within a few ulps (~3e-16 relative) of this.
  switch (compare_le(norm, lim.max_range_m, 1e-15L * lim.max_range_m)) {
    case Check::kPass: break;
    case Check::kFail: return fail(gv::RejectReason::kOutOfRange);
    case Check::kUnsure: ref.sure = false; return ref;
  }
  if (!(p[0] > 0.0)) return fail(gv::RejectReason::kBehindHead);
  // Near the limit capture and now are both ~1.7e18 ns, where an int64 as a
  // double is off by <= 128 ns: 1 us is ample.
  const auto skew_ns = static_cast<__int128>(capture) - now_ns;
  const long double abs_skew = static_cast<long double>(skew_ns < 0 ? -skew_ns : skew_ns);
  switch (compare_le(abs_skew, static_cast<long double>(lim.max_clock_skew_s) * 1e9L, 1000.0L)) {
    case Check::kPass: break;
    case Check::kFail: return fail(gv::RejectReason::kClockSkew);
    case Check::kUnsure: ref.sure = false; return ref;
  }
  if (st.have_last) {
    const bool seq_back = seq <= st.last_seq;
    const bool time_back = capture < st.last_capture_ns;
    if (seq_back || time_back) {
      const bool restart = (d[5] & 1) != 0;
      bool silence = false;
      if (!restart) {
        const auto quiet_ns = static_cast<long double>(static_cast<__int128>(now_ns) - st.last_accept_ns);
        switch (compare_le(quiet_ns, static_cast<long double>(lim.resync_after_s) * 1e9L, 1000.0L)) {
          case Check::kPass: break;  // not silent long enough
          case Check::kFail: silence = true; break;
          case Check::kUnsure: ref.sure = false; return ref;
        }
      }
      if (!restart && !silence) {
        return fail(seq_back ? gv::RejectReason::kSequenceNotIncreasing : gv::RejectReason::kCaptureTimeBackwards);
      }
      ref.resync = true;
    }
  }
  return ref;
}

// Totals over the whole run: every parse is counted exactly once.
gv::WireCounters g_counters;
uint64_t g_parses = 0;

// Parses one datagram of exactly `len` bytes at now_ns with `state` and checks
// every invariant. `where` names the reading for the report.
void parse_and_check(const char* where, const uint8_t* data, size_t len, const gv::WireLimits& limits,
                     gv::WireState& state, int64_t now_ns) {
  const gv::WireState before = state;
  const gv::ParseResult r = gv::parse_observation(data, len, limits, state, now_ns);

  // Pure: the same arguments give the same answer.
  {
    gv::WireState again = before;
    const gv::ParseResult r2 = gv::parse_observation(data, len, limits, again, now_ns);
    FUZZ_CHECK(r2.reason == r.reason && r2.resynced == r.resynced && same_state(again, state));
    FUZZ_CHECK(std::memcmp(r2.detail, r.detail, sizeof r.detail) == 0);
  }

  const auto reason_index = static_cast<size_t>(r.reason);
  FUZZ_CHECK(reason_index < gv::kRejectReasonCount);
  FUZZ_CHECK(std::memchr(r.detail, '\0', sizeof r.detail) != nullptr);
  FUZZ_CHECK(std::strcmp(gv::to_string(r.reason), "unknown") != 0);
  FUZZ_CHECK(std::strcmp(gv::short_name(r.reason), "unknown") != 0);

  if (!r.accepted()) {
    // A refusal says why ("expected N, got M") and changes nothing.
    FUZZ_CHECK(same_state(state, before));
    FUZZ_CHECK(!r.resynced);
    FUZZ_CHECK(std::strstr(r.detail, "expected") != nullptr && std::strstr(r.detail, "got") != nullptr);
  } else {
    FUZZ_CHECK(r.detail[0] == '\0');
    FUZZ_CHECK(len == gv::kDatagramSize);
    // Only what v1 defines was accepted: the datagram is exactly the encoding of what was read.
    const auto bytes = gv::encode_observation(r.obs);
    FUZZ_CHECK(std::memcmp(bytes.data(), data, gv::kDatagramSize) == 0);
    FUZZ_CHECK((r.obs.flags & ~gv::kFlagsKnown) == 0 && r.obs.frame_id == gv::kFrameHeadBase);
    // Finite, within range, in front of the head, near now.
    long double n2 = 0.0L;
    for (double v : r.obs.position_m) {
      FUZZ_CHECK(std::isfinite(v));
      n2 += static_cast<long double>(v) * v;
    }
    FUZZ_CHECK(std::sqrt(n2) <= static_cast<long double>(limits.max_range_m) * (1.0L + 1e-15L));
    FUZZ_CHECK(r.obs.position_m[0] > 0.0);
    const __int128 skew_ns = static_cast<__int128>(r.obs.capture_time_ns) - now_ns;
    FUZZ_CHECK(static_cast<long double>(skew_ns < 0 ? -skew_ns : skew_ns) <=
               static_cast<long double>(limits.max_clock_skew_s) * 1e9L + 1000.0L);
    // The state holds what was accepted.
    FUZZ_CHECK(state.have_last && state.last_seq == r.obs.seq && state.last_capture_ns == r.obs.capture_time_ns &&
               state.last_accept_ns == now_ns);
    if (!before.have_last) {
      FUZZ_CHECK(!r.resynced);
    } else if (!r.resynced) {
      // The state only moves forward, unless the sender restarted or was silent.
      FUZZ_CHECK(state.last_seq > before.last_seq);
      FUZZ_CHECK(state.last_capture_ns >= before.last_capture_ns);
    } else {
      FUZZ_CHECK(r.obs.seq <= before.last_seq || r.obs.capture_time_ns < before.last_capture_ns);
      const bool restart = (r.obs.flags & gv::kFlagRestart) != 0;
      const bool quiet_long = static_cast<__int128>(now_ns) - before.last_accept_ns >
                              static_cast<__int128>(limits.resync_after_s * 1e9) - 1000;
      FUZZ_CHECK(restart || quiet_long);
    }
  }

  // The reason is the first failing check of the documented table.
  const Reference ref = reference(data, len, limits, before, now_ns);
  if (ref.sure) {
    FUZZ_CHECK(r.reason == ref.reason);
    FUZZ_CHECK(!r.accepted() || r.resynced == ref.resync);
  }

  g_counters.count(r);
  ++g_parses;
  FUZZ_CHECK(g_counters.accepted + g_counters.rejected_total() == g_parses);
  FUZZ_CHECK(g_counters.resyncs <= g_counters.accepted);
}

// The WireState kept across inputs and its clock: 1 ms per input over
// [kFuzzNowNs - 1 s, kFuzzNowNs + 1 s), then a step back of 2 s.
gv::WireState g_persistent;
uint64_t g_inputs = 0;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const gv::WireLimits& defaults = gv::fuzz::kFuzzLimits[0];
  // Single: libFuzzer's buffer has exactly `size` bytes (an over-read is an ASan report).
  {
    gv::WireState fresh;
    parse_and_check("single, fresh state", size == 0 ? nullptr : data, size, defaults, fresh, kFuzzNowNs);
    const int64_t now = kFuzzNowNs - 1000 * kMsNs + static_cast<int64_t>(g_inputs++ % 2000) * kMsNs;
    parse_and_check("single, persistent state", data, size, defaults, g_persistent, now);
  }
  // Stream: each datagram copied into a heap block of its own exact length.
  if (size >= 1) {
    const gv::WireLimits& limits = gv::fuzz::kFuzzLimits[data[0] % gv::fuzz::kFuzzLimits.size()];
    gv::WireState state;
    int64_t now = kFuzzNowNs;
    size_t at = 1;
    while (at + 3 <= size) {
      size_t len = data[at];
      const auto dt_ms = static_cast<int16_t>(static_cast<uint16_t>(data[at + 1] | (data[at + 2] << 8)));
      at += 3;
      if (len > size - at) len = size - at;
      now += dt_ms * kMsNs;
      std::unique_ptr<uint8_t[]> copy(len > 0 ? new uint8_t[len] : nullptr);
      if (len > 0) std::memcpy(copy.get(), data + at, len);
      parse_and_check("stream", copy.get(), len, limits, state, now);
      at += len;
    }
  }
  return 0;
}
