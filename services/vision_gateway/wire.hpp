#pragma once
/// The UDP datagram of one stereo observation, sent by the image-processing
/// computer to vision_gateway: wire format v1 (48 bytes, always target 0) and
/// v2 (52 bytes: v1's layout plus a target id). docs/WIRE_FORMATS.md, section
/// "Vision observations (UDP)", has the byte layouts, examples and the rules.
///
/// Pure code: no DDS, no sockets, no logging, no allocation, so that a fuzz
/// harness can link it alone. Frame of the positions: the head base frame B
/// (x forward, y left, z up), metres. Times: nanoseconds on CLOCK_REALTIME.
#include <array>
#include <cstddef>
#include <cstdint>

namespace gaze::vision {

inline constexpr uint32_t kWireMagic = 0x424F5A47;  ///< bytes "GZOB" on the wire (little-endian u32)
inline constexpr uint8_t kWireVersion1 = 1;         ///< 48 bytes, no target id: target 0
inline constexpr uint8_t kWireVersion2 = 2;         ///< 52 bytes: v1's layout plus a u32 target id
inline constexpr size_t kDatagramSizeV1 = 48;       ///< every v1 datagram has exactly this size [bytes]
inline constexpr size_t kDatagramSizeV2 = 52;       ///< every v2 datagram has exactly this size [bytes]
inline constexpr size_t kMaxDatagramSize = kDatagramSizeV2;

/// The exact size of a datagram of `version` [bytes]; 0 for a version this parser does not know.
constexpr size_t datagram_size(uint8_t version) {
  return version == kWireVersion1 ? kDatagramSizeV1 : version == kWireVersion2 ? kDatagramSizeV2 : 0;
}

/// Flag bits (byte 5), the same in v1 and v2. Bits not defined here must be 0.
inline constexpr uint8_t kFlagRestart = 0x01;       ///< first datagram of a (re)started sender for this target: resync its sequence and time
inline constexpr uint8_t kFlagsKnown = kFlagRestart;

/// Frame ids (bytes 6-7). v1 and v2 accept only the head base frame B.
inline constexpr uint16_t kFrameHeadBase = 0;

/// Targets one sender may have in flight: the parser keeps one sequence book
/// per target id, in a table of this many (fixed, no allocation).
inline constexpr size_t kMaxTargetsPerSender = 8;

/// The content of one datagram.
struct WireObservation {
  uint8_t version = kWireVersion2;   ///< the layout it was read from / is encoded in
  uint8_t flags = 0;
  uint16_t frame_id = kFrameHeadBase;
  uint32_t target_id = 0;            ///< which target (v2; a v1 datagram is target 0)
  uint64_t seq = 0;                  ///< frame sequence number of the sender, increasing per target
  int64_t capture_time_ns = 0;       ///< when the images were taken, CLOCK_REALTIME of the vision computer [ns]
  std::array<double, 3> position_m{};///< target position in frame B [m]
};

/// An encoded datagram: the first size() bytes of `bytes`.
struct Datagram {
  std::array<uint8_t, kMaxDatagramSize> bytes{};
  size_t length = 0;
  size_t size() const { return length; }
  uint8_t* data() { return bytes.data(); }
  const uint8_t* data() const { return bytes.data(); }
  const uint8_t* begin() const { return bytes.data(); }
  const uint8_t* end() const { return bytes.data() + length; }
  uint8_t& operator[](size_t i) { return bytes[i]; }
  uint8_t operator[](size_t i) const { return bytes[i]; }
};

/// Why a datagram was refused. The checks run in this order; the first that
/// fails is the reason (and the only one counted).
enum class RejectReason : uint8_t {
  kNone = 0,            ///< accepted
  kWrongSize,           ///< length is neither 48 nor 52, or not the size of its version
  kBadMagic,            ///< bytes 0-3 are not "GZOB"
  kBadVersion,          ///< byte 4 is neither 1 nor 2
  kUnknownFlags,        ///< a flag bit that is not defined is set
  kBadFrame,            ///< frame id other than the head base frame B
  kNotFinite,           ///< a coordinate is NaN or infinite
  kOutOfRange,          ///< |p| > max_range_m
  kBehindHead,          ///< x <= 0: not in front of the head
  kClockSkew,           ///< |capture time - now| > max_clock_skew_s
  kTooManyTargets,      ///< a new target id while kMaxTargetsPerSender others were accepted within resync_after_s
  kSequenceNotIncreasing,  ///< seq <= the target's last accepted one, and no resync
  kCaptureTimeBackwards,   ///< capture time older than the target's last accepted one, and no resync
};
inline constexpr size_t kRejectReasonCount = 13;  ///< including kNone
/// Words for logs and docs ("wrong size", ...).
const char* to_string(RejectReason r);
/// One-word key for compact summaries ("size", "magic", ...).
const char* short_name(RejectReason r);

/// Validation limits (from config vision_gateway:).
struct WireLimits {
  double max_range_m = 5.0;       ///< |p| above this is implausible [m]
  double max_clock_skew_s = 0.5;  ///< capture time this far from the receiver's now, either way, is refused [s]
  double resync_after_s = 1.0;    ///< after this long without an accepted datagram of a target, any sequence is
                                  ///< accepted for it, and its book may be given to a new target id [s]
};

/// What the parser remembers of one target of the sender (its sequence book).
struct TargetBook {
  bool used = false;           ///< false: a free entry
  uint32_t target_id = 0;
  uint64_t last_seq = 0;
  int64_t last_capture_ns = 0;
  int64_t last_accept_ns = 0;  ///< receiver's now_ns of the target's last accepted datagram
};

/// What the parser remembers between datagrams of one sender: a book per
/// target id, at most kMaxTargetsPerSender. Updated only by accepted datagrams.
struct WireState {
  std::array<TargetBook, kMaxTargetsPerSender> books{};
  /// The book of `target_id`, or nullptr if it has none.
  const TargetBook* find(uint32_t target_id) const;
  /// Entries in use.
  size_t used() const;
};

struct ParseResult {
  RejectReason reason = RejectReason::kNone;
  bool resynced = false;      ///< accepted although seq/time went back (restart flag or silence)
  WireObservation obs;        ///< valid only when accepted
  char detail[96] = {};       ///< "expected N, got M" for a rejection; empty when accepted
  bool accepted() const { return reason == RejectReason::kNone; }
};

/// Encodes `obs` (little-endian) in the layout of obs.version: 1 gives the 48
/// bytes of v1 (which cannot carry target_id: it is not written), any other
/// version the 52 bytes of v2 with that version byte. Any values are encoded,
/// valid or not (tests build malformed datagrams with it).
Datagram encode_observation(const WireObservation& obs);

/// Decodes and validates one datagram received at `now_ns` (receiver's
/// CLOCK_REALTIME). Pure: depends only on its arguments; never throws, never
/// allocates, reads at most `len` bytes of `data` (data may be null if len is 0).
/// On acceptance the book of the datagram's target in `state` is updated (a
/// v1 datagram is target 0). Sequence number and capture time must increase
/// per target id. Resync rule: a sequence number that is not above the
/// target's last accepted one (or a capture time older than it) is accepted
/// when the datagram has kFlagRestart set, or when nothing was accepted for
/// that target for limits.resync_after_s; the clock-skew check always applies.
/// A target id without a book takes a free one, else the one silent longest
/// if silent over resync_after_s, else it is refused (kTooManyTargets).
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
