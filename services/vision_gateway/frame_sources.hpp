#pragma once
/// Stereo image sources of vision_gateway (docs/VISION.md "Sources"): real
/// cameras (V4L2, two devices or one side-by-side device), two video files,
/// two image folders, and the rendered stereo camera of the simulator. Each
/// delivers image pairs with the exposure midpoint on the realtime clock;
/// the stereo pipeline (stereo_pipeline.hpp) turns them into observations.
#include "joint_history.hpp"
#include "sources.hpp"

#include "gaze/config.hpp"
#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_renderer.hpp"

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace gaze::vision {

/// One stereo pair.
struct StereoFrame {
  cv::Mat left, right;          ///< 8-bit BGR
  /// The wide-angle pair (stereo.wide), else empty: rendered at the same
  /// instants; real cameras: the newest wide pair, exposed within one frame
  /// period of this one.
  cv::Mat wide_left, wide_right;
  bool has_wide = false;
  int64_t wide_exposure_mid_ns = 0;  ///< its exposure midpoint, realtime clock [ns]
  int64_t exposure_mid_ns = 0;  ///< exposure midpoint, realtime clock [ns] (docs/VISION.md "Stamps")
  uint64_t seq = 0;             ///< frame number, from 1
};

/// The two halves of a side-by-side stereo frame (left | right), copied into
/// `left` and `right` (their buffers reused); false, both released, for an
/// empty frame or one of odd width.
bool split_side_by_side(const cv::Mat& frame, cv::Mat& left, cv::Mat& right);

/// Why a source has no frame (health, logs).
struct FrameSourceStatus {
  uint64_t frames = 0;         ///< pairs delivered
  uint64_t bad_frames = 0;     ///< empty, corrupt or wrong-size images dropped
  uint64_t unsynced = 0;       ///< two devices' stamps too far apart: pair dropped
  uint64_t no_joint_state = 0; ///< render: frames not drawn for want of the head's posture
  bool ended = false;          ///< files: nothing more to come
  std::string stalled;         ///< "" or which camera has delivered nothing for a while ("left", "right", "both")
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  /// Starts delivering (files and folders from their first frame; the
  /// rendered camera's clock: realtime of t = 0, the gateway's epoch).
  virtual void start(int64_t epoch_rt_ns) = 0;
  /// A new pair if one is ready at now_rt_ns (non-blocking); false otherwise.
  virtual bool poll(int64_t now_rt_ns, StereoFrame& out) = 0;
  virtual FrameSourceStatus status() const = 0;
  virtual std::string describe() const = 0;
  /// The true targets (render only): the TimedSource of their trajectories.
  virtual const TimedSource* truth() const { return nullptr; }
};

/// Raised for a source that cannot be opened or that does not match the
/// calibration; the message names the device, file or folder.
class FrameSourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Real cameras, video files or image folders, read in a thread of their own
/// (the gateway never blocks on a device). Kind by the path: /dev/* a V4L2
/// device, a folder of images (sorted by name), else a video file.
///   - two sources (left, right), or one with side_by_side (left | right);
///   - devices: asked for the calibration's size and frame_rate_hz; the
///     exposure midpoint is the driver's frame stamp (CLOCK_MONOTONIC, mapped
///     to realtime) - exposure_offset_s; two devices' stamps further apart
///     than half a frame period drop the pair (counted);
///   - files and folders: played at frame_rate_hz; the exposure midpoint is
///     the instant a pair is released - exposure_offset_s.
/// A frame of the wrong size, empty or undecodable is dropped and counted;
/// a source silent for 3 frame periods is reported as stalled in status().
/// The first frame's size must match the calibration (checked at open:
/// FrameSourceError naming both sizes).
class CameraPairSource : public FrameSource {
 public:
  CameraPairSource(const StereoParams& params, const StereoCalibration& calibration);
  ~CameraPairSource() override;
  void start(int64_t epoch_rt_ns) override;
  bool poll(int64_t now_rt_ns, StereoFrame& out) override;
  FrameSourceStatus status() const override;
  std::string describe() const override { return describe_; }

 private:
  struct Input;
  void run();
  /// One pair and its exposure midpoint; false at the end or on a read error;
  /// stamp_ns < 0: two devices' stamps too far apart (counted, no pair).
  bool read_pair(cv::Mat& left, cv::Mat& right, int64_t& stamp_ns);
  StereoParams params_;
  StereoCalibration cal_;
  std::unique_ptr<Input> left_, right_;  // right_ null with side_by_side
  std::string describe_;
  mutable std::mutex mutex_;
  StereoFrame ready_;        ///< the newest pair not yet polled
  bool have_ready_ = false;
  FrameSourceStatus status_;
  int64_t last_frame_mono_ns_ = 0;
  cv::Mat grab_left_, grab_right_, sbs_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// ARMAR-III's four cameras (stereo.wide with --source camera): the narrow
/// pair (stereo.left_source, right_source, side_by_side, calibration) and the
/// wide pair (wide_left_source, wide_right_source, wide_side_by_side,
/// wide_calibration), each a CameraPairSource with its own thread. Every
/// narrow pair is delivered with the newest wide pair not yet delivered whose
/// exposure is within one frame period of it (its own stamp: the pipeline
/// poses it at its own instant), else alone. Stalls are reported per pair.
class FourCameraSource : public FrameSource {
 public:
  /// Throws FrameSourceError naming the key, device, file or folder.
  explicit FourCameraSource(const StereoParams& params);
  void start(int64_t epoch_rt_ns) override;
  bool poll(int64_t now_rt_ns, StereoFrame& out) override;
  FrameSourceStatus status() const override;
  std::string describe() const override;

 private:
  std::unique_ptr<CameraPairSource> narrow_, wide_;
  int64_t period_ns_;
  StereoFrame wide_frame_;      ///< the newest wide pair
  bool have_wide_ = false;      ///< ... not yet delivered
};

/// The simulated stereo camera (docs/VISION.md "The rendered camera"): the
/// targets of a SimSource (trajectories, lead-in, moving base) drawn as balls
/// by the StereoRenderer into both cameras, posed by StereoRig from the head's
/// joint state at each instant of the exposure. Frames are captured every
/// camera.period_s from camera.phase_s after the epoch and released
/// camera.latency_s after their exposure midpoint; a frame whose instants the
/// joint history does not cover is not drawn (counted). With a wide rig, the
/// wide-angle pair is drawn too, at the same instants (synchronised cameras,
/// as ARMAR-III's four on one FireWire bus).
class RenderSource : public FrameSource {
 public:
  /// `sim` holds the targets (their ids = ball colours by position);
  /// `history` is filled by the gateway; both outlive this, and `wide_rig`
  /// (nullptr: no wide pair) too.
  RenderSource(const GazeConfig& config, const StereoRig& rig, std::unique_ptr<SimSource> sim,
               const JointHistory& history, const StereoRig* wide_rig = nullptr);
  void start(int64_t epoch_rt_ns) override { epoch_rt_ns_ = epoch_rt_ns; }
  /// Fault injection (vision_gateway --camera-stall-after/--camera-stall-for):
  /// the cameras deliver nothing for frames exposed in [after_s, after_s + for_s)
  /// after the epoch, as a stalled or unplugged camera; then frames return.
  void stall(double after_s, double for_s) {
    stall_from_ns_ = static_cast<int64_t>(after_s * 1e9);
    stall_to_ns_ = stall_from_ns_ + static_cast<int64_t>(for_s * 1e9);
  }
  bool poll(int64_t now_rt_ns, StereoFrame& out) override;
  FrameSourceStatus status() const override;
  std::string describe() const override;
  const TimedSource* truth() const override { return sim_.get(); }
  SimSource& sim() { return *sim_; }

 private:
  const GazeConfig& config_;
  const StereoRig& rig_;
  std::unique_ptr<SimSource> sim_;
  const JointHistory& history_;
  StereoRenderer renderer_;
  const StereoRig* wide_rig_;
  std::unique_ptr<StereoRenderer> wide_renderer_;  ///< null without a wide pair
  int64_t epoch_rt_ns_ = 0;
  int64_t period_ns_, phase_ns_, latency_ns_, exposure_ns_;
  int64_t next_k_ = 0;  ///< the next frame to capture
  int64_t stall_from_ns_ = -1, stall_to_ns_ = -1;
  int64_t last_poll_ns_ = 0, last_frame_ns_ = 0;  ///< since the epoch
  int n_balls_ = 0;
  FrameSourceStatus status_;
  KinematicsData kin_;
  VecJ q_;
  std::array<RenderInstant, StereoRenderer::kMaxSamples> instants_{};
  std::array<RenderInstant, StereoRenderer::kMaxSamples> wide_instants_{};
};

}  // namespace gaze::vision
