#pragma once
// Synthetic stereo pairs for the detector's tests and benchmark: balls of a
// known centre and radius, ray-cast through each camera of a calibration (a
// pixel is the ball's when the ray through its centre, lens distortion
// undone, hits the sphere), over a noisy grey textured background.
#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_detector.hpp"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace gaze::test {

struct Ball {
  Eigen::Vector3d centre_left_m = Eigen::Vector3d(0.0, 0.0, 1.0);  ///< in the left optical frame [m]
  double radius_m = 0.03;
  cv::Vec3b bgr{30, 30, 200};  ///< red: hue about 0, wrapping
};

inline cv::Vec3b red() { return {30, 30, 200}; }
inline cv::Vec3b green() { return {40, 190, 40}; }
inline cv::Vec3b blue() { return {200, 70, 40}; }

/// Low-saturation texture (S < 80 on OpenCV's 0..255 scale) with +-12 per channel noise.
inline void render_background(cv::Mat& img, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-12, 12);
  for (int y = 0; y < img.rows; ++y) {
    auto* p = img.ptr<cv::Vec3b>(y);
    for (int x = 0; x < img.cols; ++x) {
      const int base = 130 + static_cast<int>(35.0 * std::sin(x / 37.0) * std::cos(y / 23.0));
      for (int c = 0; c < 3; ++c) p[x][c] = cv::saturate_cast<uint8_t>(base + noise(rng));
    }
  }
}

/// Paints the sphere (centre in this camera's optical frame) with +-8 per channel noise.
inline void render_ball(cv::Mat& img, const CameraIntrinsics& cam, const Eigen::Vector3d& c, double radius_m,
                        const cv::Vec3b& bgr, std::mt19937& rng) {
  if (c.z() <= radius_m) return;
  std::uniform_int_distribution<int> noise(-8, 8);
  const Eigen::Vector2d uv = cam.project(c);
  const double r_px = 2.0 * cam.fx_px * radius_m / (c.z() - radius_m) + 4.0;  // generous: distortion, obliquity
  const int x0 = std::max(0, static_cast<int>(uv.x() - r_px)), x1 = std::min(img.cols - 1, static_cast<int>(uv.x() + r_px));
  const int y0 = std::max(0, static_cast<int>(uv.y() - r_px)), y1 = std::min(img.rows - 1, static_cast<int>(uv.y() + r_px));
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector3d d = cam.undistort(Eigen::Vector2d(x, y)).homogeneous().normalized();
      if (c.dot(d) <= 0.0 || c.cross(d).norm() >= radius_m) continue;
      auto& p = img.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) p[k] = cv::saturate_cast<uint8_t>(bgr[k] + noise(rng));
    }
  }
}

/// Both images of the balls; R, T: X_right = R X_left + T.
inline void render_pair(const StereoCalibration& cal, const Eigen::Matrix3d& R, const Eigen::Vector3d& T,
                        const std::vector<Ball>& balls, uint32_t seed, cv::Mat& left, cv::Mat& right) {
  left.create(cal.left.height_px, cal.left.width_px, CV_8UC3);
  right.create(cal.right.height_px, cal.right.width_px, CV_8UC3);
  render_background(left, seed);
  render_background(right, seed + 1);
  std::mt19937 rng(seed + 2);
  for (const Ball& b : balls) {
    render_ball(left, cal.left, b.centre_left_m, b.radius_m, b.bgr, rng);
    render_ball(right, cal.right, R * b.centre_left_m + T, b.radius_m, b.bgr, rng);
  }
}

inline void render_pair(const StereoCalibration& cal, const std::vector<Ball>& balls, uint32_t seed, cv::Mat& left,
                        cv::Mat& right) {
  render_pair(cal, cal.R, cal.T_m, balls, seed, left, right);
}

/// A pair with lens distortion, different intrinsics and a right camera
/// turned 0.05 rad about y and 0.01 rad about x (verging), its centre at
/// (0.093, 0.002, 0.001) m in the left frame.
inline StereoCalibration distorted_rotated_calibration() {
  StereoCalibration c = default_stereo_calibration();
  c.left.dist = {-0.12, 0.05, 0.001, -0.0008, 0.0};
  c.right.fx_px = 510.0;
  c.right.fy_px = 505.0;
  c.right.cx_px = 322.0;
  c.right.cy_px = 236.0;
  c.right.dist = {-0.10, 0.03, -0.0005, 0.0006, 0.0};
  c.R = (Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
  c.T_m = -c.R * Eigen::Vector3d(0.093, 0.002, 0.001);
  return c;
}

/// Three classes: red (hue wrapping 170..10) id 0, green id 1, blue id 2.
inline std::vector<vision::ColourClass> three_classes() {
  vision::ColourClass r;  // the defaults: red 170..10
  vision::ColourClass g{1, "green", 45, 75, 120, 255, 70, 255};
  vision::ColourClass b{2, "blue", 105, 130, 120, 255, 70, 255};
  return {r, g, b};
}

}  // namespace gaze::test
