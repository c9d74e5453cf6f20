#pragma once
/// The paper's stereo front end (Sect. II): the target located by its colour
/// in HSV space in both images, and triangulated from the calibrated pair.
/// OpenCV is linked by the vision side only (library gaze_vision); the core
/// and the other services never see it (scripts/check-deps.sh).
///
/// Per frame pair and colour class (one class = one target id):
///   1. HSV threshold (hue ranges may wrap: h_lo > h_hi, e.g. red 170..10),
///      in a region of interest around the predicted blob, or the full frame
///      when the target is lost: first on every second pixel and row (a
///      colour table that may only over-report), then, exactly (as
///      cv::cvtColor + cv::inRange), in a window around each candidate,
///      widened until no blob is cut by a window edge (so the region of
///      interest and the full frame give the same blob);
///   2. morphological opening then closing (OpenCV's elliptical kernels);
///      8-connected components;
///   3. blob selection: area in [min_area_px, max_area_px], circularity
///      4 pi A / P^2 >= min_circularity (A and P of the outer contour, as
///      cv::contourArea and cv::arcLength); a blob touching the image border
///      is not taken (its centroid would be biased: kBorder when it was the
///      only one); of several, the one nearest the prediction; sub-pixel
///      centroid (moments of the binary mask);
///   4. the same blob in both images: epipolar distance (pixels, on
///      undistorted points) <= max_epipolar_px, disparity in bounds; a pair
///      that disagrees is rejected and counted;
///   5. triangulation (undistorted points, linear least squares, as
///      cv::triangulatePoints) in the left optical frame, with the covariance
///      propagated from pixel_sigma_px through the Jacobian of the
///      triangulation.
/// No allocation per frame after the first frames (buffers keep their sizes).
#include "gaze/stereo_camera.hpp"

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace gaze::vision {

/// One colour class: a target id and its HSV box (OpenCV's ranges: H 0..179,
/// S and V 0..255). h_lo > h_hi wraps through 0 (red).
struct ColourClass {
  uint32_t target_id = 0;
  std::string name = "red";
  int h_lo = 170, h_hi = 10;
  int s_lo = 120, s_hi = 255;
  int v_lo = 70, v_hi = 255;
};

struct DetectorParams {
  std::vector<ColourClass> classes{ColourClass{}};
  int open_px = 1;               ///< opening radius (removes specks) [px], 0: none
  int close_px = 2;              ///< closing radius (fills highlights) [px], 0: none
  double min_area_px = 12.0;     ///< smallest accepted blob [px^2]
  double max_area_px = 60000.0;  ///< largest [px^2]
  double min_circularity = 0.55; ///< 4 pi A / P^2 of an accepted blob [-], 1 = disc
  double max_epipolar_px = 3.0;  ///< largest distance from the epipolar line [px]
  double min_disparity_px = 1.0;    ///< nearest/farthest bounds of the horizontal disparity [px]
  double max_disparity_px = 400.0;
  double pixel_sigma_px = 0.3;   ///< centroid noise per image axis, for the covariance [px]
  int roi_half_px = 60;          ///< region of interest half-size around the prediction [px] (grows with the blob)
  int lost_after_frames = 2;     ///< frames without the target before the full-frame search [-]
  /// Ambiguity: two accepted blobs whose areas differ by less than this
  /// fraction and that are about equally near the prediction count as
  /// "ambiguous" (rejected, counted) when no prediction separates them.
  double ambiguous_area_ratio = 0.15;
};

/// A triangulated target.
struct StereoPoint {
  uint32_t target_id = 0;
  Eigen::Vector3d p_left_m = Eigen::Vector3d::Zero();        ///< in the left optical frame [m]
  Eigen::Matrix3d cov_left_m2 = Eigen::Matrix3d::Zero();     ///< its covariance, left optical frame [m^2]
  Eigen::Vector2d uv_left_px = Eigen::Vector2d::Zero();      ///< centroids [px] (distorted image)
  Eigen::Vector2d uv_right_px = Eigen::Vector2d::Zero();
  double area_left_px = 0.0, area_right_px = 0.0;
  double epipolar_px = 0.0;  ///< distance from the epipolar line [px]
  bool roi = false;          ///< found in the region of interest (false: full-frame search)
};

/// Why a class gave no point in a frame (counted per reason).
enum class DetectReject : uint8_t {
  kNoBlob = 0,       ///< no accepted blob in one of the images
  kAmbiguous,        ///< two equally good blobs and nothing to choose between them
  kEpipolar,         ///< the pair violates the epipolar constraint
  kDisparity,        ///< disparity outside [min, max] (behind, too near or too far)
  kBadFrame,         ///< empty, wrong size or wrong type image
  kBorder,           ///< the only acceptable blob touches the image border in one image (its centroid would be biased)
  kCount
};
const char* to_string(DetectReject r);

struct DetectorCounters {
  uint64_t frames = 0;
  uint64_t points = 0;
  uint64_t roi_hits = 0;            ///< points found inside the region of interest
  uint64_t full_searches = 0;       ///< class-frames searched on the full frame
  std::array<uint64_t, static_cast<size_t>(DetectReject::kCount)> rejected{};
};

/// Throws std::invalid_argument naming the field for params out of range.
void validate(const DetectorParams& p);

class StereoDetector {
 public:
  /// `calibration` gives both intrinsics (images must have their size);
  /// throws std::invalid_argument for bad params.
  StereoDetector(const StereoCalibration& calibration, const DetectorParams& params);

  /// Detects every class in a pair of 8-bit BGR images of the calibration's
  /// size. `R`, `T_m`: the right optical frame from the left at the exposure
  /// (StereoPoses; the calibration's own for a rigid pair). Writes up to
  /// out.size() points (at most one per class); returns how many.
  /// `only_ids`: bit i set = search target id i (ids >= 64 always); the
  /// other classes are skipped (not counted, their tracks untouched).
  int detect(const cv::Mat& left_bgr, const cv::Mat& right_bgr, const Eigen::Matrix3d& R, const Eigen::Vector3d& T_m,
             StereoPoint* out, int capacity, uint64_t only_ids = ~uint64_t{0});
  /// Same with the calibration's R, T.
  int detect(const cv::Mat& left_bgr, const cv::Mat& right_bgr, StereoPoint* out, int capacity);

  /// A prediction for target `target_id` in the left optical frame (from the
  /// controller's estimate, or the wide-angle pair's point): centres the next
  /// frame's region of interest, even after a loss (no full-frame search);
  /// a prediction behind a camera or outside its image by more than the
  /// region's half-size is not searched at all (kNoBlob). It serves one frame.
  /// Without one, the detector predicts from its own last two detections.
  void set_prediction(uint32_t target_id, const Eigen::Vector3d& p_left_m);
  /// Forgets the track of one target id (its next search: the prediction
  /// given, else the full frame).
  void forget(uint32_t target_id);
  /// Forgets the tracks: the next frame is searched in full.
  void reset();

  const DetectorCounters& counters() const { return counters_; }
  const DetectorParams& params() const { return params_; }
  /// Why class k gave no point in the last frame (kCount: it gave one).
  DetectReject last_reject(size_t k) const;

 private:
  struct Impl;
  // Per-class state and preallocated buffers (cv::Mat of the HSV image,
  // masks, labels) live in the implementation.
  StereoCalibration cal_;
  DetectorParams params_;
  DetectorCounters counters_;
  std::shared_ptr<Impl> impl_;
};

/// Linear triangulation (DLT, as cv::triangulatePoints with P_left = [I|0],
/// P_right = [R|T] on undistorted normalized points) of one pair of pixel
/// centroids of the distorted images, in the left optical frame [m], and its
/// covariance [m^2] from pixel_sigma_px per image axis in both images
/// (sigma^2 J J^T, J by central differences over the four pixel
/// coordinates, of the same rows solved with X4 = 1: equal to the DLT's
/// derivatives to first order). False if the point is not in front of both
/// cameras. No allocation.
bool triangulate(const StereoCalibration& cal, const Eigen::Matrix3d& R, const Eigen::Vector3d& T_m,
                 const Eigen::Vector2d& uv_left_px, const Eigen::Vector2d& uv_right_px, double pixel_sigma_px,
                 Eigen::Vector3d& p_left_m, Eigen::Matrix3d& cov_left_m2);

/// OpenCV matrices of a camera (K 3x3 CV_64F, distortion 1x5 CV_64F).
cv::Mat camera_matrix(const CameraIntrinsics& c);
cv::Mat distortion(const CameraIntrinsics& c);

}  // namespace gaze::vision
