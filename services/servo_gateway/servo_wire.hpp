#pragma once
// Wire format v2 between servo_gateway and the low-level servo boards
// (docs/WIRE_FORMATS.md, "Servo boards"). Little-endian, fixed size.
//   command (gateway -> board, every 1 ms), 96 bytes:
//     0  u32 magic 'GZSC' (0x43535A47)   4 u16 version 2   6 u16 n_joints
//     8  u64 seq                         16 i64 stamp_ns (CLOCK_REALTIME)
//     24 f64 velocity_rad_s[8] (unused entries 0)
//     88 u64 reserved (0)
//   state (board -> gateway), 160 bytes:
//     0  u32 magic 'GZSS' (0x53535A47)   4 u16 version 2   6 u16 n_joints
//     8  u64 seq                         16 i64 stamp_ns (sampling instant)
//     24 f64 position_rad[8]             88 f64 velocity_rad_s[8]
//     152 u32 fault_flags (bit 0 fault, bit 1 emergency stop; 0: none)
//     156 u32 fault_code (the board's own code, 0: none)
// v2 differs from v1 only by the fault fields (v1: a reserved u64, 0).
#include "gaze/types.hpp"

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace gaze::servo {

inline constexpr uint32_t kServoCommandMagic = 0x43535A47;  // "GZSC"
inline constexpr uint32_t kServoStateMagic = 0x53535A47;    // "GZSS"
inline constexpr uint16_t kServoWireVersion = 2;
inline constexpr size_t kServoCommandSize = 96;
inline constexpr size_t kServoStateSize = 160;
inline constexpr uint32_t kBoardFault = 1u << 0;  ///< fault_flags: the board reports a fault (drive, encoder, ...)
inline constexpr uint32_t kBoardEstop = 1u << 1;  ///< fault_flags: the emergency stop is pressed

struct ServoStateMsg {
  uint16_t version = kServoWireVersion;  ///< as received (decode) or to send (encode; tests send other versions)
  uint32_t n_joints = 0;
  uint64_t seq = 0;
  int64_t stamp_ns = 0;
  double position_rad[8] = {};
  double velocity_rad_s[8] = {};
  uint32_t fault_flags = 0;  ///< kBoardFault | kBoardEstop; 0: the board is fine
  uint32_t fault_code = 0;
};

/// Why a state datagram was refused by the decoder (kOk: it was not).
enum class StateDecode : uint8_t { kOk, kWrongSize, kWrongMagic, kWrongVersion, kTooManyJoints, kNotFinite };
inline const char* to_string(StateDecode d) {
  switch (d) {
    case StateDecode::kOk: return "ok";
    case StateDecode::kWrongSize: return "wrong size";
    case StateDecode::kWrongMagic: return "wrong magic";
    case StateDecode::kWrongVersion: return "wrong protocol version";
    case StateDecode::kTooManyJoints: return "more than 8 joints";
    case StateDecode::kNotFinite: return "a non-finite value";
  }
  return "unknown";
}

namespace wire_detail {
template <class T>
inline void put(uint8_t* p, size_t off, T v) { std::memcpy(p + off, &v, sizeof v); }  // x86-64/ARM LE hosts
template <class T>
inline T get(const uint8_t* p, size_t off) { T v; std::memcpy(&v, p + off, sizeof v); return v; }
inline bool finite(double x) { return x == x && x - x == 0.0; }
}  // namespace wire_detail

inline void encode_servo_command(uint8_t* buf, uint64_t seq, int64_t stamp_ns, const VecJ& qd) {
  using namespace wire_detail;
  std::memset(buf, 0, kServoCommandSize);
  put<uint32_t>(buf, 0, kServoCommandMagic);
  put<uint16_t>(buf, 4, kServoWireVersion);
  put<uint16_t>(buf, 6, static_cast<uint16_t>(qd.size()));
  put<uint64_t>(buf, 8, seq);
  put<int64_t>(buf, 16, stamp_ns);
  for (int i = 0; i < qd.size() && i < 8; ++i) put<double>(buf, 24 + 8 * static_cast<size_t>(i), qd[i]);
}

inline void encode_servo_state(uint8_t* buf, const ServoStateMsg& m) {
  using namespace wire_detail;
  std::memset(buf, 0, kServoStateSize);
  put<uint32_t>(buf, 0, kServoStateMagic);
  put<uint16_t>(buf, 4, m.version);
  put<uint16_t>(buf, 6, static_cast<uint16_t>(m.n_joints));
  put<uint64_t>(buf, 8, m.seq);
  put<int64_t>(buf, 16, m.stamp_ns);
  for (size_t i = 0; i < 8; ++i) {
    put<double>(buf, 24 + 8 * i, m.position_rad[i]);
    put<double>(buf, 88 + 8 * i, m.velocity_rad_s[i]);
  }
  put<uint32_t>(buf, 152, m.fault_flags);
  put<uint32_t>(buf, 156, m.fault_code);
}

/// Decodes one state datagram. m.version is set as soon as the header is
/// readable (so that a refusal can name the version that was sent).
inline StateDecode decode_servo_state(const uint8_t* buf, size_t len, ServoStateMsg& m) {
  using namespace wire_detail;
  if (len < 8) return StateDecode::kWrongSize;
  if (get<uint32_t>(buf, 0) != kServoStateMagic) return StateDecode::kWrongMagic;
  m.version = get<uint16_t>(buf, 4);
  // The version before the size: a board of another version may well send another size.
  if (m.version != kServoWireVersion) return StateDecode::kWrongVersion;
  if (len != kServoStateSize) return StateDecode::kWrongSize;
  m.n_joints = get<uint16_t>(buf, 6);
  if (m.n_joints > 8) return StateDecode::kTooManyJoints;
  m.seq = get<uint64_t>(buf, 8);
  m.stamp_ns = get<int64_t>(buf, 16);
  for (size_t i = 0; i < 8; ++i) {
    m.position_rad[i] = get<double>(buf, 24 + 8 * i);
    m.velocity_rad_s[i] = get<double>(buf, 88 + 8 * i);
    if (!finite(m.position_rad[i]) || !finite(m.velocity_rad_s[i])) return StateDecode::kNotFinite;
  }
  m.fault_flags = get<uint32_t>(buf, 152);
  m.fault_code = get<uint32_t>(buf, 156);
  return StateDecode::kOk;
}

}  // namespace gaze::servo
