// libFuzzer harness of the vision UDP parser, parse_observation (wire formats
// v1 and v2, docs/WIRE_FORMATS.md). Each input is read as one datagram (with a fresh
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
               "INVARIANT VIOLATED (%s): %s\n  len %zu, now %" PRId64 ", reason '%s', detail '%.96s', resynced %d, "
               "version %u, target %" PRIu32 "\n  state before (%zu books in use):\n",
               where, check, len, now_ns, gv::to_string(r.reason), r.detail, r.resynced ? 1 : 0, unsigned{r.obs.version},
               r.obs.target_id, before.used());
  for (size_t i = 0; i < before.books.size(); ++i) {
    const gv::TargetBook& b = before.books[i];
    if (!b.used) continue;
    std::fprintf(stderr, "    [%zu] target %" PRIu32 ", last_seq %" PRIu64 ", last_capture %" PRId64 ", last_accept %" PRId64 "\n",
                 i, b.target_id, b.last_seq, b.last_capture_ns, b.last_accept_ns);
  }
  std::abort();
}

#define FUZZ_CHECK(cond)                                        \
  do {                                                          \
    if (!(cond)) violated(#cond, where, r, len, now_ns, before); \
  } while (0)

bool same_book(const gv::TargetBook& a, const gv::TargetBook& b) {
  return a.used == b.used && a.target_id == b.target_id && a.last_seq == b.last_seq &&
         a.last_capture_ns == b.last_capture_ns && a.last_accept_ns == b.last_accept_ns;
}

bool same_state(const gv::WireState& a, const gv::WireState& b) {
  for (size_t i = 0; i < a.books.size(); ++i) {
    if (!same_book(a.books[i], b.books[i])) return false;
  }
  return true;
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

constexpr size_t kNoSlot = gv::kMaxTargetsPerSender;

struct Reference {
  bool sure = true;                       // false: a check was within rounding of its limit
  gv::RejectReason reason = gv::RejectReason::kNone;
  bool resync = false;
  size_t slot = kNoSlot;                  // the book an acceptance writes
};

// Silent for over resync_after_s at now_ns? Exact, kUnsure within 1 us
// (the parser's int64 -> double differences are off by <= 256 ns near 1.7e18).
Check silent(const gv::TargetBook& b, const gv::WireLimits& lim, int64_t now_ns) {
  const auto quiet_ns = static_cast<long double>(static_cast<__int128>(now_ns) - b.last_accept_ns);
  switch (compare_le(quiet_ns, static_cast<long double>(lim.resync_after_s) * 1e9L, 1000.0L)) {
    case Check::kPass: return Check::kPass;  // not silent long enough
    case Check::kFail: return Check::kFail;  // silent
    case Check::kUnsure: return Check::kUnsure;
  }
  return Check::kUnsure;
}

// The validation table of docs/WIRE_FORMATS.md, in its order.
Reference reference(const uint8_t* d, size_t len, const gv::WireLimits& lim, const gv::WireState& st, int64_t now_ns) {
  Reference ref;
  auto fail = [&](gv::RejectReason why) {
    ref.reason = why;
    return ref;
  };
  if (len != 48 && len != 52) return fail(gv::RejectReason::kWrongSize);
  if (std::memcmp(d, "GZOB", 4) != 0) return fail(gv::RejectReason::kBadMagic);
  if (d[4] != 1 && d[4] != 2) return fail(gv::RejectReason::kBadVersion);
  if (len != (d[4] == 1 ? 48u : 52u)) return fail(gv::RejectReason::kWrongSize);
  if ((d[5] & 0xfe) != 0) return fail(gv::RejectReason::kUnknownFlags);
  if (d[6] != 0 || d[7] != 0) return fail(gv::RejectReason::kBadFrame);
  uint64_t seq = 0;
  int64_t capture = 0;
  double p[3];
  uint32_t target = 0;
  std::memcpy(&seq, d + 8, 8);
  std::memcpy(&capture, d + 16, 8);
  std::memcpy(p, d + 24, 24);
  if (d[4] == 2) std::memcpy(&target, d + 48, 4);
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
  // The target's book: its own, else the first free one, else the longest
  // silent (the first of equals) if silent over resync_after_s.
  for (size_t i = 0; i < st.books.size(); ++i) {
    if (st.books[i].used && st.books[i].target_id == target) ref.slot = i;
  }
  if (ref.slot == kNoSlot) {
    for (size_t i = 0; i < st.books.size() && ref.slot == kNoSlot; ++i) {
      if (!st.books[i].used) ref.slot = i;
    }
    if (ref.slot == kNoSlot) {
      for (size_t i = 0; i < st.books.size(); ++i) {
        switch (silent(st.books[i], lim, now_ns)) {
          case Check::kPass: break;
          case Check::kUnsure: ref.sure = false; return ref;
          case Check::kFail:
            if (ref.slot == kNoSlot || st.books[i].last_accept_ns < st.books[ref.slot].last_accept_ns) ref.slot = i;
            break;
        }
      }
      if (ref.slot == kNoSlot) return fail(gv::RejectReason::kTooManyTargets);
    }
    return ref;  // a new book: no sequence or time to compare with
  }
  const gv::TargetBook& b = st.books[ref.slot];
  const bool seq_back = seq <= b.last_seq;
  const bool time_back = capture < b.last_capture_ns;
  if (seq_back || time_back) {
    const bool restart = (d[5] & 1) != 0;
    bool quiet = false;
    if (!restart) {
      switch (silent(b, lim, now_ns)) {
        case Check::kPass: break;
        case Check::kFail: quiet = true; break;
        case Check::kUnsure: ref.sure = false; return ref;
      }
    }
    if (!restart && !quiet) {
      return fail(seq_back ? gv::RejectReason::kSequenceNotIncreasing : gv::RejectReason::kCaptureTimeBackwards);
    }
    ref.resync = true;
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
  FUZZ_CHECK(state.used() >= before.used());  // a book is never given up, only given to another target

  if (!r.accepted()) {
    // A refusal says why ("expected N, got M") and changes nothing.
    FUZZ_CHECK(same_state(state, before));
    FUZZ_CHECK(!r.resynced);
    FUZZ_CHECK(std::strstr(r.detail, "expected") != nullptr && std::strstr(r.detail, "got") != nullptr);
    // The table is full only when every book is in use and none is this target's.
    if (r.reason == gv::RejectReason::kTooManyTargets) {
      FUZZ_CHECK(before.used() == gv::kMaxTargetsPerSender && before.find(r.obs.target_id) == nullptr);
    }
  } else {
    FUZZ_CHECK(r.detail[0] == '\0');
    FUZZ_CHECK(r.obs.version == gv::kWireVersion1 || r.obs.version == gv::kWireVersion2);
    FUZZ_CHECK(len == gv::datagram_size(r.obs.version));
    FUZZ_CHECK(r.obs.version == gv::kWireVersion2 || r.obs.target_id == 0);  // v1 is target 0
    // Only what the version defines was accepted: the datagram is exactly the encoding of what was read.
    const gv::Datagram bytes = gv::encode_observation(r.obs);
    FUZZ_CHECK(bytes.size() == len && std::memcmp(bytes.data(), data, len) == 0);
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
    // The target's book holds what was accepted; no other book changed.
    const gv::TargetBook* mine = state.find(r.obs.target_id);
    FUZZ_CHECK(mine != nullptr);
    const auto slot = static_cast<size_t>(mine - state.books.data());
    FUZZ_CHECK(mine->last_seq == r.obs.seq && mine->last_capture_ns == r.obs.capture_time_ns &&
               mine->last_accept_ns == now_ns);
    for (size_t i = 0; i < state.books.size(); ++i) {
      if (i != slot) FUZZ_CHECK(same_book(state.books[i], before.books[i]));
    }
    const gv::TargetBook* was = before.find(r.obs.target_id);
    if (was == nullptr) {
      // A new target: a free book, or (none free) one silent for over resync_after_s; never a resync.
      FUZZ_CHECK(!r.resynced);
      const gv::TargetBook& old = before.books[slot];
      FUZZ_CHECK(!old.used || (before.used() == gv::kMaxTargetsPerSender &&
                               static_cast<__int128>(now_ns) - old.last_accept_ns >
                                   static_cast<__int128>(limits.resync_after_s * 1e9) - 1000));
    } else if (!r.resynced) {
      // The target's book only moves forward, unless the sender restarted or the target was silent.
      FUZZ_CHECK(was == &before.books[slot]);
      FUZZ_CHECK(mine->last_seq > was->last_seq);
      FUZZ_CHECK(mine->last_capture_ns >= was->last_capture_ns);
    } else {
      FUZZ_CHECK(was == &before.books[slot]);
      FUZZ_CHECK(r.obs.seq <= was->last_seq || r.obs.capture_time_ns < was->last_capture_ns);
      const bool restart = (r.obs.flags & gv::kFlagRestart) != 0;
      const bool quiet_long = static_cast<__int128>(now_ns) - was->last_accept_ns >
                              static_cast<__int128>(limits.resync_after_s * 1e9) - 1000;
      FUZZ_CHECK(restart || quiet_long);
    }
  }

  // The reason is the first failing check of the documented table, and an
  // acceptance writes the documented book.
  const Reference ref = reference(data, len, limits, before, now_ns);
  if (ref.sure) {
    FUZZ_CHECK(r.reason == ref.reason);
    FUZZ_CHECK(!r.accepted() || r.resynced == ref.resync);
    FUZZ_CHECK(!r.accepted() || state.find(r.obs.target_id) == &state.books[ref.slot]);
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
