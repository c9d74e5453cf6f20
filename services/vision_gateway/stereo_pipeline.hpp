#pragma once
/// From a stereo pair to observations in the head base frame B (docs/VISION.md
/// "Frames"): the colour detector and triangulation (gaze_vision) give each
/// target in the left camera's optical frame at the exposure; the head's joint
/// state interpolated at the exposure midpoint poses the left camera in B
/// (StereoRig), and the point and its covariance are carried into B. This
/// happens in the gateway, where the frame's instant is known: the controller
/// receives points in B stamped with the exposure midpoint, as from any source.
///
/// With the wide-angle pair (stereo.wide; docs/VISION.md "The wide-angle
/// pair"), per frame and target: the narrow pair's point when it has one
/// (precision); else the wide pair's (acquisition: it sees 118 x 94 deg, the
/// narrow one 65 x 51), with its own, larger covariance, and its point
/// carried into the narrow cameras as their next region of interest (the
/// handover). The wide pair is searched only for targets the narrow one
/// missed in that frame.
#include "frame_sources.hpp"
#include "joint_history.hpp"

#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_detector.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <string>

namespace gaze::vision {

/// One target of a frame, in B.
struct StereoObservation {
  uint32_t target_id = 0;
  std::array<double, 3> position_m{};       ///< in B [m]
  std::array<double, 6> covariance_m2{};    ///< in B: xx, xy, xz, yy, yz, zz [m^2]
  StereoPoint point;                        ///< the detector's result (left optical frame)
  bool wide = false;                        ///< from the wide-angle pair
  int64_t capture_ns = 0;                   ///< its pair's exposure midpoint, realtime [ns]
};

struct PipelineCounters {
  uint64_t frames = 0;
  uint64_t points = 0;
  uint64_t wide_points = 0;     ///< of which from the wide pair
  uint64_t handovers = 0;       ///< a target's points went from the wide pair to the narrow one
  uint64_t acquisitions = 0;    ///< a target's points began in the wide pair (none or narrow before)
  uint64_t no_joint_state = 0;  ///< frames refused: the head's posture at the exposure is unknown
  uint64_t out_of_range = 0;    ///< points farther than vision_gateway.max_range_m or behind the head
};

class StereoPipeline {
 public:
  static constexpr int kMaxTargets = 8;
  /// fixed_q: the cameras do not move with the head (videos of a fixed rig):
  /// they are posed at this posture instead of the joint state (empty: the joint state).
  /// wide_rig: the wide-angle pair (nullptr: none); it outlives this.
  StereoPipeline(const GazeConfig& config, const StereoRig& rig, const JointHistory& history, VecJ fixed_q = VecJ(),
                 const StereoRig* wide_rig = nullptr);
  /// Detects and triangulates one pair; writes up to kMaxTargets observations.
  /// Returns how many. No allocation after the first frames.
  int process(const StereoFrame& frame, std::array<StereoObservation, kMaxTargets>& out);
  const PipelineCounters& counters() const { return counters_; }
  const StereoDetector& detector() const { return detector_; }
  const StereoDetector* wide_detector() const { return wide_detector_.get(); }
  /// "12 frames, 11 points, rejected: no blob 1, ...".
  std::string summary() const;

 private:
  /// Carries the detector's points of one pair into B, appends them to out
  /// from index k (ids already there are skipped); returns the new count.
  int emit(const std::array<StereoPoint, kMaxTargets>& pts, int n, const StereoPoses& poses, bool wide,
           int64_t capture_ns, std::array<StereoObservation, kMaxTargets>& out, int k);
  void count_pairs(const std::array<StereoObservation, kMaxTargets>& out, int k);
  /// The wide pair for the targets the narrow one missed (out[0, k) holds
  /// the narrow pair's); returns the new count.
  int process_wide(const StereoFrame& frame, std::array<StereoObservation, kMaxTargets>& out, int k);
  const StereoRig& rig_;
  const JointHistory& history_;
  VecJ fixed_q_;
  StereoDetector detector_;
  const StereoRig* wide_rig_;
  std::unique_ptr<StereoDetector> wide_detector_;
  StereoPoses wide_poses_;
  KinematicsData wide_kin_;
  VecJ wide_q_;
  std::array<StereoPoint, kMaxTargets> wide_points_{};
  /// Per target id: which pair gave its last point (0 none, 1 narrow, 2 wide).
  std::array<uint8_t, kMaxTargets> last_pair_{};
  /// Per target id: the wide pair's last point in B, the narrow cameras' next region of interest.
  std::array<Eigen::Vector3d, kMaxTargets> seed_b_{};
  std::array<bool, kMaxTargets> has_seed_{};
  /// Per target id: the narrow pair's last point in B, and whether it had the target in the last frame.
  std::array<Eigen::Vector3d, kMaxTargets> last_narrow_b_{};
  std::array<bool, kMaxTargets> narrow_had_{};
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
