#pragma once
/// The UDP datagram of one stereo observation, wire format v1, sent by the
/// image-processing computer to vision_gateway (docs/WIRE_FORMATS.md, section
/// "Vision observations (UDP)", has the byte layout and an example).
///
/// Pure code: no DDS, no sockets, no logging, no allocation, so that a fuzz
/// harness can link it alone. Frame of the positions: the head base frame B
/// (x forward, y left, z up), metres. Times: nanoseconds on CLOCK_REALTIME.
#include <array>
#include <cstddef>
#include <cstdint>

namespace gaze::vision {

inline constexpr uint32_t kWireMagic = 0x424F5A47;  ///< bytes "GZOB" on the wire (little-endian u32)
inline constexpr uint8_t kWireVersion = 1;
inline constexpr size_t kDatagramSize = 48;         ///< every v1 datagram has exactly this size [bytes]

/// Flag bits (byte 5). Bits not defined here must be 0 in v1.
inline constexpr uint8_t kFlagRestart = 0x01;       ///< first datagram of a (re)started sender: resync sequence and time
inline constexpr uint8_t kFlagsKnown = kFlagRestart;

/// Frame ids (bytes 6-7). v1 accepts only the head base frame B.
inline constexpr uint16_t kFrameHeadBase = 0;

/// The content of one datagram.
struct WireObservation {
  uint8_t flags = 0;
  uint16_t frame_id = kFrameHeadBase;
  uint64_t seq = 0;                  ///< frame sequence number of the sender, increasing
  int64_t capture_time_ns = 0;       ///< when the images were taken, CLOCK_REALTIME of the vision computer [ns]
  std::array<double, 3> position_m{};///< target position in frame B [m]
};

/// Why a datagram was refused. The checks run in this order; the first that
/// fails is the reason (and the only one counted).
enum class RejectReason : uint8_t {
  kNone = 0,            ///< accepted
  kWrongSize,           ///< length != kDatagramSize
  kBadMagic,            ///< bytes 0-3 are not "GZOB"
  kBadVersion,          ///< byte 4 != 1
  kUnknownFlags,        ///< a flag bit that v1 does not define is set
  kBadFrame,            ///< frame id other than the head base frame B
  kNotFinite,           ///< a coordinate is NaN or infinite
  kOutOfRange,          ///< |p| > max_range_m
  kBehindHead,          ///< x <= 0: not in front of the head
  kClockSkew,           ///< |capture time - now| > max_clock_skew_s
  kSequenceNotIncreasing,  ///< seq <= the last accepted one, and no resync
  kCaptureTimeBackwards,   ///< capture time older than the last accepted one, and no resync
};
inline constexpr size_t kRejectReasonCount = 12;  ///< including kNone
/// Words for logs and docs ("wrong size", ...).
const char* to_string(RejectReason r);
/// One-word key for compact summaries ("size", "magic", ...).
const char* short_name(RejectReason r);

/// Validation limits (from config vision_gateway:).
struct WireLimits {
  double max_range_m = 5.0;       ///< |p| above this is implausible [m]
  double max_clock_skew_s = 0.5;  ///< capture time this far from the receiver's now, either way, is refused [s]
  double resync_after_s = 1.0;    ///< after this long without an accepted datagram, any sequence is accepted [s]
};

/// What the parser remembers between datagrams of one sender. Updated only by
/// accepted datagrams.
struct WireState {
  bool have_last = false;
  uint64_t last_seq = 0;
  int64_t last_capture_ns = 0;
  int64_t last_accept_ns = 0;  ///< receiver's now_ns of the last accepted datagram
};

struct ParseResult {
  RejectReason reason = RejectReason::kNone;
  bool resynced = false;      ///< accepted although seq/time went back (restart flag or silence)
  WireObservation obs;        ///< valid only when accepted
  char detail[96] = {};       ///< "expected N, got M" for a rejection; empty when accepted
  bool accepted() const { return reason == RejectReason::kNone; }
};

/// Encodes `obs` as a v1 datagram (little-endian). Any values are encoded,
/// valid or not (tests build malformed datagrams with it).
std::array<uint8_t, kDatagramSize> encode_observation(const WireObservation& obs);

/// Decodes and validates one datagram received at `now_ns` (receiver's
/// CLOCK_REALTIME). Pure: depends only on its arguments; never throws, never
/// allocates, reads at most `len` bytes of `data` (data may be null if len is 0).
/// On acceptance `state` is updated. Resync rule: a sequence number that is not
/// above the last accepted one (or a capture time older than it) is accepted
/// when the datagram has kFlagRestart set, or when nothing was accepted for
/// limits.resync_after_s; the clock-skew check always applies.
ParseResult parse_observation(const uint8_t* data, size_t len, const WireLimits& limits, WireState& state,
                              int64_t now_ns);

/// Counts of accepted datagrams and of rejections per reason.
struct WireCounters {
  uint64_t accepted = 0;
  uint64_t resyncs = 0;
  std::array<uint64_t, kRejectReasonCount> rejected{};  ///< indexed by RejectReason (index 0 unused)
  void count(const ParseResult& r);
  uint64_t rejected_total() const;
};

}  // namespace gaze::vision
