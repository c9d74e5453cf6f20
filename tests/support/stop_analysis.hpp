#pragma once
// The stop of the head after a fault, seen in its joint states (the fault
// tests judge it against their own bounds): when every joint came to rest,
// the speed at the fault, and whether the head stayed inside its position
// limits until then. One scan for every test that analyses a stop
// (tests/fault_test.cpp from DDS samples, tests/netns_test.cpp from a
// recording).
#include "gaze/head_model.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace gaze::testing {

/// One joint state: stamp, positions and velocities (the first n_speed
/// velocities decide "at rest"; positions and the speed at the fault are
/// read for every joint of the model).
struct JointSample {
  int64_t stamp_ns = 0;
  int n_speed = 0;
  std::array<double, 8> q_rad{}, qd_radps{};
};

/// At rest: every velocity below this [rad/s].
inline constexpr double kRestSpeedRadps = 1e-3;

struct StopScan {
  bool stopped = false;
  double stop_ms = 0;     ///< fault -> the first sample at rest [ms] (when stopped)
  double v_at_fault = 0;  ///< max |qd| of the last sample before the fault [rad/s]
  bool within_limits = true;  ///< every position from the fault to the stop within the model's limits (1e-9 rad)
  /// The samples from the fault to the stop (or the end): [first, end).
  std::size_t first = 0, end = 0;
};

inline double max_speed(const JointSample& x) {
  double v = 0;
  for (int i = 0; i < x.n_speed && i < 8; ++i) v = std::max(v, std::abs(x.qd_radps[static_cast<std::size_t>(i)]));
  return v;
}

/// Scans js (ascending stamps) from t_fault on.
inline StopScan scan_stop(const std::vector<JointSample>& js, int64_t t_fault, const HeadModel& model) {
  StopScan s;
  const int n = model.dof();
  while (s.first < js.size() && js[s.first].stamp_ns < t_fault) ++s.first;
  if (s.first > 0) {
    for (int i = 0; i < n; ++i) s.v_at_fault = std::max(s.v_at_fault, std::abs(js[s.first - 1].qd_radps[static_cast<std::size_t>(i)]));
  }
  s.end = js.size();
  for (std::size_t k = s.first; k < js.size(); ++k) {
    const JointSample& x = js[k];
    for (int i = 0; i < n; ++i) {
      const double q = x.q_rad[static_cast<std::size_t>(i)];
      if (q < model.joint(i).q_min_rad - 1e-9 || q > model.joint(i).q_max_rad + 1e-9) s.within_limits = false;
    }
    if (max_speed(x) < kRestSpeedRadps) {
      s.stopped = true;
      s.stop_ms = static_cast<double>(x.stamp_ns - t_fault) * 1e-6;
      s.end = k + 1;
      break;
    }
  }
  return s;
}

}  // namespace gaze::testing
