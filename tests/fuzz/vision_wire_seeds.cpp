// vision_wire_seeds DIR: writes the seed corpus of vision_wire_fuzz into DIR
// (one file per input, named after what it is): valid datagrams of both
// versions, the edges of every limit, one datagram per rejection reason, wrong
// sizes, and streams that go through the sequence, time and resync rules and
// the per-target books (fuzz_inputs.hpp).
// scripts/run-fuzz.sh runs it before the fuzzer; the output is deterministic.
#include "fuzz_inputs.hpp"
#include "wire.hpp"

#include <cstdio>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

namespace gv = gaze::vision;
using gv::fuzz::kFuzzNowNs;
using gv::fuzz::kMsNs;

namespace {

std::string g_dir;
int g_written = 0;

void put(const std::string& name, const std::vector<uint8_t>& bytes) {
  std::ofstream out(g_dir + "/" + name, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out) {
    std::fprintf(stderr, "vision_wire_seeds: cannot write %s/%s\n", g_dir.c_str(), name.c_str());
    std::exit(1);
  }
  ++g_written;
}

// A v1 datagram (target 0), the first seed format.
gv::WireObservation obs(uint64_t seq, int64_t capture_ns = kFuzzNowNs - 40 * kMsNs, uint8_t flags = 0) {
  gv::WireObservation o;
  o.version = gv::kWireVersion1;
  o.flags = flags;
  o.seq = seq;
  o.capture_time_ns = capture_ns;
  o.position_m = {1.1, -0.25, 0.15};
  return o;
}

// A v2 datagram of `target`.
gv::WireObservation obs2(uint32_t target, uint64_t seq, int64_t capture_ns = kFuzzNowNs - 40 * kMsNs, uint8_t flags = 0) {
  gv::WireObservation o = obs(seq, capture_ns, flags);
  o.version = gv::kWireVersion2;
  o.target_id = target;
  return o;
}

std::vector<uint8_t> bytes(const gv::WireObservation& o) {
  const gv::Datagram b = gv::encode_observation(o);
  return {b.begin(), b.end()};
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: vision_wire_seeds DIR\n");
    return 2;
  }
  g_dir = argv[1];
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();

  // Single datagrams at kFuzzNowNs.
  put("valid", bytes(obs(1)));
  put("valid-restart", bytes(obs(42, kFuzzNowNs - 40 * kMsNs, gv::kFlagRestart)));
  {
    gv::WireObservation o = obs(7);
    o.position_m = {4.0, 3.0, 0.0};  // |p| = 5 m: on the limit
    put("edge-range-5m", bytes(o));
    o.position_m = {4.0, 3.0, 1e-7};
    put("edge-range-over", bytes(o));
    o.position_m = {std::numeric_limits<double>::denorm_min(), 0.0, 0.0};
    put("edge-x-denormal", bytes(o));
    o.position_m = {1e308, 1e308, 0.0};  // the squares overflow
    put("edge-range-overflow", bytes(o));
    o.position_m = {1.0, -0.0, -0.0};
    put("edge-negative-zero", bytes(o));
  }
  put("edge-skew-plus", bytes(obs(1, kFuzzNowNs + 500 * kMsNs)));
  put("edge-skew-minus", bytes(obs(1, kFuzzNowNs - 500 * kMsNs)));
  put("edge-seq-max", bytes(obs(std::numeric_limits<uint64_t>::max())));
  put("edge-time-min", bytes(obs(1, std::numeric_limits<int64_t>::min())));
  put("edge-time-max", bytes(obs(1, std::numeric_limits<int64_t>::max())));
  {
    std::vector<uint8_t> b = bytes(obs(1));
    b[0] = 'X';
    put("bad-magic", b);
    b = bytes(obs(1));
    b[4] = 3;  // (2 is v2: 48 bytes that say v2 are "v1-size-48-says-v2" below)
    put("bad-version", b);
  }
  put("bad-flags", bytes(obs(1, kFuzzNowNs - 40 * kMsNs, 0x80)));
  {
    gv::WireObservation o = obs(1);
    o.frame_id = 1;
    put("bad-frame", bytes(o));
    o = obs(1);
    o.position_m[1] = nan;
    put("bad-nan", bytes(o));
    o.position_m[1] = -inf;
    put("bad-inf", bytes(o));
    o = obs(1);
    o.position_m = {6.0, 0.0, 0.0};
    put("bad-range", bytes(o));
    o.position_m = {0.0, 0.5, 0.0};
    put("bad-behind", bytes(o));
  }
  put("bad-skew", bytes(obs(1, kFuzzNowNs - 2000 * kMsNs)));
  put("size-0", {});
  put("size-1", {0x47});
  {
    std::vector<uint8_t> b = bytes(obs(1));
    b.pop_back();
    put("size-47", b);
    b = bytes(obs(1));
    b.push_back(0);
    put("size-49", b);
    std::vector<uint8_t> two = bytes(obs(1));
    const std::vector<uint8_t> second = bytes(obs(2));
    two.insert(two.end(), second.begin(), second.end());
    put("size-96", two);
  }

  // v2 single datagrams.
  put("v2-valid", bytes(obs2(1, 1)));
  put("v2-valid-restart-max-target", bytes(obs2(0xffffffffu, 42, kFuzzNowNs - 40 * kMsNs, gv::kFlagRestart)));
  put("v2-target-0", bytes(obs2(0, 7)));
  {
    std::vector<uint8_t> b = bytes(obs2(3, 1));
    b[4] = 3;
    put("v2-bad-version", b);
    b = bytes(obs2(3, 1));
    b[4] = 1;
    put("v2-size-52-says-v1", b);
    b = bytes(obs(1));
    b[4] = 2;
    put("v1-size-48-says-v2", b);
    b = bytes(obs2(3, 1));
    b.pop_back();
    put("size-51", b);
    b = bytes(obs2(3, 1));
    b.push_back(0);
    put("size-53", b);
    std::vector<uint8_t> two = bytes(obs2(3, 1));
    const std::vector<uint8_t> second = bytes(obs2(3, 2));
    two.insert(two.end(), second.begin(), second.end());
    put("size-104", two);
    gv::WireObservation o = obs2(3, 1);
    o.position_m[2] = nan;
    put("v2-bad-nan", bytes(o));
    o = obs2(3, 1, kFuzzNowNs - 40 * kMsNs, 0x02);
    put("v2-bad-flags", bytes(o));
  }

  // Streams (byte 0: limits selector; records [len][dt_ms][bytes]).
  auto stream = [](uint8_t limits, const std::vector<std::pair<std::vector<uint8_t>, int16_t>>& records) {
    std::vector<uint8_t> s{limits};
    for (const auto& [b, dt] : records) gv::fuzz::append_record(s, b.data(), b.size(), dt);
    return s;
  };
  const int64_t t0 = kFuzzNowNs - 40 * kMsNs;
  put("stream-20hz", stream(0, {{bytes(obs(1, t0, gv::kFlagRestart)), 0},
                                {bytes(obs(2, t0 + 50 * kMsNs)), 50},
                                {bytes(obs(3, t0 + 100 * kMsNs)), 50},
                                {bytes(obs(5, t0 + 200 * kMsNs)), 100}}));
  put("stream-seq-back", stream(0, {{bytes(obs(5, t0)), 0}, {bytes(obs(5, t0 + 50 * kMsNs)), 50}, {bytes(obs(4, t0 + 100 * kMsNs)), 50}}));
  put("stream-time-back", stream(0, {{bytes(obs(5, t0)), 0}, {bytes(obs(6, t0 - kMsNs)), 10}, {bytes(obs(7, t0)), 10}}));
  put("stream-restart", stream(0, {{bytes(obs(500, t0)), 0}, {bytes(obs(1, t0 - 5 * kMsNs, gv::kFlagRestart)), 5}, {bytes(obs(2, t0 + 40 * kMsNs)), 50}}));
  put("stream-silence", stream(0, {{bytes(obs(500, t0)), 0},
                                   {bytes(obs(1, t0 + 900 * kMsNs)), 900},
                                   {bytes(obs(1, t0 + 1101 * kMsNs)), 201}}));
  put("stream-clock-step-back", stream(0, {{bytes(obs(1, t0)), 0}, {bytes(obs(2, t0 - 5000 * kMsNs)), -5000}, {bytes(obs(3, t0 - 4950 * kMsNs)), 50}}));
  {
    std::vector<uint8_t> cut = bytes(obs(2, t0 + 50 * kMsNs));
    cut.resize(47);
    put("stream-mixed-sizes", stream(0, {{bytes(obs(1, t0)), 0}, {cut, 50}, {std::vector<uint8_t>(60, 0x47), 1}, {{}, 1},
                                         {bytes(obs(2, t0 + 50 * kMsNs)), 48}}));
  }
  put("stream-wide-limits", stream(1, {{bytes(obs(1, kFuzzNowNs - 59000 * kMsNs)), 0}, {bytes(obs(2, kFuzzNowNs)), 0}}));
  {
    gv::WireObservation o = obs(1, kFuzzNowNs);
    o.position_m = {0.05, 0.0, 0.0};
    put("stream-narrow-limits", stream(2, {{bytes(o), 0}, {bytes(obs(2, kFuzzNowNs + kMsNs)), 1}}));
  }
  // Streams over several targets (v2, and v1 as target 0).
  put("stream-two-targets", stream(0, {{bytes(obs(100, t0, gv::kFlagRestart)), 0},
                                       {bytes(obs2(1, 3, t0 - 200 * kMsNs)), 1},   // lower and older: its own book
                                       {bytes(obs2(0, 101, t0 + 50 * kMsNs)), 49},
                                       {bytes(obs2(1, 4, t0 + 50 * kMsNs)), 1},
                                       {bytes(obs(102, t0 + 100 * kMsNs)), 49}}));
  put("stream-target-back", stream(0, {{bytes(obs2(0, 10, t0)), 0},
                                       {bytes(obs2(1, 10, t0)), 0},
                                       {bytes(obs2(1, 9, t0 + 50 * kMsNs)), 50},    // seq back for target 1
                                       {bytes(obs2(1, 11, t0 + 10 * kMsNs)), 1},    // time back for target 1
                                       {bytes(obs2(0, 11, t0 + 50 * kMsNs)), 1},    // target 0 unaffected
                                       {bytes(obs(10, t0 + 60 * kMsNs)), 10}}));   // v1 = target 0: seq back
  put("stream-target-restart", stream(0, {{bytes(obs2(0, 500, t0)), 0},
                                          {bytes(obs2(1, 500, t0)), 0},
                                          {bytes(obs2(1, 1, t0 - 5 * kMsNs, gv::kFlagRestart)), 5},
                                          {bytes(obs2(0, 1, t0 + 10 * kMsNs)), 10}}));
  {
    std::vector<std::pair<std::vector<uint8_t>, int16_t>> full;
    for (uint32_t id = 0; id < 9; ++id) full.push_back({bytes(obs2(id * 1000 + 1, 1)), 1});  // the 9th is refused
    full.push_back({bytes(obs2(1, 2)), 1});
    put("stream-table-full", stream(0, full));
    // 8 targets; target 6 once more at 0.1 s, targets 0-5 at 0.6 s; at 1.101 s targets 6 and 7 are
    // silent (7 the longest): two new ones take the books of 7, then 6.
    std::vector<std::pair<std::vector<uint8_t>, int16_t>> reclaim;
    for (uint32_t id = 0; id < 8; ++id) reclaim.push_back({bytes(obs2(id, 1)), 0});
    reclaim.push_back({bytes(obs2(6, 2, kFuzzNowNs + 60 * kMsNs)), 100});
    for (uint32_t id = 0; id < 6; ++id) reclaim.push_back({bytes(obs2(id, 2, kFuzzNowNs + 560 * kMsNs)), id == 0 ? 500 : 0});
    reclaim.push_back({bytes(obs2(100, 1, kFuzzNowNs + 1060 * kMsNs)), 501});
    reclaim.push_back({bytes(obs2(101, 1, kFuzzNowNs + 1060 * kMsNs)), 0});
    reclaim.push_back({bytes(obs2(102, 1, kFuzzNowNs + 1060 * kMsNs)), 0});  // refused: all eight active
    reclaim.push_back({bytes(obs2(6, 3, kFuzzNowNs + 1060 * kMsNs)), 0});    // refused: its book is gone
    put("stream-table-reclaim", stream(0, reclaim));
  }
  put("stream-target-silence", stream(0, {{bytes(obs2(0, 500, t0)), 0},
                                          {bytes(obs2(1, 500, t0)), 0},
                                          {bytes(obs2(0, 501, t0 + 600 * kMsNs)), 600},
                                          {bytes(obs2(1, 1, t0 + 1101 * kMsNs)), 501},   // silent 1.101 s: resync
                                          {bytes(obs2(0, 1, t0 + 1101 * kMsNs)), 0}}));  // silent 0.501 s: refused
  std::printf("vision_wire_seeds: %d seed inputs in %s\n", g_written, g_dir.c_str());
  return 0;
}
