#pragma once
/// The plausibility rule of a target position in the head base frame B, one
/// rule for every input path: the vision gateway's UDP datagrams and replay
/// logs, and the simulator's trajectory files and point:X,Y,Z targets.
#include <Eigen/Core>

#include <cstddef>

namespace gaze {

/// Farthest plausible target from B by default [m] (config vision_gateway.max_range_m).
inline constexpr double kDefaultMaxTargetRangeM = 5.0;

/// Why a target position is not plausible (the first failing check, in this order).
enum class TargetPositionFault {
  kNone = 0,    ///< plausible
  kNotFinite,   ///< a coordinate is NaN or infinite
  kOutOfRange,  ///< |p| > max_range_m (for example a file in millimetres)
  kBehindHead,  ///< x <= 0: not in front of the head (frame B, x forward)
};
/// The one rule for a target position p_m [m, frame B], used by every input
/// path (vision UDP datagrams, trajectory files, point:X,Y,Z): finite, |p| <=
/// max_range_m, x > 0. Does not allocate (usable on the receive path).
TargetPositionFault check_target_position(const Eigen::Vector3d& p_m, double max_range_m) noexcept;
/// The fault in words with the numbers, "expected |p| <= 5 m, got 1200 m",
/// written into buf (always terminated; no allocation). Returns buf.
const char* describe_target_position_fault(TargetPositionFault fault, const Eigen::Vector3d& p_m, double max_range_m,
                                           char* buf, std::size_t size) noexcept;

}  // namespace gaze
