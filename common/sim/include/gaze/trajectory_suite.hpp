#pragma once
/// The trajectory suite of docs/QUALITY.md: the kinds of motion users point
/// the head at, each generated from a seed (std::mt19937_64, so the same seed
/// gives the same motion on every machine). Every trajectory is C2-smooth
/// except the step jumps, lies in front of the head (frame B: x forward, y
/// left, z up; the camera is about 0.15 m above the base), starts at rest and
/// ends at rest.
#include "gaze/trajectory.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <string>

namespace gaze {

enum class MotionClass : uint8_t {
  kMultiSine,  ///< sum of sines up to ~1.6 Hz at ~1.2 m, peak target speed 2.7 m/s
  kStopAndGo,  ///< minimum-jerk moves between random points (peak 1-2 m/s) with rests of 0.3-1.5 s
  kSteps,      ///< jumps between random points every 1-2 s (discontinuous)
  kDepth,      ///< approach from 2.5 m to 0.5 m and back, twice
  kElevation,  ///< an ellipse seen at 35-40 deg elevation
  kFigureEight,  ///< a figure-eight of random size and pace at the paper's distance
  kDrift,      ///< a slow drift (~0.1 m/s)
  kRandomWalk, ///< random velocities with sudden reversals (0.4-1.5 m/s)
};
inline constexpr std::array<MotionClass, 8> kMotionClasses{
    MotionClass::kMultiSine, MotionClass::kStopAndGo,   MotionClass::kSteps, MotionClass::kDepth,
    MotionClass::kElevation, MotionClass::kFigureEight, MotionClass::kDrift, MotionClass::kRandomWalk};

/// "multisine", "stopgo", "steps", "depth", "elevation", "figure8", "drift", "walk".
const char* to_string(MotionClass c);
/// Parses a class name; false if it is none of them.
bool parse_motion_class(const std::string& name, MotionClass& out);

/// The trajectory of class c generated from seed; its name() is "CLASS:SEED".
std::unique_ptr<Trajectory> make_suite_trajectory(MotionClass c, uint64_t seed);

/// The depth class with the near end at 0.3 m instead of 0.5 m (the two-eye
/// head's vergence test, docs/CORE.md "Two eyes"); not in kMotionClasses.
/// name() is "depth_near:SEED".
std::unique_ptr<Trajectory> make_depth_near_trajectory(uint64_t seed);

/// The target's position, velocity and acceleration at t_s, by central
/// differences over 1 ms (exact to ~1e-6 on the suite's smooth motions; at a
/// step jump the velocity is that of the jump spread over 2 ms).
struct TargetMotion {
  Eigen::Vector3d p_m, v_mps, a_mps2;
};
TargetMotion target_motion(const Trajectory& t, double t_s);

}  // namespace gaze
