#pragma once
// What a fuzz input means to vision_wire_fuzz, shared with the seed generator
// (vision_wire_seeds). Every input is read twice (docs/FUZZING.md):
//
//  single   the whole input is one datagram, parsed at kFuzzNowNs with a fresh
//           WireState, and at a cycling clock with a WireState kept across inputs;
//  stream   the input is a sequence of datagrams for one fresh WireState:
//             byte 0           limits selector (index into kFuzzLimits, modulo)
//             then records     [u8 len][i16 dt_ms, little-endian][len bytes]
//           the receiver's clock starts at kFuzzNowNs and moves by dt_ms before
//           each datagram (backwards too: a stepped CLOCK_REALTIME); a record
//           cut short by the end of the input is a shorter datagram.
#include "wire.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace gaze::vision::fuzz {

inline constexpr int64_t kMsNs = 1000000LL;
/// The receiver's "now" of the single reading and the start of every stream [ns, CLOCK_REALTIME].
inline constexpr int64_t kFuzzNowNs = 1700000000000000000LL;

/// The default limits (config/gaze.yaml) and the two ends of the ranges the
/// configuration accepts (max_range_m [0.1, 100], max_clock_skew_s [0.001, 60]).
inline constexpr std::array<WireLimits, 3> kFuzzLimits{{
    {5.0, 0.5, 1.0},
    {100.0, 60.0, 1.0},
    {0.1, 0.001, 1.0},
}};

/// Appends one stream record (the seed generator builds streams with it).
inline void append_record(std::vector<uint8_t>& out, const uint8_t* datagram, size_t len, int16_t dt_ms) {
  out.push_back(static_cast<uint8_t>(len));
  const auto dt = static_cast<uint16_t>(dt_ms);
  out.push_back(static_cast<uint8_t>(dt & 0xff));
  out.push_back(static_cast<uint8_t>(dt >> 8));
  out.insert(out.end(), datagram, datagram + len);
}

}  // namespace gaze::vision::fuzz
