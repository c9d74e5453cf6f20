// The UDP observation datagram (wire formats v1 and v2) and the replay log of
// vision_gateway: encode/parse round trips, the documented byte layouts, every
// rejection reason on its own, v1 as target 0, the per-target sequence books
// (independent targets, the table of 8, its full and reclaim rules), the
// resync rule, no allocation, and property tests over random bytes,
// truncations and bit flips (never a crash, never a false accept).
#include "replay_log.hpp"
#include "wire.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace gv = gaze::vision;

// Every plain global operator new is counted while g_counting is on (the
// parser must never allocate); gtest allocates freely outside.
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_news{0};
void* counted_new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
}  // namespace
void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

constexpr int64_t kNow = 1700000000000000000LL;  // receiver's realtime "now" [ns]
constexpr int64_t kMs = 1000000LL;

gv::WireObservation valid(uint64_t seq, int64_t capture_ns = kNow - 40 * kMs) {
  gv::WireObservation o;
  o.seq = seq;
  o.capture_time_ns = capture_ns;
  o.position_m = {1.1, -0.25, 0.15};
  return o;
}

gv::WireObservation valid_v1(uint64_t seq, int64_t capture_ns = kNow - 40 * kMs) {
  gv::WireObservation o = valid(seq, capture_ns);
  o.version = gv::kWireVersion1;
  return o;
}

gv::WireObservation of_target(uint32_t id, uint64_t seq, int64_t capture_ns = kNow - 40 * kMs) {
  gv::WireObservation o = valid(seq, capture_ns);
  o.target_id = id;
  return o;
}

class WireParse : public ::testing::Test {
 protected:
  gv::ParseResult parse(const gv::WireObservation& o, int64_t now = kNow) {
    const gv::Datagram b = gv::encode_observation(o);
    return gv::parse_observation(b.data(), b.size(), limits_, state_, now);
  }
  gv::ParseResult parse_bytes(const std::vector<uint8_t>& b, int64_t now = kNow) {
    return gv::parse_observation(b.data(), b.size(), limits_, state_, now);
  }
  // Rejected, for `why`, with a "expected ..., got ..." detail, and the state untouched.
  void expect_rejected(const gv::ParseResult& r, gv::RejectReason why) {
    EXPECT_EQ(r.reason, why) << gv::to_string(r.reason) << ": " << r.detail;
    EXPECT_FALSE(r.accepted());
    EXPECT_NE(std::string(r.detail).find("expected"), std::string::npos) << r.detail;
    EXPECT_NE(std::string(r.detail).find("got"), std::string::npos) << r.detail;
  }
  const gv::TargetBook& book(uint32_t id) {
    const gv::TargetBook* b = state_.find(id);
    if (b == nullptr) {
      ADD_FAILURE() << "no book for target " << id;
      static const gv::TargetBook none;
      return none;
    }
    return *b;
  }
  gv::WireLimits limits_;
  gv::WireState state_;
};

std::vector<uint8_t> bytes_of(const gv::WireObservation& o) {
  const gv::Datagram b = gv::encode_observation(o);
  return {b.begin(), b.end()};
}

bool same_state(const gv::WireState& a, const gv::WireState& b) {
  for (size_t i = 0; i < gv::kMaxTargetsPerSender; ++i) {
    const gv::TargetBook &x = a.books[i], &y = b.books[i];
    if (x.used != y.used || x.target_id != y.target_id || x.last_seq != y.last_seq ||
        x.last_capture_ns != y.last_capture_ns || x.last_accept_ns != y.last_accept_ns) {
      return false;
    }
  }
  return true;
}

}  // namespace

TEST_F(WireParse, RoundTripKeepsEveryField) {
  gv::WireObservation o = valid(123456789012345ULL);
  o.flags = gv::kFlagRestart;
  o.target_id = 4000000000u;
  o.position_m = {0.123456789, -1.5e-3, 2.25};
  const gv::Datagram b = gv::encode_observation(o);
  EXPECT_EQ(b.size(), gv::kDatagramSizeV2);
  const gv::ParseResult r = parse(o);
  ASSERT_TRUE(r.accepted()) << r.detail;
  EXPECT_EQ(r.obs.version, gv::kWireVersion2);
  EXPECT_EQ(r.obs.flags, o.flags);
  EXPECT_EQ(r.obs.frame_id, gv::kFrameHeadBase);
  EXPECT_EQ(r.obs.target_id, 4000000000u);
  EXPECT_EQ(r.obs.seq, o.seq);
  EXPECT_EQ(r.obs.capture_time_ns, o.capture_time_ns);
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(r.obs.position_m[i], o.position_m[i]);  // bit exact
  EXPECT_STREQ(r.detail, "");
  EXPECT_EQ(state_.used(), 1u);
  EXPECT_EQ(state_.find(0), nullptr);
  EXPECT_EQ(book(4000000000u).last_seq, o.seq);
  EXPECT_EQ(book(4000000000u).last_capture_ns, o.capture_time_ns);
  EXPECT_EQ(book(4000000000u).last_accept_ns, kNow);
}

TEST_F(WireParse, V1RoundTripIsTargetZero) {
  gv::WireObservation o = valid_v1(77);
  const gv::Datagram b = gv::encode_observation(o);
  EXPECT_EQ(b.size(), gv::kDatagramSizeV1);
  const gv::ParseResult r = parse(o);
  ASSERT_TRUE(r.accepted()) << r.detail;
  EXPECT_EQ(r.obs.version, gv::kWireVersion1);
  EXPECT_EQ(r.obs.target_id, 0u);
  EXPECT_EQ(r.obs.seq, 77u);
  EXPECT_EQ(book(0).last_seq, 77u);
  // v1 cannot carry a target id: the encoder leaves it out, the parser reads target 0.
  o.target_id = 9;
  o.seq = 78;
  EXPECT_EQ(gv::encode_observation(o).size(), gv::kDatagramSizeV1);
  EXPECT_EQ(parse(o).obs.target_id, 0u);
  EXPECT_EQ(state_.find(9), nullptr);
}

TEST_F(WireParse, V1AndV2TargetZeroShareOneBook) {
  ASSERT_TRUE(parse(valid_v1(5)).accepted());
  expect_rejected(parse(of_target(0, 5)), gv::RejectReason::kSequenceNotIncreasing);  // v2 target 0 = v1's target
  ASSERT_TRUE(parse(of_target(0, 6)).accepted());
  expect_rejected(parse(valid_v1(6)), gv::RejectReason::kSequenceNotIncreasing);
  EXPECT_TRUE(parse(valid_v1(7)).accepted());
  EXPECT_EQ(state_.used(), 1u);
}

TEST_F(WireParse, LayoutIsTheDocumentedOne) {
  // The v1 example of docs/WIRE_FORMATS.md, byte for byte.
  gv::WireObservation o;
  o.version = gv::kWireVersion1;
  o.flags = gv::kFlagRestart;
  o.seq = 42;
  o.capture_time_ns = 1700000000123456789LL;
  o.position_m = {1.1, -0.25, 0.15};
  const gv::Datagram b = gv::encode_observation(o);
  static const uint8_t expected[gv::kDatagramSizeV1] = {
      0x47, 0x5a, 0x4f, 0x42, 0x01, 0x01, 0x00, 0x00,  // "GZOB", version 1, flags RESTART, frame 0
      0x2a, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // seq 42
      0x15, 0xcd, 0x85, 0x3d, 0xfe, 0x9c, 0x97, 0x17,  // capture_time_ns 1700000000123456789
      0x9a, 0x99, 0x99, 0x99, 0x99, 0x99, 0xf1, 0x3f,  // x 1.1
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf,  // y -0.25
      0x33, 0x33, 0x33, 0x33, 0x33, 0x33, 0xc3, 0x3f,  // z 0.15
  };
  ASSERT_EQ(b.size(), sizeof expected);
  for (size_t i = 0; i < b.size(); ++i) EXPECT_EQ(b[i], expected[i]) << "byte " << i;
}

TEST_F(WireParse, V2LayoutIsTheDocumentedOne) {
  // The v2 example of docs/WIRE_FORMATS.md: the v1 example as target 258, byte for byte.
  gv::WireObservation o;
  o.version = gv::kWireVersion2;
  o.flags = gv::kFlagRestart;
  o.target_id = 258;
  o.seq = 42;
  o.capture_time_ns = 1700000000123456789LL;
  o.position_m = {1.1, -0.25, 0.15};
  const gv::Datagram b = gv::encode_observation(o);
  static const uint8_t expected[gv::kDatagramSizeV2] = {
      0x47, 0x5a, 0x4f, 0x42, 0x02, 0x01, 0x00, 0x00,  // "GZOB", version 2, flags RESTART, frame 0
      0x2a, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // seq 42
      0x15, 0xcd, 0x85, 0x3d, 0xfe, 0x9c, 0x97, 0x17,  // capture_time_ns 1700000000123456789
      0x9a, 0x99, 0x99, 0x99, 0x99, 0x99, 0xf1, 0x3f,  // x 1.1
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf,  // y -0.25
      0x33, 0x33, 0x33, 0x33, 0x33, 0x33, 0xc3, 0x3f,  // z 0.15
      0x02, 0x01, 0x00, 0x00,                          // target_id 258
  };
  ASSERT_EQ(b.size(), sizeof expected);
  for (size_t i = 0; i < b.size(); ++i) EXPECT_EQ(b[i], expected[i]) << "byte " << i;
  // The first 48 bytes are v1's but for the version byte.
  o.version = gv::kWireVersion1;
  const gv::Datagram v1 = gv::encode_observation(o);
  for (size_t i = 0; i < v1.size(); ++i) {
    if (i != 4) {
      EXPECT_EQ(v1[i], b[i]) << "byte " << i;
    }
  }
}

TEST_F(WireParse, SequenceMayJumpForward) {
  ASSERT_TRUE(parse(valid(1)).accepted());
  const gv::ParseResult r = parse(valid(10, kNow - 30 * kMs));
  EXPECT_TRUE(r.accepted()) << r.detail;
  EXPECT_FALSE(r.resynced);
}

TEST_F(WireParse, EqualCaptureTimeIsNotOlder) {
  ASSERT_TRUE(parse(valid(1)).accepted());
  EXPECT_TRUE(parse(valid(2)).accepted());
}

TEST_F(WireParse, RejectsSizesOfNeitherVersion) {
  for (size_t n : {0, 1, 8, 47, 49, 50, 51, 53, 56, 96, 104}) {
    const gv::ParseResult r = parse_bytes(std::vector<uint8_t>(n, 0));
    expect_rejected(r, gv::RejectReason::kWrongSize);
    EXPECT_EQ(std::string(r.detail), "expected 48 (v1) or 52 (v2) bytes, got " + std::to_string(n));
  }
}

TEST_F(WireParse, RejectsTooLong) {
  for (const gv::WireObservation& o : {valid_v1(1), valid(1)}) {
    std::vector<uint8_t> b = bytes_of(o);
    b.push_back(0);
    expect_rejected(parse_bytes(b), gv::RejectReason::kWrongSize);
  }
}

TEST_F(WireParse, RejectsEmpty) {
  expect_rejected(gv::parse_observation(nullptr, 0, limits_, state_, kNow), gv::RejectReason::kWrongSize);
}

TEST_F(WireParse, RejectsASizeThatIsNotItsVersions) {
  // 48 bytes that say version 2, 52 bytes that say version 1: the size of the other version.
  std::vector<uint8_t> b = bytes_of(valid_v1(1));
  b[4] = gv::kWireVersion2;
  gv::ParseResult r = parse_bytes(b);
  expect_rejected(r, gv::RejectReason::kWrongSize);
  EXPECT_STREQ(r.detail, "expected 52 bytes for version 2, got 48");
  b = bytes_of(valid(1));
  b[4] = gv::kWireVersion1;
  r = parse_bytes(b);
  expect_rejected(r, gv::RejectReason::kWrongSize);
  EXPECT_STREQ(r.detail, "expected 48 bytes for version 1, got 52");
  EXPECT_EQ(state_.used(), 0u);
}

TEST_F(WireParse, RejectsBadMagic) {
  for (const gv::WireObservation& o : {valid_v1(1), valid(1)}) {
    std::vector<uint8_t> b = bytes_of(o);
    b[3] = 'X';
    expect_rejected(parse_bytes(b), gv::RejectReason::kBadMagic);
  }
}

TEST_F(WireParse, RejectsOtherVersions) {
  for (int v : {0, 3, 17, 255}) {
    for (const gv::WireObservation& o : {valid_v1(1), valid(1)}) {  // of either size
      std::vector<uint8_t> b = bytes_of(o);
      b[4] = static_cast<uint8_t>(v);
      const gv::ParseResult r = parse_bytes(b);
      expect_rejected(r, gv::RejectReason::kBadVersion);
      EXPECT_EQ(std::string(r.detail), "expected version 1 or 2, got " + std::to_string(v));
    }
  }
}

TEST_F(WireParse, RejectsUnknownFlags) {
  for (int f : {0x02, 0x80, 0xff}) {
    for (gv::WireObservation o : {valid_v1(1), valid(1)}) {
      o.flags = static_cast<uint8_t>(f);
      expect_rejected(parse(o), gv::RejectReason::kUnknownFlags);
    }
  }
}

TEST_F(WireParse, RejectsOtherFrames) {
  for (gv::WireObservation o : {valid_v1(1), valid(1)}) {
    o.frame_id = 1;
    expect_rejected(parse(o), gv::RejectReason::kBadFrame);
  }
}

TEST_F(WireParse, RejectsNonFinitePositions) {
  for (size_t axis = 0; axis < 3; ++axis) {
    for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                       -std::numeric_limits<double>::infinity()}) {
      gv::WireObservation o = valid(1);
      o.position_m[axis] = bad;
      expect_rejected(parse(o), gv::RejectReason::kNotFinite);
    }
  }
}

TEST_F(WireParse, RejectsFarPositions) {
  gv::WireObservation o = valid(1);
  o.position_m = {4.0, 3.0, 0.1};  // |p| = 5.001 > 5
  expect_rejected(parse(o), gv::RejectReason::kOutOfRange);
  o.position_m = {4.0, 3.0, 0.0};  // |p| = 5: on the limit, accepted
  EXPECT_TRUE(parse(o).accepted());
}

TEST_F(WireParse, RejectsPositionsBehindTheHead) {
  for (double x : {0.0, -0.5}) {
    gv::WireObservation o = valid(1);
    o.position_m[0] = x;
    expect_rejected(parse(o), gv::RejectReason::kBehindHead);
  }
}

TEST_F(WireParse, RejectsCaptureTimesFarFromNow) {
  expect_rejected(parse(valid(1, kNow + 600 * kMs)), gv::RejectReason::kClockSkew);  // future
  expect_rejected(parse(valid(1, kNow - 600 * kMs)), gv::RejectReason::kClockSkew);  // past
  expect_rejected(parse(valid(1, std::numeric_limits<int64_t>::min())), gv::RejectReason::kClockSkew);
  expect_rejected(parse(valid(1, std::numeric_limits<int64_t>::max())), gv::RejectReason::kClockSkew);
  EXPECT_TRUE(parse(valid(1, kNow + 400 * kMs)).accepted());
}

TEST_F(WireParse, RejectsRepeatedSequence) {
  ASSERT_TRUE(parse(valid(5)).accepted());
  expect_rejected(parse(valid(5, kNow - 20 * kMs)), gv::RejectReason::kSequenceNotIncreasing);
}

TEST_F(WireParse, RejectsSequenceGoingBack) {
  ASSERT_TRUE(parse(valid(5)).accepted());
  const gv::ParseResult r = parse(valid(4, kNow - 20 * kMs));
  expect_rejected(r, gv::RejectReason::kSequenceNotIncreasing);
  EXPECT_STREQ(r.detail, "expected seq > 5 (target 0), got 4");
  EXPECT_EQ(book(0).last_seq, 5u);  // a rejection leaves the state alone
  EXPECT_TRUE(parse(valid(6, kNow - 20 * kMs)).accepted());
}

TEST_F(WireParse, RejectsCaptureTimeGoingBack) {
  ASSERT_TRUE(parse(valid(5, kNow - 40 * kMs)).accepted());
  expect_rejected(parse(valid(6, kNow - 41 * kMs)), gv::RejectReason::kCaptureTimeBackwards);
  EXPECT_EQ(book(0).last_capture_ns, kNow - 40 * kMs);
}

TEST_F(WireParse, RestartFlagResynchronises) {
  ASSERT_TRUE(parse(valid(500)).accepted());
  gv::WireObservation o = valid(1, kNow - 45 * kMs);  // seq and time both back
  o.flags = gv::kFlagRestart;
  const gv::ParseResult r = parse(o);
  EXPECT_TRUE(r.accepted()) << r.detail;
  EXPECT_TRUE(r.resynced);
  EXPECT_EQ(book(0).last_seq, 1u);
  EXPECT_TRUE(parse(valid(2)).accepted());
}

TEST_F(WireParse, RestartFlagDoesNotBypassTheClockCheck) {
  ASSERT_TRUE(parse(valid(500)).accepted());
  gv::WireObservation o = valid(1, kNow - 2000 * kMs);
  o.flags = gv::kFlagRestart;
  expect_rejected(parse(o), gv::RejectReason::kClockSkew);
}

TEST_F(WireParse, SilenceResynchronises) {
  ASSERT_TRUE(parse(valid(500)).accepted());
  const int64_t soon = kNow + 900 * kMs, later = kNow + 1100 * kMs;
  expect_rejected(parse(valid(1, soon - 40 * kMs), soon), gv::RejectReason::kSequenceNotIncreasing);
  const gv::ParseResult r = parse(valid(1, later - 40 * kMs), later);
  EXPECT_TRUE(r.accepted()) << r.detail;
  EXPECT_TRUE(r.resynced);
}

// ---- Several targets: one sequence book per target id ----

TEST_F(WireParse, TargetOneGoingBackDoesNotAffectTargetZero) {
  ASSERT_TRUE(parse(of_target(0, 100, kNow - 40 * kMs)).accepted());
  // Target 1 starts lower in seq and earlier in time than target 0: its own book.
  gv::ParseResult r = parse(of_target(1, 3, kNow - 300 * kMs));
  ASSERT_TRUE(r.accepted()) << r.detail;
  EXPECT_FALSE(r.resynced);
  ASSERT_TRUE(parse(of_target(1, 4, kNow - 250 * kMs)).accepted());
  // Target 1 goes back in seq, then in time: refused for target 1 ...
  r = parse(of_target(1, 4, kNow - 200 * kMs));
  expect_rejected(r, gv::RejectReason::kSequenceNotIncreasing);
  EXPECT_STREQ(r.detail, "expected seq > 4 (target 1), got 4");
  expect_rejected(parse(of_target(1, 5, kNow - 260 * kMs)), gv::RejectReason::kCaptureTimeBackwards);
  // ... and target 0's book is as it was: its next datagram is judged against seq 100 only.
  EXPECT_EQ(book(0).last_seq, 100u);
  EXPECT_EQ(book(0).last_capture_ns, kNow - 40 * kMs);
  r = parse(of_target(0, 101, kNow - 40 * kMs));
  EXPECT_TRUE(r.accepted()) << r.detail;
  EXPECT_FALSE(r.resynced);
  EXPECT_EQ(book(1).last_seq, 4u);
  EXPECT_EQ(book(1).last_capture_ns, kNow - 250 * kMs);
}

TEST_F(WireParse, TargetZeroGoingBackDoesNotAffectTargetOne) {
  ASSERT_TRUE(parse(of_target(0, 10)).accepted());
  ASSERT_TRUE(parse(of_target(1, 10)).accepted());  // the same frame: same seq and capture time, both accepted
  expect_rejected(parse(of_target(0, 9)), gv::RejectReason::kSequenceNotIncreasing);
  expect_rejected(parse(valid_v1(10)), gv::RejectReason::kSequenceNotIncreasing);  // v1: target 0 too
  expect_rejected(parse(of_target(0, 11, kNow - 41 * kMs)), gv::RejectReason::kCaptureTimeBackwards);
  const gv::ParseResult r = parse(of_target(1, 11, kNow - 30 * kMs));
  EXPECT_TRUE(r.accepted()) << r.detail;
  EXPECT_FALSE(r.resynced);
  EXPECT_EQ(book(0).last_seq, 10u);
  EXPECT_EQ(book(1).last_seq, 11u);
}

TEST_F(WireParse, RestartFlagResynchronisesItsTargetOnly) {
  ASSERT_TRUE(parse(of_target(0, 500)).accepted());
  ASSERT_TRUE(parse(of_target(1, 500)).accepted());
  gv::WireObservation o = of_target(1, 1, kNow - 45 * kMs);
  o.flags = gv::kFlagRestart;
  const gv::ParseResult r = parse(o);
  ASSERT_TRUE(r.accepted()) << r.detail;
  EXPECT_TRUE(r.resynced);
  EXPECT_EQ(book(1).last_seq, 1u);
  EXPECT_EQ(book(0).last_seq, 500u);  // target 0 not resynchronised
  expect_rejected(parse(of_target(0, 2)), gv::RejectReason::kSequenceNotIncreasing);
}

TEST_F(WireParse, SilenceIsJudgedPerTarget) {
  ASSERT_TRUE(parse(of_target(0, 500)).accepted());
  ASSERT_TRUE(parse(of_target(1, 500)).accepted());
  const int64_t t1 = kNow + 600 * kMs, t2 = kNow + 1100 * kMs;
  ASSERT_TRUE(parse(of_target(0, 501, t1 - 40 * kMs), t1).accepted());  // target 0 keeps talking
  // 1.1 s after target 1's last datagram, 0.5 s after target 0's: only target 1 resyncs.
  gv::ParseResult r = parse(of_target(1, 1, t2 - 40 * kMs), t2);
  EXPECT_TRUE(r.accepted()) << r.detail;
  EXPECT_TRUE(r.resynced);
  expect_rejected(parse(of_target(0, 1, t2 - 40 * kMs), t2), gv::RejectReason::kSequenceNotIncreasing);
}

TEST_F(WireParse, TheTableHoldsEightTargetsAndRefusesANinth) {
  static_assert(gv::kMaxTargetsPerSender == 8);
  const uint32_t ids[8] = {0, 1, 2, 7, 42, 1000, 65536, 4294967295u};
  for (uint32_t id : ids) ASSERT_TRUE(parse(of_target(id, 1)).accepted()) << id;
  EXPECT_EQ(state_.used(), 8u);
  const gv::WireState before = state_;
  const gv::ParseResult r = parse(of_target(3, 1));
  expect_rejected(r, gv::RejectReason::kTooManyTargets);
  EXPECT_STREQ(r.detail, "expected at most 8 targets active within 1 s, got another: target 3");
  EXPECT_TRUE(same_state(state_, before)) << "a refusal changes nothing";
  EXPECT_EQ(state_.find(3), nullptr);
  // The eight go on, each with its own book.
  for (uint32_t id : ids) EXPECT_TRUE(parse(of_target(id, 2)).accepted()) << id;
  for (uint32_t id : ids) EXPECT_EQ(book(id).last_seq, 2u) << id;
  // Still full 1 s later: silent for exactly 1 s is not over 1 s.
  const int64_t t1 = kNow + 1000 * kMs;
  expect_rejected(parse(of_target(3, 1, t1 - 40 * kMs), t1), gv::RejectReason::kTooManyTargets);
  // The table check comes after the stateless ones: a bad 9th is refused for what is wrong with it.
  gv::WireObservation far = of_target(3, 1);
  far.position_m = {6.0, 0.0, 0.0};
  expect_rejected(parse(far), gv::RejectReason::kOutOfRange);
}

TEST_F(WireParse, ALongSilentTargetGivesItsBookToANewOne) {
  for (uint32_t id = 0; id < 8; ++id) ASSERT_TRUE(parse(of_target(id, 1)).accepted());
  // Target 6 talks once more at 0.1 s, targets 0..5 at 0.8 s; 7 falls silent first.
  const int64_t t05 = kNow + 100 * kMs, t1 = kNow + 800 * kMs;
  ASSERT_TRUE(parse(of_target(6, 2, t05 - 40 * kMs), t05).accepted());
  for (uint32_t id = 0; id < 6; ++id) ASSERT_TRUE(parse(of_target(id, 2, t1 - 40 * kMs), t1).accepted());
  // At 1.15 s, 6 (1.05 s) and 7 (1.15 s) are silent over 1 s: new targets take the longest silent first (7, then 6).
  const int64_t t2 = kNow + 1150 * kMs;
  gv::ParseResult r = parse(of_target(20, 1, t2 - 40 * kMs), t2);
  ASSERT_TRUE(r.accepted()) << r.detail;
  EXPECT_FALSE(r.resynced) << "a new target, not a resync";
  EXPECT_EQ(state_.find(7), nullptr);
  ASSERT_NE(state_.find(6), nullptr);
  EXPECT_EQ(&book(20), &state_.books[7]);
  r = parse(of_target(21, 1, t2 - 40 * kMs), t2);
  ASSERT_TRUE(r.accepted()) << r.detail;
  EXPECT_EQ(state_.find(6), nullptr);
  EXPECT_EQ(&book(21), &state_.books[6]);
  EXPECT_EQ(state_.used(), 8u);
  // Now all eight are active again: a ninth is refused, target 7 too (its book is gone, it is new).
  expect_rejected(parse(of_target(22, 1, t2 - 40 * kMs), t2), gv::RejectReason::kTooManyTargets);
  expect_rejected(parse(of_target(7, 3, t2 - 40 * kMs), t2), gv::RejectReason::kTooManyTargets);
  // Targets 0..5 kept their books: seq 2 is still their last.
  for (uint32_t id = 0; id < 6; ++id) EXPECT_EQ(book(id).last_seq, 2u) << id;
}

TEST_F(WireParse, AFreeBookIsTakenBeforeASilentOne) {
  ASSERT_TRUE(parse(of_target(5, 1)).accepted());
  const int64_t later = kNow + 2000 * kMs;  // target 5 silent for 2 s, 7 books free
  ASSERT_TRUE(parse(of_target(6, 1, later - 40 * kMs), later).accepted());
  EXPECT_NE(state_.find(5), nullptr) << "a free book was there: target 5 keeps its own";
  EXPECT_EQ(state_.used(), 2u);
}

TEST_F(WireParse, ParsingNeverAllocates) {
  // Every path: accepted (new book, own book, resync, reclaimed book), and every kind of refusal.
  auto inputs_at = [](int64_t now) {
    std::vector<std::vector<uint8_t>> in;
    for (uint32_t id = 0; id < 12; ++id) in.push_back(bytes_of(of_target(id, 1, now - 40 * kMs)));  // 8 fit, 4 refused
    in.push_back(bytes_of(valid_v1(2, now - 40 * kMs)));
    in.push_back(bytes_of(valid_v1(1, now - 30 * kMs)));  // seq back
    in.push_back(bytes_of(valid_v1(3, now - 50 * kMs)));  // time back
    in.push_back(std::vector<uint8_t>(47, 0x47));         // size
    in.push_back(std::vector<uint8_t>(52, 0x47));         // magic
    gv::WireObservation nan = valid(3, now - 40 * kMs);
    nan.position_m[2] = std::numeric_limits<double>::quiet_NaN();
    in.push_back(bytes_of(nan));
    return in;
  };
  const auto first = inputs_at(kNow);
  const int64_t later = kNow + 1500 * kMs, latest = kNow + 3000 * kMs;
  const auto second = inputs_at(later);  // every book silent: resyncs
  std::vector<std::vector<uint8_t>> third;  // silent again: new targets take their books
  for (uint32_t id = 100; id < 104; ++id) third.push_back(bytes_of(of_target(id, 1, latest - 40 * kMs)));
  gv::WireCounters counters;
  g_news = 0;
  g_counting = true;
  { const std::vector<int> probe(3, 1); }  // the counter counts: one allocation
  const long probe_news = g_news.exchange(0);
  for (const auto& b : first) counters.count(parse_bytes(b, kNow));
  for (const auto& b : second) counters.count(parse_bytes(b, later));
  for (const auto& b : third) counters.count(parse_bytes(b, latest));
  g_counting = false;
  EXPECT_EQ(probe_news, 1);
  EXPECT_EQ(g_news.load(), 0);
  EXPECT_EQ(counters.accepted + counters.rejected_total(), first.size() + second.size() + third.size());
  EXPECT_GT(counters.resyncs, 0u);
  for (uint32_t id = 100; id < 104; ++id) EXPECT_NE(state_.find(id), nullptr) << id;
  for (auto why : {gv::RejectReason::kTooManyTargets, gv::RejectReason::kSequenceNotIncreasing,
                   gv::RejectReason::kCaptureTimeBackwards, gv::RejectReason::kWrongSize, gv::RejectReason::kBadMagic,
                   gv::RejectReason::kNotFinite}) {
    EXPECT_GT(counters.rejected[static_cast<size_t>(why)], 0u) << gv::to_string(why);
  }
}

TEST_F(WireParse, CountersCountPerReason) {
  gv::WireCounters c;
  c.count(parse(valid(1)));
  c.count(parse(valid(1)));
  c.count(parse_bytes({1, 2, 3}));
  c.count(parse_bytes({}));
  for (uint32_t id = 1; id <= 8; ++id) c.count(parse(of_target(id, 1)));  // 1..7 accepted, 8 refused
  EXPECT_EQ(c.accepted, 8u);
  EXPECT_EQ(c.rejected[static_cast<size_t>(gv::RejectReason::kSequenceNotIncreasing)], 1u);
  EXPECT_EQ(c.rejected[static_cast<size_t>(gv::RejectReason::kWrongSize)], 2u);
  EXPECT_EQ(c.rejected[static_cast<size_t>(gv::RejectReason::kTooManyTargets)], 1u);
  EXPECT_EQ(c.rejected_total(), 4u);
}

TEST_F(WireParse, EveryReasonHasWords) {
  std::set<std::string> words, names;
  for (size_t i = 0; i < gv::kRejectReasonCount; ++i) {
    const auto r = static_cast<gv::RejectReason>(i);
    EXPECT_STRNE(gv::to_string(r), "unknown");
    EXPECT_STRNE(gv::short_name(r), "unknown");
    words.insert(gv::to_string(r));
    names.insert(gv::short_name(r));
  }
  EXPECT_EQ(words.size(), gv::kRejectReasonCount) << "two reasons with the same words";
  EXPECT_EQ(names.size(), gv::kRejectReasonCount) << "two reasons with the same short name";
  EXPECT_STREQ(gv::to_string(gv::RejectReason::kTooManyTargets), "too many targets");
  EXPECT_STREQ(gv::short_name(gv::RejectReason::kTooManyTargets), "targets");
  EXPECT_STREQ(gv::to_string(static_cast<gv::RejectReason>(gv::kRejectReasonCount)), "unknown");
}

// Property: random datagrams of any length are never accepted (a random
// 4-byte magic matches with probability 2^-32) and never crash the parser.
TEST_F(WireParse, RandomBytesAreAlwaysRejected) {
  std::mt19937_64 rng(12345);
  std::uniform_int_distribution<int> len_dist(0, 100), byte(0, 255);
  for (int k = 0; k < 30000; ++k) {
    // Two thirds of them of a valid size, so that the checks after the size run too.
    const size_t len = k % 3 == 0 ? gv::kDatagramSizeV1 : k % 3 == 1 ? gv::kDatagramSizeV2 : static_cast<size_t>(len_dist(rng));
    std::vector<uint8_t> b(len);
    for (auto& x : b) x = static_cast<uint8_t>(byte(rng));
    const gv::ParseResult r = parse_bytes(b);
    EXPECT_FALSE(r.accepted()) << "k " << k;
  }
  // Random bodies behind a valid header of either version: no crash; anything accepted is valid.
  for (int k = 0; k < 20000; ++k) {
    std::vector<uint8_t> b = bytes_of(k % 2 == 0 ? valid_v1(1) : valid(1));
    for (size_t i = 8; i < b.size(); ++i) b[i] = static_cast<uint8_t>(byte(rng));
    state_ = {};
    const gv::ParseResult r = parse_bytes(b);
    if (r.accepted()) {
      double n2 = 0;
      for (double v : r.obs.position_m) n2 += v * v;
      EXPECT_LE(std::sqrt(n2), limits_.max_range_m);
      EXPECT_GT(r.obs.position_m[0], 0.0);
      EXPECT_EQ(state_.used(), 1u);
      EXPECT_NE(state_.find(r.obs.target_id), nullptr);
    }
  }
}

TEST_F(WireParse, EveryTruncationAndExtensionIsRejected) {
  for (const gv::WireObservation& o : {valid_v1(7), valid(7)}) {
    const std::vector<uint8_t> good = bytes_of(o);
    for (size_t n = 0; n < good.size(); ++n) {
      const std::vector<uint8_t> b(good.begin(), good.begin() + static_cast<long>(n));
      // Exactly n bytes on the heap: a read past them would be caught by ASan.
      expect_rejected(parse_bytes(b), gv::RejectReason::kWrongSize);
    }
    for (size_t extra = 1; extra <= 64; ++extra) {
      std::vector<uint8_t> b = good;
      b.resize(good.size() + extra, 0);
      expect_rejected(parse_bytes(b), gv::RejectReason::kWrongSize);
    }
    EXPECT_EQ(state_.used(), 0u);
    EXPECT_TRUE(parse_bytes(good).accepted());
    state_ = {};
  }
}

TEST_F(WireParse, SingleBitFlipsNeverCrash) {
  for (const gv::WireObservation& o : {valid_v1(7), valid(7)}) {
    const std::vector<uint8_t> good = bytes_of(o);
    int rejected = 0;
    for (size_t bit = 0; bit < good.size() * 8; ++bit) {
      std::vector<uint8_t> b = good;
      b[bit / 8] = static_cast<uint8_t>(b[bit / 8] ^ (1u << (bit % 8)));
      state_ = {};
      const gv::ParseResult r = parse_bytes(b);
      rejected += r.accepted() ? 0 : 1;
      if (r.accepted() && bit >= 48 * 8) {
        EXPECT_NE(r.obs.target_id, 0u);  // a flip in the target id is another target
      }
    }
    // Header bits (magic, version, flags above RESTART, frame) are always caught.
    EXPECT_GE(rejected, 8 * 8 - 1);
  }
}

// ---- The replay log ----

namespace {

std::vector<gv::ReplayRow> parse_log(const std::string& text) {
  std::istringstream in(text);
  return gv::parse_replay_log(in, "log.csv");
}

std::string error_of(const std::string& text) {
  try {
    parse_log(text);
  } catch (const gv::ReplayLogError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ReplayLog, FormatThenParseIsExact) {
  std::vector<gv::ReplayRow> rows(4);
  rows[0] = {7000000, 1, {1.0939654245187118, 0.34505771713379196, 0.27951657985167822}, 0};
  rows[1] = {7000000, 1, {1.2, -0.3, 0.2}, 4294967295u};  // another target: its own seq
  rows[2] = {57000001, 2, {0.1, -0.2, 1e-17}, 0};
  rows[3] = {12345678901234, 99, {4.9, -3.0, 2.0}, 7};
  std::string text = std::string(gv::kReplayHeader) + "\n";
  for (const auto& r : rows) text += gv::format_replay_row(r) + "\n";
  EXPECT_NE(text.find("capture_time_s,seq,x_m,y_m,z_m,target_id\n0.007000000,1,"), std::string::npos) << text;
  EXPECT_NE(text.find(",4294967295\n"), std::string::npos) << text;
  const auto back = parse_log(text);
  ASSERT_EQ(back.size(), rows.size());
  for (size_t k = 0; k < rows.size(); ++k) {
    EXPECT_EQ(back[k].capture_offset_ns, rows[k].capture_offset_ns);
    EXPECT_EQ(back[k].seq, rows[k].seq);
    EXPECT_EQ(back[k].target_id, rows[k].target_id);
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(back[k].position_m[i], rows[k].position_m[i]);
  }
}

TEST(ReplayLog, CommentsBlankLinesAndCrlfAreAccepted) {
  const auto rows = parse_log("# recorded by hand\r\ncapture_time_s,seq,x_m,y_m,z_m\r\n\r\n0.0,1,1,0,0\r\n 0.05 , 2 ,1,0,0\n");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1].capture_offset_ns, 50000000);
  EXPECT_EQ(rows[1].seq, 2u);
  const auto rows6 = parse_log("capture_time_s,seq,x_m,y_m,z_m,target_id\r\n0.0,1,1,0,0, 3 \r\n");
  ASSERT_EQ(rows6.size(), 1u);
  EXPECT_EQ(rows6[0].target_id, 3u);
}

TEST(ReplayLog, AnOldLogWithoutTargetIdsIsTargetZero) {
  const auto rows = parse_log(std::string(gv::kReplayHeaderV1) + "\n0.0,1,1.1,0,0\n0.05,2,1.1,0.1,0\n");
  ASSERT_EQ(rows.size(), 2u);
  for (const auto& r : rows) EXPECT_EQ(r.target_id, 0u);
  EXPECT_EQ(rows[1].position_m[1], 0.1);
}

TEST(ReplayLog, OrderIsPerTarget) {
  // Target 1 may start lower and earlier than target 0; each target's own order is kept.
  const std::string h = std::string(gv::kReplayHeader) + "\n";
  const auto rows = parse_log(h + "0.10,5,1,0,0,0\n0.05,1,1,0,0,1\n0.15,6,1,0,0,0\n0.10,2,1,0,0,1\n");
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[1].target_id, 1u);
  EXPECT_EQ(rows[1].seq, 1u);
  EXPECT_NE(error_of(h + "0.1,5,1,0,0,0\n0.1,1,1,0,0,1\n0.2,1,1,0,0,1\n")
                .find("log.csv:4: seq: expected > 1 (the previous row of target 1), got 1"),
            std::string::npos);
  EXPECT_NE(error_of(h + "0.1,5,1,0,0,0\n0.2,1,1,0,0,1\n0.15,2,1,0,0,1\n")
                .find("log.csv:4: capture_time_s: expected >= 0.200000 (the previous row of target 1), got 0.15"),
            std::string::npos);
  EXPECT_EQ(error_of(h + "0.2,5,1,0,0,0\n0.1,5,1,0,0,1\n"), "") << "another target's time and seq do not count";
}

TEST(ReplayLog, SortByCaptureTimeKeepsTheOrderOfEqualTimes) {
  std::vector<gv::ReplayRow> rows = {{100, 5, {1, 0, 0}, 0}, {50, 1, {1, 0, 0}, 1}, {100, 2, {1, 0, 0}, 1},
                                     {100, 1, {1, 0, 0}, 2}, {0, 9, {1, 0, 0}, 3}};
  gv::sort_by_capture_time(rows);
  const uint32_t ids[] = {3, 1, 0, 1, 2};
  for (size_t k = 0; k < rows.size(); ++k) EXPECT_EQ(rows[k].target_id, ids[k]) << k;
  for (size_t k = 1; k < rows.size(); ++k) EXPECT_LE(rows[k - 1].capture_offset_ns, rows[k].capture_offset_ns);
}

TEST(ReplayLog, MalformedLinesNameFileAndLine) {
  const std::string h = std::string(gv::kReplayHeaderV1) + "\n";
  EXPECT_NE(error_of("t,x,y,z\n0,1,0,0\n").find("log.csv:1: expected the header"), std::string::npos);
  EXPECT_NE(error_of(h + "0,1,1,0\n").find("log.csv:2: expected 5 columns"), std::string::npos);
  EXPECT_NE(error_of(h + "0,1,1,0,0,9\n").find("log.csv:2: expected 5 columns"), std::string::npos);
  EXPECT_NE(error_of(h + "0,1,1,0,0\nzero,2,1,0,0\n").find("log.csv:3: capture_time_s"), std::string::npos);
  EXPECT_NE(error_of(h + "-0.5,1,1,0,0\n").find("log.csv:2: capture_time_s"), std::string::npos);
  EXPECT_NE(error_of(h + "0,-1,1,0,0\n").find("log.csv:2: seq"), std::string::npos);
  EXPECT_NE(error_of(h + "0,1.5,1,0,0\n").find("log.csv:2: seq"), std::string::npos);
  EXPECT_NE(error_of(h + "0,1,nan,0,0\n").find("log.csv:2: x_m"), std::string::npos);
  EXPECT_NE(error_of(h + "0,1,1,inf,0\n").find("log.csv:2: y_m"), std::string::npos);
  EXPECT_NE(error_of(h + "0,1,1,0,\n").find("log.csv:2: z_m"), std::string::npos);
  EXPECT_NE(error_of(h + "0.1,1,1,0,0\n0.05,2,1,0,0\n").find("log.csv:3: capture_time_s: expected >="), std::string::npos);
  EXPECT_NE(error_of(h + "0.1,2,1,0,0\n0.15,2,1,0,0\n").find("log.csv:3: seq: expected > 2"), std::string::npos);
  EXPECT_NE(error_of(h).find("at least one observation"), std::string::npos);
  EXPECT_NE(error_of("").find("empty file"), std::string::npos);
  // With the target_id column.
  const std::string h6 = std::string(gv::kReplayHeader) + "\n";
  EXPECT_NE(error_of(h6 + "0,1,1,0,0\n").find("log.csv:2: expected 6 columns"), std::string::npos);
  EXPECT_NE(error_of(h6 + "0,1,1,0,0,1,2\n").find("log.csv:2: expected 6 columns"), std::string::npos);
  for (const char* bad : {"-1", "1.5", "4294967296", "x", ""}) {
    EXPECT_NE(error_of(h6 + "0,1,1,0,0," + bad + "\n").find("log.csv:2: target_id: expected an integer in [0, 4294967295]"),
              std::string::npos)
        << bad;
  }
  EXPECT_EQ(error_of(h6 + "0,1,1,0,0,4294967295\n"), "");
}

TEST(ReplayLog, MissingFileIsAnError) {
  try {
    gv::load_replay_log("/nonexistent/log.csv");
    FAIL() << "no exception";
  } catch (const gv::ReplayLogError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/log.csv: cannot open"), std::string::npos) << e.what();
  }
}

TEST(ReplayLog, WriterRefusesRowsThatBreakTheOrder) {
  const std::string path = ::testing::TempDir() + "/vision_wire_test_writer.csv";
  {
    gv::ReplayLogWriter w(path);
    EXPECT_TRUE(w.append({0, 1, {1, 0, 0}, 0}));
    EXPECT_FALSE(w.append({1000, 1, {1, 0, 0}, 0}));      // same seq
    EXPECT_FALSE(w.append({-1, 2, {1, 0, 0}, 0}));        // negative time
    EXPECT_TRUE(w.append({50000000, 2, {1, 0, 0}, 0}));
    EXPECT_FALSE(w.append({40000000, 3, {1, 0, 0}, 0}));  // time back
    EXPECT_TRUE(w.append({40000000, 1, {1, 0, 0}, 1}));   // another target: its own order
    EXPECT_FALSE(w.append({40000000, 1, {1, 0, 0}, 1}));  // ... which it must keep
    EXPECT_TRUE(w.append({60000000, 3, {1, 0, 0}, 0}));
    EXPECT_EQ(w.rows(), 4u);
  }
  const auto rows = gv::load_replay_log(path);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[2].target_id, 1u);
  EXPECT_EQ(rows[2].capture_offset_ns, 40000000);
  EXPECT_EQ(rows[3].seq, 3u);
}
