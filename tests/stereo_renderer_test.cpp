// The simulated stereo camera (gaze::vision::StereoRenderer) against
// references it does not use: the ball's colour-mask centroid (OpenCV's
// cvtColor/inRange/moments) against the centre of the silhouette conic and
// cv::projectPoints, the disparity f b / z, the length of a motion smear,
// the measured noise, the detector's HSV boxes, and the poses of StereoRig
// on the URDF heads against their documented geometry.
//
// Why the conic: the silhouette of a sphere is an ellipse whose centre is not
// the projection of the sphere's centre off the optical axis (the ellipse of
// the cone r^2 |m|^2 = |m x c|^2 in the normalized image plane is centred at
// Q22^-1 q; for a 3 cm ball at 0.5 m 0.2 rad off-axis the two differ by
// ~0.4 px). The tests compare the mask centroid with the conic's centre, and
// check on-axis balls against CameraIntrinsics::project / cv::projectPoints
// of the centre directly.
#include "gaze/head_model.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_renderer.hpp"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

// --- allocation counter (the pattern of tests/alloc_test.cpp) ---------------
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_news{0};
void* counted(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size == 0 ? 1 : size);
}
void* counted_aligned(std::size_t size, std::align_val_t al) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  const auto a = static_cast<std::size_t>(al);
  return std::aligned_alloc(a, ((size == 0 ? 1 : size) + a - 1) / a * a);
}
void* or_throw(void* p) {
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
}  // namespace
void* operator new(std::size_t n) { return or_throw(counted(n)); }
void* operator new[](std::size_t n) { return or_throw(counted(n)); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted(n); }
void* operator new(std::size_t n, std::align_val_t a) { return or_throw(counted_aligned(n, a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return or_throw(counted_aligned(n, a)); }
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept { return counted_aligned(n, a); }
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept { return counted_aligned(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }

namespace {

using gaze::CameraIntrinsics;
using gaze::StereoCalibration;
using gaze::StereoPoses;
using gaze::vision::RenderBall;
using gaze::vision::RenderInstant;
using gaze::vision::RenderParams;
using gaze::vision::StereoRenderer;

constexpr double kBaselineM = 0.093;

/// A parallel pair looking along B's x: the left camera at +baseline/2 on y.
StereoPoses parallel_poses(const Eigen::Vector3d& mid = Eigen::Vector3d::Zero()) {
  StereoPoses p;
  p.T_base_left.linear() = gaze::camera_R_optical();
  p.T_base_left.translation() = mid + Eigen::Vector3d(0.0, 0.5 * kBaselineM, 0.0);
  p.T_base_right.linear() = gaze::camera_R_optical();
  p.T_base_right.translation() = mid - Eigen::Vector3d(0.0, 0.5 * kBaselineM, 0.0);
  p.T_m = Eigen::Vector3d(-kBaselineM, 0.0, 0.0);
  return p;
}

RenderInstant one_ball(const StereoPoses& poses, const Eigen::Vector3d& centre_m, double radius_m = 0.03) {
  RenderInstant in;
  in.poses = poses;
  in.n_balls = 1;
  in.balls[0].centre_m = centre_m;
  in.balls[0].radius_m = radius_m;
  in.balls[0].bgr = {30, 30, 220};
  return in;
}

RenderParams clean_params() {
  RenderParams p;
  p.noise_sigma_dn = 0.0;
  p.blur_samples = 1;
  return p;
}

/// The red colour mask (hue within 12 of 0, S >= 80, V >= 20): centroid, area, extent.
struct Blob {
  double u = 0, v = 0, area = 0;
  cv::Rect box;
};
Blob red_blob(const cv::Mat& bgr) {
  cv::Mat hsv, lo, hi;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  cv::inRange(hsv, cv::Scalar(0, 80, 20), cv::Scalar(12, 255, 255), lo);
  cv::inRange(hsv, cv::Scalar(168, 80, 20), cv::Scalar(179, 255, 255), hi);
  cv::Mat mask = lo | hi;
  const cv::Moments m = cv::moments(mask, true);
  Blob b;
  b.area = m.m00;
  if (m.m00 > 0) {
    b.u = m.m10 / m.m00;
    b.v = m.m01 / m.m00;
    b.box = cv::boundingRect(mask);
  }
  return b;
}

/// Centre of the silhouette ellipse of a sphere (centre c, radius r, optical
/// frame) in normalized undistorted coordinates: the centre of the conic
/// m^T Q m = 0, Q = c c^T - (|c|^2 - r^2) I, m = (x, y, 1).
Eigen::Vector2d conic_centre(const Eigen::Vector3d& c, double r) {
  const Eigen::Matrix3d Q = c * c.transpose() - (c.squaredNorm() - r * r) * Eigen::Matrix3d::Identity();
  return Q.topLeftCorner<2, 2>().ldlt().solve(-Q.topRightCorner<2, 1>());
}

/// The area centroid of the exact silhouette in the distorted image: 4 x 4
/// samples per pixel over `box`, each undistorted by cv::undistortPoints and
/// tested against the cone |m x c|^2 < r^2 |m|^2 (m = (x, y, 1), in front).
Eigen::Vector2d supersampled_centroid(const CameraIntrinsics& in, const Eigen::Vector3d& c, double r, const cv::Rect& box) {
  const cv::Mat K = (cv::Mat_<double>(3, 3) << in.fx_px, 0, in.cx_px, 0, in.fy_px, in.cy_px, 0, 0, 1);
  const cv::Mat D = (cv::Mat_<double>(1, 5) << in.dist[0], in.dist[1], in.dist[2], in.dist[3], in.dist[4]);
  std::vector<cv::Point2d> px, norm;
  for (int v = box.y - 2; v < box.y + box.height + 2; ++v) {
    for (int u = box.x - 2; u < box.x + box.width + 2; ++u) {
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) px.emplace_back(u - 0.375 + 0.25 * i, v - 0.375 + 0.25 * j);
      }
    }
  }
  cv::undistortPoints(px, norm, K, D, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  double su = 0, sv = 0, n = 0;
  for (size_t k = 0; k < px.size(); ++k) {
    const Eigen::Vector3d m(norm[k].x, norm[k].y, 1.0);
    if (m.dot(c) > 0 && m.cross(c).squaredNorm() < r * r * m.squaredNorm()) {
      su += px[k].x;
      sv += px[k].y;
      n += 1;
    }
  }
  return {su / n, sv / n};
}

Eigen::Vector3d in_optical(const Eigen::Isometry3d& B_T_cam, const Eigen::Vector3d& p_base) {
  return B_T_cam.inverse() * p_base;
}

cv::Point2d project_cv(const CameraIntrinsics& in, const Eigen::Vector3d& p) {
  const cv::Mat K = (cv::Mat_<double>(3, 3) << in.fx_px, 0, in.cx_px, 0, in.fy_px, in.cy_px, 0, 0, 1);
  const cv::Mat D = (cv::Mat_<double>(1, 5) << in.dist[0], in.dist[1], in.dist[2], in.dist[3], in.dist[4]);
  std::vector<cv::Point3d> obj{cv::Point3d(p.x(), p.y(), p.z())};
  std::vector<cv::Point2d> img;
  cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, img);
  return img[0];
}

/// Centroid and area of a black ball over a uniform background (the sky:
/// cameras beyond the wall): coverage a = 1 - G / G_sky per pixel, exact for
/// a surface colour of 0 whatever its shading.
struct Coverage {
  double u = 0, v = 0, area = 0;
};
Coverage black_ball_coverage(const cv::Mat& bgr) {
  const double sky = bgr.at<cv::Vec3b>(0, 0)[1];
  Coverage c;
  for (int v = 0; v < bgr.rows; ++v) {
    for (int u = 0; u < bgr.cols; ++u) {
      const double a = std::clamp(1.0 - bgr.at<cv::Vec3b>(v, u)[1] / sky, 0.0, 1.0);
      c.u += a * u;
      c.v += a * v;
      c.area += a;
    }
  }
  c.u /= c.area;
  c.v /= c.area;
  return c;
}

/// Ball positions: distance d along the left camera's axis, `off` (right, down) as tangents of the angle.
Eigen::Vector3d ahead_of_left(const Eigen::Vector3d& mid, double d, const Eigen::Vector2d& off) {
  return mid + Eigen::Vector3d(d, 0.5 * kBaselineM - off.x() * d, -off.y() * d);
}

StereoCalibration distorted_calibration() {
  StereoCalibration cal = gaze::default_stereo_calibration();
  cal.left.dist = {-0.25, 0.09, 0.0012, -0.0008, 0.0};
  cal.left.cx_px = 322.4;
  cal.left.cy_px = 236.1;
  cal.right.dist = {-0.18, 0.03, -0.0005, 0.0010, 0.0};
  return cal;
}

const std::array<Eigen::Vector2d, 3> kOffsets{Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(0.2, -0.1),
                                              Eigen::Vector2d(-0.4, 0.25)};

// (a) Geometry of the silhouette: the coverage centroid and area of a black
// ball against the silhouette conic (no distortion: centre and area pi a b
// of the ellipse) at 0.5 .. 2.8 m (radius 30 .. 5 px) and up to 0.47 rad off the axis.
TEST(StereoRenderer, SilhouetteCentroidAndAreaWithoutDistortion) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  StereoRenderer r(cal, clean_params());
  cv::Mat left, right;
  const Eigen::Vector3d mid(4.0, 0.0, 0.0);  // beyond the wall at 3 m: uniform sky
  const StereoPoses poses = parallel_poses(mid);
  for (double d : {0.5, 1.0, 2.0, 2.8}) {
    for (const Eigen::Vector2d& off : kOffsets) {
      RenderInstant in = one_ball(poses, ahead_of_left(mid, d, off));
      in.balls[0].bgr = {0, 0, 0};
      ASSERT_TRUE(r.render(&in, 1, left, right));
      const Coverage cv = black_ball_coverage(left);
      const Eigen::Vector3d c = in_optical(poses.T_base_left, in.balls[0].centre_m);
      const Eigen::Vector2d e = conic_centre(c, 0.03);
      EXPECT_NEAR(cv.u, cal.left.fx_px * e.x() + cal.left.cx_px, 0.03) << "d=" << d << " off=" << off.transpose();
      EXPECT_NEAR(cv.v, cal.left.fy_px * e.y() + cal.left.cy_px, 0.03) << "d=" << d << " off=" << off.transpose();
      // Ellipse area pi a b = pi |det Q| / det(Q22)^(3/2), Q22 the top-left block.
      const Eigen::Matrix3d Q = c * c.transpose() - (c.squaredNorm() - 0.0009) * Eigen::Matrix3d::Identity();
      const double area_norm = M_PI * std::abs(Q.determinant()) / std::pow(Q.topLeftCorner<2, 2>().determinant(), 1.5);
      EXPECT_NEAR(cv.area / (area_norm * cal.left.fx_px * cal.left.fy_px), 1.0, 0.01) << "d=" << d;
    }
  }
}

// (a) The same through the distortion: against the exact silhouette's
// centroid supersampled through cv::undistortPoints.
TEST(StereoRenderer, SilhouetteCentroidWithDistortion) {
  const StereoCalibration cal = distorted_calibration();
  StereoRenderer r(cal, clean_params());
  cv::Mat left, right;
  const Eigen::Vector3d mid(4.0, 0.0, 0.0);
  const StereoPoses poses = parallel_poses(mid);
  for (double d : {0.6, 1.2, 2.5}) {
    for (const Eigen::Vector2d& off : kOffsets) {
      RenderInstant in = one_ball(poses, ahead_of_left(mid, d, off));
      in.balls[0].bgr = {0, 0, 0};
      ASSERT_TRUE(r.render(&in, 1, left, right));
      const Coverage cv = black_ball_coverage(left);
      const Eigen::Vector3d c = in_optical(poses.T_base_left, in.balls[0].centre_m);
      const cv::Rect box(static_cast<int>(cv.u) - 40, static_cast<int>(cv.v) - 40, 80, 80);
      const Eigen::Vector2d ref = supersampled_centroid(cal.left, c, 0.03, box & cv::Rect(0, 0, 640, 480));
      EXPECT_NEAR(cv.u, ref.x(), 0.03) << "d=" << d << " off=" << off.transpose();
      EXPECT_NEAR(cv.v, ref.y(), 0.03) << "d=" << d << " off=" << off.transpose();
    }
  }
}

// (a) What the detector sees: the red mask's centroid (cvtColor, inRange,
// moments) on the textured wall against project(centre) / cv::projectPoints
// of the centre within 0.3 px. Off the axis the silhouette's centroid is not
// the centre's projection (up to 0.4 px for a 30 px ball at 0.5 m 0.47 rad
// off; plus the distortion's curvature over the blob): those cases are
// compared with the conic's centre / the supersampled centroid instead.
TEST(StereoRenderer, ColourMaskCentroidMatchesTheProjection) {
  for (const bool distorted : {false, true}) {
    const StereoCalibration cal = distorted ? distorted_calibration() : gaze::default_stereo_calibration();
    StereoRenderer r(cal, clean_params());
    cv::Mat left, right;
    const StereoPoses poses = parallel_poses();
    for (double d : {0.5, 1.0, 2.0, 2.8}) {
      for (const Eigen::Vector2d& off : kOffsets) {
        const RenderInstant in = one_ball(poses, ahead_of_left(Eigen::Vector3d::Zero(), d, off));
        ASSERT_TRUE(r.render(&in, 1, left, right));
        const Blob b = red_blob(left);
        ASSERT_GT(b.area, 50.0) << "d=" << d;
        const Eigen::Vector3d c = in_optical(poses.T_base_left, in.balls[0].centre_m);
        const cv::Point2d p = project_cv(cal.left, c);
        const Eigen::Vector2d pc = cal.left.project(c);
        EXPECT_LT(std::hypot(p.x - pc.x(), p.y - pc.y()), 1e-6);  // the core's projection is OpenCV's
        Eigen::Vector2d ref(p.x, p.y);
        if (!off.isZero() && d < 1.5) {
          if (distorted) {
            ref = supersampled_centroid(cal.left, c, 0.03, b.box);
          } else {
            const Eigen::Vector2d e = conic_centre(c, 0.03);
            ref = Eigen::Vector2d(cal.left.fx_px * e.x() + cal.left.cx_px, cal.left.fy_px * e.y() + cal.left.cy_px);
          }
        }
        EXPECT_NEAR(b.u, ref.x(), 0.3) << "distorted=" << distorted << " d=" << d << " off=" << off.transpose();
        EXPECT_NEAR(b.v, ref.y(), 0.3) << "distorted=" << distorted << " d=" << d << " off=" << off.transpose();
        if (distorted && !off.isZero()) {  // the distortion is really applied: the pinhole is pixels off
          EXPECT_GT(std::hypot(b.u - (cal.left.fx_px * c.x() / c.z() + cal.left.cx_px),
                               b.v - (cal.left.fy_px * c.y() / c.z() + cal.left.cy_px)),
                    1.0);
        }
      }
    }
  }
}

// (b) Disparity: the same ball, mid-way between the cameras at depth z,
// lies at u_left - u_right = f b / z on the same row.
TEST(StereoRenderer, RightImageShiftedByTheDisparity) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  StereoRenderer r(cal, clean_params());
  cv::Mat left, right;
  for (double z : {0.6, 1.0, 1.7, 2.6}) {
    const RenderInstant in = one_ball(parallel_poses(), Eigen::Vector3d(z, 0.0, 0.02));
    ASSERT_TRUE(r.render(&in, 1, left, right));
    const Blob bl = red_blob(left), br = red_blob(right);
    ASSERT_GT(bl.area, 30.0);
    ASSERT_GT(br.area, 30.0);
    EXPECT_NEAR(bl.u - br.u, cal.left.fx_px * kBaselineM / z, 0.3) << "z=" << z;
    EXPECT_NEAR(bl.v, br.v, 0.1) << "z=" << z;
    EXPECT_NEAR(bl.u - cal.left.cx_px, cal.left.cx_px - br.u, 0.2) << "z=" << z;  // symmetric
  }
}

// (c) Motion blur: a ball crossing the image during the exposure leaves a
// smear as long as its motion plus its diameter, centred on its mean position.
TEST(StereoRenderer, MotionBlurSmearMatchesTheMotion) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  StereoRenderer r(cal, clean_params());
  cv::Mat left, right;
  const StereoPoses poses = parallel_poses();
  cv::Mat wall_l, wall_r;
  const double x = 1.5, radius = 0.03;
  const double y0 = 0.5 * kBaselineM + 0.10, y1 = 0.5 * kBaselineM - 0.10;  // left to right across the left image
  for (int n : {1, 4, 8}) {
    std::array<RenderInstant, StereoRenderer::kMaxSamples> in{};
    for (int s = 0; s < n; ++s) {
      const double a = n == 1 ? 0.5 : static_cast<double>(s) / (n - 1);
      in[static_cast<size_t>(s)] = one_ball(poses, Eigen::Vector3d(x, n == 1 ? 0.5 * kBaselineM : y0 + a * (y1 - y0), 0.0), radius);
    }
    ASSERT_TRUE(r.render(in.data(), n, left, right));
    // The smear is faint (each instant 1/n of the exposure): the mask is "differs from the bare wall".
    RenderInstant bare;
    bare.poses = poses;
    ASSERT_TRUE(r.render(&bare, 1, wall_l, wall_r));
    cv::Mat diff, gray, mask;
    cv::absdiff(left, wall_l, diff);
    cv::transform(diff, gray, cv::Matx13f(1, 1, 1));  // L1 over the channels (saturated at 255)
    cv::threshold(gray, mask, 20, 255, cv::THRESH_BINARY);
    const cv::Moments mo = cv::moments(mask, true);
    Blob b;
    b.box = cv::boundingRect(mask);
    b.u = mo.m10 / mo.m00;
    const double diameter_px = 2.0 * cal.left.fx_px * radius / std::sqrt(x * x - radius * radius);
    const double motion_px = n == 1 ? 0.0 : cal.left.fx_px * (y0 - y1) / x;
    EXPECT_NEAR(b.box.width, motion_px + diameter_px, 2.0) << "n=" << n;
    EXPECT_NEAR(b.box.height, diameter_px, 2.0) << "n=" << n;
    EXPECT_NEAR(b.u, cal.left.cx_px, 0.5) << "n=" << n;  // the samples are symmetric about the axis
    // The smear is fainter than the still ball: its middle is a blend with the wall.
    if (n == 8) {
      const cv::Vec3b mid = left.at<cv::Vec3b>(static_cast<int>(std::lround(cal.left.cy_px)),
                                               static_cast<int>(std::lround(cal.left.cx_px)));
      EXPECT_GT(mid[1], 60) << "green of a pixel covered 1/4 of the exposure";
    }
  }
}

// (c) Motion blur from the head: a still ball, the cameras turning 0.12 rad
// about B's z during the exposure: the smear spans the ball's projections at
// the first and last instants (CameraIntrinsics::project in each instant's
// camera) plus its diameter, in both images.
TEST(StereoRenderer, MotionBlurFromTheTurningHead) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  StereoRenderer r(cal, clean_params());
  constexpr int n = 8;
  const Eigen::Vector3d ball(1.5, 0.0, 0.05);
  std::array<RenderInstant, n> in{};
  for (int s = 0; s < n; ++s) {
    const double yaw = -0.06 + 0.12 * s / (n - 1);
    StereoPoses p = parallel_poses();
    const Eigen::Isometry3d turn(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
    p.T_base_left = turn * p.T_base_left;
    p.T_base_right = turn * p.T_base_right;
    in[static_cast<size_t>(s)] = one_ball(p, ball);
  }
  cv::Mat left, right, wall_l, wall_r;
  ASSERT_TRUE(r.render(in.data(), n, left, right));
  // The bare wall at the middle pose, as the renderer draws it under the smear.
  std::array<RenderInstant, n> bare = in;
  for (auto& b : bare) b.n_balls = 0;
  ASSERT_TRUE(r.render(bare.data(), n, wall_l, wall_r));
  for (int k = 0; k < 2; ++k) {
    const cv::Mat& img = k == 0 ? left : right;
    const cv::Mat& wall = k == 0 ? wall_l : wall_r;
    const CameraIntrinsics& intr = k == 0 ? cal.left : cal.right;
    const auto pose = [&](int s) { return k == 0 ? in[static_cast<size_t>(s)].poses.T_base_left : in[static_cast<size_t>(s)].poses.T_base_right; };
    const Eigen::Vector2d first = intr.project(in_optical(pose(0), ball));
    const Eigen::Vector2d last = intr.project(in_optical(pose(n - 1), ball));
    const double diameter_px = 2.0 * intr.fx_px * 0.03 / in_optical(pose(0), ball).norm();
    cv::Mat diff, gray, mask;
    cv::absdiff(img, wall, diff);
    cv::transform(diff, gray, cv::Matx13f(1, 1, 1));
    cv::threshold(gray, mask, 20, 255, cv::THRESH_BINARY);
    const cv::Rect box = cv::boundingRect(mask);
    EXPECT_GT(std::abs(first.x() - last.x()), 50.0);  // the head's motion dominates
    EXPECT_NEAR(box.width, std::abs(first.x() - last.x()) + diameter_px, 2.0) << "camera " << k;
    EXPECT_NEAR(box.x + 0.5 * (box.width - 1), 0.5 * (first.x() + last.x()), 1.0) << "camera " << k;
  }
}

// (d) Noise: the noisy image minus the noise-free one (same seed: the same
// wall) has the configured standard deviation and zero mean.
TEST(StereoRenderer, NoiseSigmaAsConfigured) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  for (double sigma : {2.0, 5.0}) {
    RenderParams p = clean_params();
    StereoRenderer clean(cal, p);
    p.noise_sigma_dn = sigma;
    StereoRenderer noisy(cal, p);
    const RenderInstant in = one_ball(parallel_poses(), Eigen::Vector3d(1.0, 0.0, 0.0));
    cv::Mat cl, cr, nl, nr;
    ASSERT_TRUE(clean.render(&in, 1, cl, cr));
    for (int frame = 0; frame < 3; ++frame) {
      ASSERT_TRUE(noisy.render(&in, 1, nl, nr));
      for (const auto& [a, b] : {std::pair{&cl, &nl}, std::pair{&cr, &nr}}) {
        double sum = 0, sum2 = 0;
        long count = 0;
        for (int v = 0; v < a->rows; ++v) {
          const uint8_t* pa = a->ptr<uint8_t>(v);
          const uint8_t* pb = b->ptr<uint8_t>(v);
          for (int i = 0; i < a->cols * 3; ++i) {
            if (pa[i] < 3 * sigma + 1 || pa[i] > 254 - 3 * sigma) continue;  // away from saturation
            const double dlt = static_cast<double>(pb[i]) - pa[i];
            sum += dlt;
            sum2 += dlt * dlt;
            ++count;
          }
        }
        ASSERT_GT(count, 100000);
        const double mean = sum / static_cast<double>(count);
        const double sd = std::sqrt(sum2 / static_cast<double>(count) - mean * mean);
        EXPECT_NEAR(sd, sigma, 0.1 * sigma) << "sigma=" << sigma << " frame " << frame;
        EXPECT_NEAR(mean, 0.0, 0.05);
      }
    }
  }
}

// (e) The same seed and the same calls give the same images; another seed
// another wall; consecutive frames other noise.
TEST(StereoRenderer, DeterministicWithTheSeed) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  RenderParams p;
  p.noise_sigma_dn = 2.0;
  StereoRenderer a(cal, p), b(cal, p);
  p.seed = 2;
  StereoRenderer c(cal, p);
  const RenderInstant in = one_ball(parallel_poses(), Eigen::Vector3d(1.2, 0.1, -0.05));
  cv::Mat al, ar, bl, br, cl, cr, prev;
  for (int frame = 0; frame < 3; ++frame) {
    ASSERT_TRUE(a.render(&in, 1, al, ar));
    ASSERT_TRUE(b.render(&in, 1, bl, br));
    ASSERT_TRUE(c.render(&in, 1, cl, cr));
    EXPECT_EQ(cv::norm(al, bl, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(ar, br, cv::NORM_INF), 0.0);
    EXPECT_GT(cv::norm(al, cl, cv::NORM_L1) / static_cast<double>(al.total()), 10.0) << "another seed, another wall";
    if (!prev.empty()) {
      EXPECT_GT(cv::norm(al, prev, cv::NORM_INF), 0.0) << "new noise each frame";
    }
    al.copyTo(prev);
  }
}

// (f) The wall never falls in the detector's default colour boxes (red
// 170..10, green 40..80, blue 100..130, S >= 120, V >= 70), noise included,
// from several head postures; and it is textured.
TEST(StereoRenderer, BackgroundOutsideTheDetectorColourBoxes) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  for (uint64_t seed : {1ULL, 7ULL, 12345ULL}) {
    RenderParams p;
    p.noise_sigma_dn = 2.0;
    p.seed = seed;
    StereoRenderer r(cal, p);
    cv::Mat left, right, hsv, m;
    for (const Eigen::Vector3d& rpy : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0.3, 0.6), Eigen::Vector3d(-0.1, -0.5, -0.9)}) {
      StereoPoses poses = parallel_poses();
      const Eigen::Matrix3d R = (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX())).toRotationMatrix();
      poses.T_base_left.linear() = R * poses.T_base_left.linear();
      poses.T_base_right.linear() = R * poses.T_base_right.linear();
      RenderInstant in;
      in.poses = poses;
      ASSERT_TRUE(r.render(&in, 1, left, right));
      for (const cv::Mat* img : {&left, &right}) {
        cv::cvtColor(*img, hsv, cv::COLOR_BGR2HSV);
        long hits = 0;
        for (const auto& box : {std::pair{cv::Scalar(170, 120, 70), cv::Scalar(179, 255, 255)},
                                std::pair{cv::Scalar(0, 120, 70), cv::Scalar(10, 255, 255)},
                                std::pair{cv::Scalar(40, 120, 70), cv::Scalar(80, 255, 255)},
                                std::pair{cv::Scalar(100, 120, 70), cv::Scalar(130, 255, 255)}}) {
          cv::inRange(hsv, box.first, box.second, m);
          hits += cv::countNonZero(m);
        }
        EXPECT_EQ(hits, 0) << "seed " << seed << " rpy " << rpy.transpose();
        cv::Scalar mean, sd;
        cv::meanStdDev(*img, mean, sd);
        EXPECT_GT(sd[1], 10.0) << "the wall is textured";
      }
    }
  }
}

// Occlusion: a near ball in front of a far one hides it where they overlap.
TEST(StereoRenderer, NearBallOccludesFarBall) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  StereoRenderer r(cal, clean_params());
  const StereoPoses poses = parallel_poses();
  RenderInstant in = one_ball(poses, Eigen::Vector3d(1.0, 0.5 * kBaselineM, 0.0), 0.05);  // red, near, on the axis
  in.n_balls = 2;
  in.balls[1].centre_m = Eigen::Vector3d(2.0, 0.5 * kBaselineM - 0.08, 0.0);  // green, far, partly behind
  in.balls[1].radius_m = 0.1;
  in.balls[1].bgr = {30, 200, 30};
  cv::Mat left, right;
  ASSERT_TRUE(r.render(&in, 1, left, right));
  const cv::Vec3b centre = left.at<cv::Vec3b>(240, 320);
  EXPECT_GT(centre[2], 150);  // red wins at the centre
  EXPECT_LT(centre[1], 80);
  // Listed the other way round: the same image (depth decides, not the order).
  std::swap(in.balls[0], in.balls[1]);
  cv::Mat left2, right2;
  ASSERT_TRUE(r.render(&in, 1, left2, right2));
  EXPECT_EQ(cv::norm(left, left2, cv::NORM_INF), 0.0);
  // The green ball shows to the right of the red one.
  const cv::Vec3b g = left.at<cv::Vec3b>(240, 320 + 35);
  EXPECT_GT(g[1], 100);
}

// A ball cut by the border, behind the camera, around it, huge, or with bad
// numbers: no crash, the visible part drawn.
TEST(StereoRenderer, BallsAtTheEdgesOfTheWorld) {
  StereoCalibration cal = gaze::default_stereo_calibration();
  cal.left.dist = {-0.3, 0.1, 0.0, 0.0, 0.0};
  StereoRenderer r(cal, clean_params());
  const StereoPoses poses = parallel_poses();
  cv::Mat left, right;
  // Cut by the left border of the left image.
  RenderInstant in = one_ball(poses, Eigen::Vector3d(1.0, 0.5 * kBaselineM + 0.74, 0.0), 0.05);  // distorted to u ~ 0
  ASSERT_TRUE(r.render(&in, 1, left, right));
  const Blob cut = red_blob(left);
  EXPECT_GT(cut.area, 50.0);
  EXPECT_EQ(cut.box.x, 0);
  for (const auto& [c, rad] : {std::pair{Eigen::Vector3d(-1.0, 0.0, 0.0), 0.05},   // behind
                               std::pair{Eigen::Vector3d(0.0, 0.04, 0.0), 0.2},    // around both cameras
                               std::pair{Eigen::Vector3d(0.05, 0.3, 0.0), 0.25},   // beside, reaching behind
                               std::pair{Eigen::Vector3d(0.3, 0.0, 0.0), 0.25},    // filling the view
                               std::pair{Eigen::Vector3d(NAN, 0.0, 0.0), 0.05},
                               std::pair{Eigen::Vector3d(1.0, 0.0, 0.0), -1.0},
                               std::pair{Eigen::Vector3d(1e9, 0.0, 0.0), 0.05}}) {
    in = one_ball(poses, c, rad);
    EXPECT_TRUE(r.render(&in, 1, left, right));
  }
  // Behind the wall (x = 3 m): hidden.
  in = one_ball(poses, Eigen::Vector3d(3.2, 0.5 * kBaselineM, 0.0), 0.1);
  ASSERT_TRUE(r.render(&in, 1, left, right));
  EXPECT_EQ(red_blob(left).area, 0.0);
  // Filling the view: most of the image is red.
  in = one_ball(poses, Eigen::Vector3d(0.3, 0.0, 0.0), 0.25);
  ASSERT_TRUE(r.render(&in, 1, left, right));
  EXPECT_GT(red_blob(left).area, 0.8 * static_cast<double>(left.total()));
  // Bad calls are refused, images untouched.
  in.n_balls = RenderInstant::kMaxBalls + 1;
  EXPECT_FALSE(r.render(&in, 1, left, right));
  in.n_balls = 1;
  EXPECT_FALSE(r.render(&in, 0, left, right));
  EXPECT_FALSE(r.render(&in, StereoRenderer::kMaxSamples + 1, left, right));
  EXPECT_FALSE(r.render(nullptr, 1, left, right));
  in.poses.T_base_right.translation().x() = NAN;
  EXPECT_FALSE(r.render(&in, 1, left, right));
}

TEST(StereoRenderer, BadParamsNameTheField) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  const auto message = [&](RenderParams p) {
    try {
      StereoRenderer r(cal, p);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  RenderParams p;
  p.blur_samples = 0;
  EXPECT_NE(message(p).find("blur_samples"), std::string::npos);
  p = RenderParams{};
  p.noise_sigma_dn = -1.0;
  EXPECT_NE(message(p).find("noise_sigma_dn"), std::string::npos);
  p = RenderParams{};
  p.wall_distance_m = 0.0;
  EXPECT_NE(message(p).find("wall_distance_m"), std::string::npos);
  StereoCalibration bad = cal;
  bad.right.fx_px = 0.0;
  EXPECT_THROW(StereoRenderer(bad, RenderParams{}), std::invalid_argument);
}

// No allocation per frame after the first: blur, two balls, noise, a moving head.
TEST(StereoRenderer, NoAllocationPerFrame) {
  const StereoCalibration cal = gaze::default_stereo_calibration();
  RenderParams p;
  p.noise_sigma_dn = 2.0;
  StereoRenderer r(cal, p);
  std::array<RenderInstant, 4> in{};
  for (size_t s = 0; s < in.size(); ++s) {
    in[s] = one_ball(parallel_poses(Eigen::Vector3d(0.0, 0.001 * static_cast<double>(s), 0.0)),
                     Eigen::Vector3d(1.0, 0.01 * static_cast<double>(s), 0.0));
    in[s].n_balls = 2;
    in[s].balls[1].centre_m = Eigen::Vector3d(1.5, -0.2, 0.1);
  }
  cv::Mat left, right;
  ASSERT_TRUE(r.render(in.data(), 4, left, right));
  g_news = 0;
  g_counting = true;
  for (int frame = 0; frame < 20; ++frame) {
    for (auto& i : in) i.poses.T_base_left.translation().x() += 0.001;  // the head moves: the wall is redrawn
    r.render(in.data(), 4, left, right);
    r.render(in.data(), 1, left, right);
  }
  g_counting = false;
  EXPECT_EQ(g_news.load(), 0);
}

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

// (g) StereoRig on the one-eye head (parallel cameras half a baseline either
// side of E): a ball on E's optical axis at distance d is seen at
// cx +- f (b/2) / d, on the principal row, for several postures; the pair
// is the calibrated one.
TEST(StereoRenderer, RigPosesOnTheOneEyeHeadSeeTheFixationPoint) {
  const gaze::HeadModel model = gaze::HeadModel::from_urdf_file(config_path("armar3_head_6dof.urdf"), "head_base", "camera");
  const StereoCalibration cal = gaze::default_stereo_calibration();
  const gaze::StereoRig rig(model, cal);
  StereoRenderer r(cal, clean_params());
  gaze::KinematicsData kin;
  cv::Mat left, right;
  for (const std::array<double, 6> qa : {std::array<double, 6>{0, 0, 0, 0, 0, 0},
                                         std::array<double, 6>{0.1, -0.05, 0.3, -0.1, 0.2, -0.25},
                                         std::array<double, 6>{-0.2, 0.1, -0.4, 0.15, -0.2, 0.3}}) {
    gaze::VecJ q = gaze::VecJ::Zero(model.dof());
    for (int i = 0; i < model.dof(); ++i) q(i) = qa[static_cast<size_t>(i)];
    StereoPoses poses;
    rig.poses(q, kin, poses);
    EXPECT_LT((poses.R - cal.R).norm(), 1e-9);
    EXPECT_LT((poses.T_m - cal.T_m).norm(), 1e-9);
    for (double d : {0.8, 2.0}) {
      const Eigen::Vector3d target = kin.T_base_cam * Eigen::Vector3d(d, 0.0, 0.0);
      const RenderInstant in = one_ball(poses, target);
      ASSERT_TRUE(r.render(&in, 1, left, right));
      const Blob bl = red_blob(left), br = red_blob(right);
      const double half_disparity = cal.left.fx_px * 0.5 * kBaselineM / d;
      EXPECT_NEAR(bl.u, cal.left.cx_px + half_disparity, 0.3) << "d=" << d;
      EXPECT_NEAR(br.u, cal.right.cx_px - half_disparity, 0.3) << "d=" << d;
      EXPECT_NEAR(bl.v, cal.left.cy_px, 0.3);
      EXPECT_NEAR(br.v, cal.right.cy_px, 0.3);
    }
  }
}

// (g) The two-eye head verged on a point: each eye panned so that its optical
// axis passes through it: the ball is at the principal point of both images.
TEST(StereoRenderer, RigPosesOnTheTwoEyeHeadCentreTheVergedPoint) {
  const gaze::HeadModel model = gaze::HeadModel::from_urdf_file_two_eyes(
      config_path("armar3_head_7dof.urdf"), "head_base", "eye_left_camera", "eye_right_camera");
  const StereoCalibration cal = gaze::default_stereo_calibration();
  const gaze::StereoRig rig(model, cal);
  StereoRenderer r(cal, clean_params());
  gaze::KinematicsData kin;
  cv::Mat left, right;
  for (const std::array<double, 5> qa : {std::array<double, 5>{0, 0, 0, 0, 0},
                                         std::array<double, 5>{0.1, -0.05, 0.3, -0.1, 0.2}}) {
    gaze::VecJ q = gaze::VecJ::Zero(model.dof());
    for (int i = 0; i < 5; ++i) q(i) = qa[static_cast<size_t>(i)];
    for (double d : {0.6, 1.5}) {
      q(model.main_pan_index()) = 0.0;
      q(model.second_pan_index()) = 0.0;
      gaze::forward_kinematics(model, q, kin);
      // Straight ahead of the head's mid-plane, at the eyes' height: in the left pan frame (z the pan axis).
      const Eigen::Vector3d target = kin.T_base_pan[0] * Eigen::Vector3d(d, -0.0465, 0.0);
      for (int e = 0; e < 2; ++e) {
        const Eigen::Vector3d p = kin.T_base_pan[static_cast<size_t>(e)].inverse() * target;
        q(e == 0 ? model.main_pan_index() : model.second_pan_index()) = std::atan2(p.y(), p.x());
      }
      StereoPoses poses;
      rig.poses(q, kin, poses);
      const RenderInstant in = one_ball(poses, target);
      ASSERT_TRUE(r.render(&in, 1, left, right));
      const Blob bl = red_blob(left), br = red_blob(right);
      EXPECT_NEAR(bl.u, cal.left.cx_px, 0.3) << "d=" << d;
      EXPECT_NEAR(bl.v, cal.left.cy_px, 0.3) << "d=" << d;
      EXPECT_NEAR(br.u, cal.right.cx_px, 0.3) << "d=" << d;
      EXPECT_NEAR(br.v, cal.right.cy_px, 0.3) << "d=" << d;
    }
  }
}

}  // namespace
