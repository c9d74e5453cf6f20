#include "gaze/target_position.hpp"

#include <cstdio>

namespace gaze {

TargetPositionFault check_target_position(const Eigen::Vector3d& p_m, double max_range_m) noexcept {
  if (!p_m.allFinite()) return TargetPositionFault::kNotFinite;
  if (!(p_m.norm() <= max_range_m)) return TargetPositionFault::kOutOfRange;
  if (!(p_m.x() > 0.0)) return TargetPositionFault::kBehindHead;
  return TargetPositionFault::kNone;
}

const char* describe_target_position_fault(TargetPositionFault fault, const Eigen::Vector3d& p_m, double max_range_m,
                                           char* buf, std::size_t size) noexcept {
  if (size == 0) return buf;
  switch (fault) {
    case TargetPositionFault::kNone: std::snprintf(buf, size, "plausible"); break;
    case TargetPositionFault::kNotFinite:
      std::snprintf(buf, size, "expected finite x, y, z, got (%g, %g, %g) m", p_m.x(), p_m.y(), p_m.z());
      break;
    case TargetPositionFault::kOutOfRange:
      std::snprintf(buf, size, "expected |p| <= %g m, got %g m (metres, not millimetres?)", max_range_m, p_m.norm());
      break;
    case TargetPositionFault::kBehindHead:
      std::snprintf(buf, size, "expected x > 0 m (in front of the head), got %g m", p_m.x());
      break;
  }
  return buf;
}

}  // namespace gaze
