// The UDP observation datagram (wire format v1) and the replay log of
// vision_gateway: encode/parse round trip, the documented byte layout, every
// rejection reason on its own, the resync rule, and a property test over
// random bytes, truncations and bit flips (never a crash, never a false accept).
#include "replay_log.hpp"
#include "wire.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace gv = gaze::vision;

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

class WireParse : public ::testing::Test {
 protected:
  gv::ParseResult parse(const gv::WireObservation& o, int64_t now = kNow) {
    const auto b = gv::encode_observation(o);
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
  gv::WireLimits limits_;
  gv::WireState state_;
};

std::vector<uint8_t> bytes_of(const gv::WireObservation& o) {
  const auto b = gv::encode_observation(o);
  return {b.begin(), b.end()};
}

}  // namespace

TEST_F(WireParse, RoundTripKeepsEveryField) {
  gv::WireObservation o = valid(123456789012345ULL);
  o.flags = gv::kFlagRestart;
  o.position_m = {0.123456789, -1.5e-3, 2.25};
  const gv::ParseResult r = parse(o);
  ASSERT_TRUE(r.accepted()) << r.detail;
  EXPECT_EQ(r.obs.flags, o.flags);
  EXPECT_EQ(r.obs.frame_id, gv::kFrameHeadBase);
  EXPECT_EQ(r.obs.seq, o.seq);
  EXPECT_EQ(r.obs.capture_time_ns, o.capture_time_ns);
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(r.obs.position_m[i], o.position_m[i]);  // bit exact
  EXPECT_STREQ(r.detail, "");
  EXPECT_TRUE(state_.have_last);
  EXPECT_EQ(state_.last_seq, o.seq);
  EXPECT_EQ(state_.last_capture_ns, o.capture_time_ns);
}

TEST_F(WireParse, LayoutIsTheDocumentedOne) {
  // The example of docs/WIRE_FORMATS.md, byte for byte.
  gv::WireObservation o;
  o.flags = gv::kFlagRestart;
  o.seq = 42;
  o.capture_time_ns = 1700000000123456789LL;
  o.position_m = {1.1, -0.25, 0.15};
  const auto b = gv::encode_observation(o);
  static const uint8_t expected[gv::kDatagramSize] = {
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

TEST_F(WireParse, RejectsTooShort) { expect_rejected(parse_bytes(std::vector<uint8_t>(47, 0)), gv::RejectReason::kWrongSize); }

TEST_F(WireParse, RejectsTooLong) {
  std::vector<uint8_t> b = bytes_of(valid(1));
  b.push_back(0);
  expect_rejected(parse_bytes(b), gv::RejectReason::kWrongSize);
}

TEST_F(WireParse, RejectsEmpty) {
  expect_rejected(gv::parse_observation(nullptr, 0, limits_, state_, kNow), gv::RejectReason::kWrongSize);
}

TEST_F(WireParse, RejectsBadMagic) {
  std::vector<uint8_t> b = bytes_of(valid(1));
  b[3] = 'X';
  expect_rejected(parse_bytes(b), gv::RejectReason::kBadMagic);
}

TEST_F(WireParse, RejectsOtherVersion) {
  for (int v : {0, 2, 255}) {
    std::vector<uint8_t> b = bytes_of(valid(1));
    b[4] = static_cast<uint8_t>(v);
    expect_rejected(parse_bytes(b), gv::RejectReason::kBadVersion);
  }
}

TEST_F(WireParse, RejectsUnknownFlags) {
  for (int f : {0x02, 0x80, 0xff}) {
    gv::WireObservation o = valid(1);
    o.flags = static_cast<uint8_t>(f);
    expect_rejected(parse(o), gv::RejectReason::kUnknownFlags);
  }
}

TEST_F(WireParse, RejectsOtherFrames) {
  gv::WireObservation o = valid(1);
  o.frame_id = 1;
  expect_rejected(parse(o), gv::RejectReason::kBadFrame);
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
  expect_rejected(parse(valid(4, kNow - 20 * kMs)), gv::RejectReason::kSequenceNotIncreasing);
  EXPECT_EQ(state_.last_seq, 5u);  // a rejection leaves the state alone
  EXPECT_TRUE(parse(valid(6, kNow - 20 * kMs)).accepted());
}

TEST_F(WireParse, RejectsCaptureTimeGoingBack) {
  ASSERT_TRUE(parse(valid(5, kNow - 40 * kMs)).accepted());
  expect_rejected(parse(valid(6, kNow - 41 * kMs)), gv::RejectReason::kCaptureTimeBackwards);
  EXPECT_EQ(state_.last_capture_ns, kNow - 40 * kMs);
}

TEST_F(WireParse, RestartFlagResynchronises) {
  ASSERT_TRUE(parse(valid(500)).accepted());
  gv::WireObservation o = valid(1, kNow - 45 * kMs);  // seq and time both back
  o.flags = gv::kFlagRestart;
  const gv::ParseResult r = parse(o);
  EXPECT_TRUE(r.accepted()) << r.detail;
  EXPECT_TRUE(r.resynced);
  EXPECT_EQ(state_.last_seq, 1u);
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

TEST_F(WireParse, CountersCountPerReason) {
  gv::WireCounters c;
  c.count(parse(valid(1)));
  c.count(parse(valid(1)));
  c.count(parse_bytes({1, 2, 3}));
  c.count(parse_bytes({}));
  EXPECT_EQ(c.accepted, 1u);
  EXPECT_EQ(c.rejected[static_cast<size_t>(gv::RejectReason::kSequenceNotIncreasing)], 1u);
  EXPECT_EQ(c.rejected[static_cast<size_t>(gv::RejectReason::kWrongSize)], 2u);
  EXPECT_EQ(c.rejected_total(), 3u);
}

TEST_F(WireParse, EveryReasonHasWords) {
  for (size_t i = 0; i < gv::kRejectReasonCount; ++i) {
    const auto r = static_cast<gv::RejectReason>(i);
    EXPECT_STRNE(gv::to_string(r), "unknown");
    EXPECT_STRNE(gv::short_name(r), "unknown");
  }
}

// Property: random datagrams of any length are never accepted (a random
// 4-byte magic matches with probability 2^-32) and never crash the parser.
TEST_F(WireParse, RandomBytesAreAlwaysRejected) {
  std::mt19937_64 rng(12345);
  std::uniform_int_distribution<int> len_dist(0, 100), byte(0, 255);
  for (int k = 0; k < 20000; ++k) {
    // Half of them of the right size, so that the checks after the size run too.
    std::vector<uint8_t> b(k % 2 == 0 ? gv::kDatagramSize : static_cast<size_t>(len_dist(rng)));
    for (auto& x : b) x = static_cast<uint8_t>(byte(rng));
    const gv::ParseResult r = parse_bytes(b);
    EXPECT_FALSE(r.accepted()) << "k " << k;
  }
  // Random bodies behind a valid header: no crash; anything accepted is valid.
  for (int k = 0; k < 20000; ++k) {
    std::vector<uint8_t> b = bytes_of(valid(1));
    for (size_t i = 8; i < b.size(); ++i) b[i] = static_cast<uint8_t>(byte(rng));
    state_ = {};
    const gv::ParseResult r = parse_bytes(b);
    if (r.accepted()) {
      double n2 = 0;
      for (double v : r.obs.position_m) n2 += v * v;
      EXPECT_LE(std::sqrt(n2), limits_.max_range_m);
      EXPECT_GT(r.obs.position_m[0], 0.0);
    }
  }
}

TEST_F(WireParse, EveryTruncationAndExtensionIsRejected) {
  const std::vector<uint8_t> good = bytes_of(valid(7));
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
  EXPECT_FALSE(state_.have_last);
  EXPECT_TRUE(parse_bytes(good).accepted());
}

TEST_F(WireParse, SingleBitFlipsNeverCrash) {
  const std::vector<uint8_t> good = bytes_of(valid(7));
  int rejected = 0;
  for (size_t bit = 0; bit < good.size() * 8; ++bit) {
    std::vector<uint8_t> b = good;
    b[bit / 8] = static_cast<uint8_t>(b[bit / 8] ^ (1u << (bit % 8)));
    state_ = {};
    rejected += parse_bytes(b).accepted() ? 0 : 1;
  }
  // Header bits (magic, version, flags above RESTART, frame) are always caught.
  EXPECT_GE(rejected, 8 * 8 - 1);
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
  std::vector<gv::ReplayRow> rows(3);
  rows[0] = {7000000, 1, {1.0939654245187118, 0.34505771713379196, 0.27951657985167822}};
  rows[1] = {57000001, 2, {0.1, -0.2, 1e-17}};
  rows[2] = {12345678901234, 99, {4.9, -3.0, 2.0}};
  std::string text = std::string(gv::kReplayHeader) + "\n";
  for (const auto& r : rows) text += gv::format_replay_row(r) + "\n";
  EXPECT_NE(text.find("0.007000000,1,"), std::string::npos) << text;
  const auto back = parse_log(text);
  ASSERT_EQ(back.size(), rows.size());
  for (size_t k = 0; k < rows.size(); ++k) {
    EXPECT_EQ(back[k].capture_offset_ns, rows[k].capture_offset_ns);
    EXPECT_EQ(back[k].seq, rows[k].seq);
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(back[k].position_m[i], rows[k].position_m[i]);
  }
}

TEST(ReplayLog, CommentsBlankLinesAndCrlfAreAccepted) {
  const auto rows = parse_log("# recorded by hand\r\ncapture_time_s,seq,x_m,y_m,z_m\r\n\r\n0.0,1,1,0,0\r\n 0.05 , 2 ,1,0,0\n");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1].capture_offset_ns, 50000000);
  EXPECT_EQ(rows[1].seq, 2u);
}

TEST(ReplayLog, MalformedLinesNameFileAndLine) {
  const std::string h = std::string(gv::kReplayHeader) + "\n";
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
    EXPECT_TRUE(w.append({0, 1, {1, 0, 0}}));
    EXPECT_FALSE(w.append({1000, 1, {1, 0, 0}}));   // same seq
    EXPECT_FALSE(w.append({-1, 2, {1, 0, 0}}));     // negative time
    EXPECT_TRUE(w.append({50000000, 2, {1, 0, 0}}));
    EXPECT_FALSE(w.append({40000000, 3, {1, 0, 0}}));  // time back
    EXPECT_EQ(w.rows(), 2u);
  }
  const auto rows = gv::load_replay_log(path);
  EXPECT_EQ(rows.size(), 2u);
}
