#pragma once
/// The simulated stereo camera (vision_gateway --source render): coloured
/// balls drawn over a textured background into the images of both cameras,
/// from the cameras' poses in B over the exposure, with each camera's
/// intrinsics and lens distortion, pixel noise and motion blur.
///
/// Scene, in the head base frame B (x forward, y left, z up):
///   - a background wall: the plane x = wall_distance_m with a procedural
///     texture (seeded, periodic 2.56 m; HSV saturation <= ~40, so no colour
///     falls in a ColourClass's HSV box of the default classes), drawn
///     through the homography of each camera, nearest texel (distortion is
///     not applied to the wall: it carries no target); rays that miss it are
///     flat grey;
///   - up to kMaxBalls balls (centre, radius, BGR colour), ray-cast per pixel
///     through the distortion model (exact silhouette with a one-pixel
///     anti-aliased edge, Lambert shading from a light at the camera plus
///     ambient), over the ball's bounding box only, far to near.
/// Motion blur: the exposure is sampled at `blur_samples` instants (poses and
/// ball centres given per sample by the caller); the ball pixels are the mean
/// of the samples' renderings over the wall, which is drawn once at the
/// middle pose. Pixel noise: zero-mean Gaussian of noise_sigma_dn grey levels
/// per channel, from a precomputed noise table read at a random offset
/// (cheap, no allocation per frame). Deterministic for a seed.
/// docs/VISION.md "The rendered camera" has the figures.
#include "gaze/stereo_camera.hpp"

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <memory>

namespace gaze::vision {

struct RenderParams {
  double wall_distance_m = 3.0;   ///< background plane x = this, in B [m]
  double noise_sigma_dn = 2.0;    ///< pixel noise [grey levels of 0..255]
  int blur_samples = 4;           ///< instants sampled over the exposure (1: no blur), [1, 8]
  uint64_t seed = 1;              ///< texture and noise seed
};

/// Throws std::invalid_argument naming the field for params out of range.
void validate(const RenderParams& p);

struct RenderBall {
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();  ///< in B [m]
  double radius_m = 0.03;
  std::array<uint8_t, 3> bgr{30, 30, 220};  ///< surface colour (B, G, R)
};

/// One instant of the exposure: the cameras' poses and the balls' centres.
struct RenderInstant {
  StereoPoses poses;
  static constexpr int kMaxBalls = 4;
  std::array<RenderBall, kMaxBalls> balls{};
  int n_balls = 0;
};

class StereoRenderer {
 public:
  static constexpr int kMaxSamples = 8;
  /// Throws std::invalid_argument naming the field for bad params or a
  /// calibration with a non-positive size or focal length.
  StereoRenderer(const StereoCalibration& calibration, const RenderParams& params);
  /// Renders both images (8-bit BGR, the calibration's sizes) from `n`
  /// instants (1 <= n <= kMaxSamples) spread over the exposure (the wall is
  /// drawn once, at the exposure's middle pose). The output matrices are
  /// reused (allocated on the first call only). Returns false, images
  /// untouched, for instants == nullptr, n out of range, an n_balls out of
  /// [0, kMaxBalls] or a camera pose that is not finite. Balls behind a camera, outside its image or around it
  /// are skipped; a ball with a bad radius or centre (<= 0, NaN) too.
  bool render(const RenderInstant* instants, int n, cv::Mat& left_bgr, cv::Mat& right_bgr);
  const RenderParams& params() const { return params_; }

 private:
  struct Impl;
  /// The balls of every instant seen by camera k (0 left, 1 right), into the
  /// implementation's views; returns the number of disjoint pixel regions to shade.
  int prepare_balls(int k, const RenderInstant* instants, int n);
  StereoCalibration cal_;
  RenderParams params_;
  std::shared_ptr<Impl> impl_;
};

}  // namespace gaze::vision
