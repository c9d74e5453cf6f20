#pragma once
/// From a stereo pair to observations in the head base frame B (docs/VISION.md
/// "Frames"): the colour detector and triangulation (gaze_vision) give each
/// target in the left camera's optical frame at the exposure; the head's joint
/// state interpolated at the exposure midpoint poses the left camera in B
/// (StereoRig), and the point and its covariance are carried into B. This
/// happens in the gateway, where the frame's instant is known: the controller
/// receives points in B stamped with the exposure midpoint, as from any source.
#include "frame_sources.hpp"
#include "joint_history.hpp"

#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_detector.hpp"

#include <array>
#include <cstdint>
#include <string>

namespace gaze::vision {

/// One target of a frame, in B.
struct StereoObservation {
  uint32_t target_id = 0;
  std::array<double, 3> position_m{};       ///< in B [m]
  std::array<double, 6> covariance_m2{};    ///< in B: xx, xy, xz, yy, yz, zz [m^2]
  StereoPoint point;                        ///< the detector's result (left optical frame)
};

struct PipelineCounters {
  uint64_t frames = 0;
  uint64_t points = 0;
  uint64_t no_joint_state = 0;  ///< frames refused: the head's posture at the exposure is unknown
  uint64_t out_of_range = 0;    ///< points farther than vision_gateway.max_range_m or behind the head
};

class StereoPipeline {
 public:
  static constexpr int kMaxTargets = 8;
  /// fixed_q: the cameras do not move with the head (videos of a fixed rig):
  /// they are posed at this posture instead of the joint state (empty: the joint state).
  StereoPipeline(const GazeConfig& config, const StereoRig& rig, const JointHistory& history, VecJ fixed_q = VecJ());
  /// Detects and triangulates one pair; writes up to kMaxTargets observations.
  /// Returns how many. No allocation after the first frames.
  int process(const StereoFrame& frame, std::array<StereoObservation, kMaxTargets>& out);
  const PipelineCounters& counters() const { return counters_; }
  const StereoDetector& detector() const { return detector_; }
  /// "12 frames, 11 points, rejected: no blob 1, ...".
  std::string summary() const;

 private:
  const StereoRig& rig_;
  const JointHistory& history_;
  VecJ fixed_q_;
  StereoDetector detector_;
  int64_t max_gap_ns_;
  double max_range_m_;
  PipelineCounters counters_;
  KinematicsData kin_;
  VecJ q_;
  StereoPoses poses_;
  std::array<StereoPoint, kMaxTargets> points_{};
};

/// The detector's parameters from the configuration (stereo section).
DetectorParams detector_params(const StereoParams& s);

}  // namespace gaze::vision
