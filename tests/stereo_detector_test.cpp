// StereoDetector (common/vision): each pixel operation against OpenCV's own
// (cvtColor + inRange on every colour, erode/dilate, connectedComponentsWithStats,
// findContours + arcLength), the triangulation against cv::triangulatePoints, its
// covariance against Monte Carlo, and the whole detector on synthetic stereo
// pairs (tests/support/stereo_scene.hpp) against the true centre of the ball drawn.
#include "gaze/vision/detail/blob_ops.hpp"
#include "gaze/vision/stereo_detector.hpp"
#include "support/stereo_scene.hpp"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <random>
#include <string>
#include <tuple>
#include <vector>

namespace {

using gaze::StereoCalibration;
using gaze::test::Ball;
using namespace gaze::vision;

cv::Mat reference_mask(const cv::Mat& bgr, const ColourClass& c) {
  cv::Mat hsv, m1, m2;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  if (c.h_lo <= c.h_hi) {
    cv::inRange(hsv, cv::Scalar(c.h_lo, c.s_lo, c.v_lo), cv::Scalar(c.h_hi, c.s_hi, c.v_hi), m1);
    return m1;
  }
  cv::inRange(hsv, cv::Scalar(c.h_lo, c.s_lo, c.v_lo), cv::Scalar(255, c.s_hi, c.v_hi), m1);
  cv::inRange(hsv, cv::Scalar(0, c.s_lo, c.v_lo), cv::Scalar(c.h_hi, c.s_hi, c.v_hi), m2);
  return m1 | m2;
}

// ---------------------------------------------------------------- pixel operations

TEST(StereoDetectorOps, HsvAndThresholdMatchOpenCvOnEveryColour) {
  cv::Mat all(4096, 4096, CV_8UC3);
  for (int i = 0; i < (1 << 24); ++i) {
    all.at<cv::Vec3b>(i >> 12, i & 4095) = cv::Vec3b(static_cast<uint8_t>(i & 255), static_cast<uint8_t>((i >> 8) & 255),
                                                       static_cast<uint8_t>(i >> 16));
  }
  cv::Mat hsv;
  cv::cvtColor(all, hsv, cv::COLOR_BGR2HSV);
  long mismatches = 0;
  for (int i = 0; i < (1 << 24); ++i) {
    const cv::Vec3b p = all.at<cv::Vec3b>(i >> 12, i & 4095), q = hsv.at<cv::Vec3b>(i >> 12, i & 4095);
    int h = 0, s = 0, v = 0;
    detail::bgr_to_hsv(p[0], p[1], p[2], h, s, v);
    if (h != q[0] || s != q[1] || v != q[2]) ++mismatches;
  }
  EXPECT_EQ(mismatches, 0);
  cv::Mat mask(all.size(), CV_8UC1);
  for (const ColourClass& c : gaze::test::three_classes()) {
    detail::threshold(all, c, cv::Rect(0, 0, all.cols, all.rows), mask);
    EXPECT_EQ(cv::countNonZero(mask != reference_mask(all, c)), 0) << c.name;
    EXPECT_GT(cv::countNonZero(mask), 10000) << c.name;
  }
  // The coarse table: a superset of the exact test, and not much more.
  const std::vector<ColourClass> classes = gaze::test::three_classes();
  detail::CoarseLut lut;
  lut.init(classes.data(), 3);
  for (size_t k = 0; k < 3; ++k) {
    long missed = 0, cells = 0;
    const cv::Mat exact = reference_mask(all, classes[k]);
    for (int i = 0; i < (1 << 24); ++i) {
      const cv::Vec3b p = all.at<cv::Vec3b>(i >> 12, i & 4095);
      const bool in_lut = (lut.bits(p[0], p[1], p[2]) >> k) & 1u;
      if (exact.at<uint8_t>(i >> 12, i & 4095) != 0 && !in_lut) ++missed;
      if (in_lut && (p[0] & 7) == 0 && (p[1] & 7) == 0 && (p[2] & 7) == 0) ++cells;
    }
    EXPECT_EQ(missed, 0) << classes[k].name;
    cv::Mat with_lut(all.size(), CV_8UC1);
    detail::threshold(all, classes[k], lut, static_cast<int>(k), cv::Rect(0, 0, all.cols, all.rows), with_lut);
    EXPECT_EQ(cv::countNonZero(with_lut != exact), 0) << classes[k].name << " (with the table)";
    cv::Mat bits(all.size(), CV_8UC1), from_bits(all.size(), CV_8UC1);
    detail::exact_bits(all, classes.data(), 3, lut, cv::Rect(0, 0, all.cols, all.rows), bits);
    detail::bit_mask(bits, static_cast<int>(k), cv::Rect(0, 0, all.cols, all.rows), from_bits);
    EXPECT_EQ(cv::countNonZero(from_bits != exact), 0) << classes[k].name << " (exact bits)";
    const double exact_fraction = cv::countNonZero(exact) / static_cast<double>(1 << 24);
    EXPECT_LT(static_cast<double>(cells) / 32768.0, exact_fraction * 1.6 + 0.01) << classes[k].name << " exact " << exact_fraction;
  }
}

cv::Mat random_mask(uint32_t seed, cv::Size size = {320, 240}) {
  std::mt19937 rng(seed);
  cv::Mat m(size, CV_8UC1, cv::Scalar(0));
  std::uniform_int_distribution<int> x(0, size.width - 1), y(0, size.height - 1), r(1, 25);
  for (int i = 0; i < 30; ++i) cv::circle(m, {x(rng), y(rng)}, r(rng), cv::Scalar(255), cv::FILLED);
  for (int i = 0; i < 30; ++i) {
    cv::ellipse(m, cv::Point(x(rng), y(rng)), cv::Size(r(rng), r(rng) / 2 + 1), r(rng) * 7.0, 0, 360, cv::Scalar(255),
                cv::FILLED);
  }
  for (int i = 0; i < 2000; ++i) m.at<uint8_t>(y(rng), x(rng)) = 255;  // specks
  for (int i = 0; i < 800; ++i) m.at<uint8_t>(y(rng), x(rng)) = 0;     // holes
  return m;
}

TEST(StereoDetectorOps, MorphologyMatchesOpenCv) {
  for (int radius = 1; radius <= detail::kMaxMorphPx; ++radius) {
    const cv::Mat src = random_mask(static_cast<uint32_t>(radius));
    const cv::Mat k = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
    detail::Morph m;
    m.init(radius, src.size());
    cv::Mat mine(src.size(), CV_8UC1), ref;
    const cv::Rect whole(0, 0, src.cols, src.rows);
    m.erode(src, mine, whole);
    cv::erode(src, ref, k);
    EXPECT_EQ(cv::countNonZero(mine != ref), 0) << "erode r " << radius;
    m.dilate(src, mine, whole);
    cv::dilate(src, ref, k);
    EXPECT_EQ(cv::countNonZero(mine != ref), 0) << "dilate r " << radius;
    // A window: its outside is neutral, as cv::erode treats the border of a cropped copy.
    const cv::Rect w(37, 21, 151, 97);
    m.erode(src, mine, w);
    cv::erode(src(w).clone(), ref, k);
    EXPECT_EQ(cv::countNonZero(mine(w) != ref), 0) << "window erode r " << radius;
    m.dilate(src, mine, w);
    cv::dilate(src(w).clone(), ref, k);
    EXPECT_EQ(cv::countNonZero(mine(w) != ref), 0) << "window dilate r " << radius;
  }
}

using Stat = std::tuple<int, int, int, int, int, double, double>;

TEST(StereoDetectorOps, LabelsMatchConnectedComponentsWithStats) {
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    const cv::Mat src = random_mask(seed * 11);
    detail::Labeler lab;
    lab.init(src.size());
    const int n = lab.label(src, cv::Rect(0, 0, src.cols, src.rows));
    cv::Mat labels, stats, centroids;
    const int n_ref = cv::connectedComponentsWithStats(src, labels, stats, centroids, 8, CV_32S) - 1;
    ASSERT_EQ(n, n_ref);
    std::vector<Stat> mine, ref;
    for (int k = 1; k <= n; ++k) {
      const detail::Component& c = lab.component(k);
      mine.emplace_back(c.area, c.x0, c.y0, c.x1 - c.x0 + 1, c.y1 - c.y0 + 1, static_cast<double>(c.sum_x) / c.area,
                        static_cast<double>(c.sum_y) / c.area);
      ref.emplace_back(stats.at<int>(k, cv::CC_STAT_AREA), stats.at<int>(k, cv::CC_STAT_LEFT),
                       stats.at<int>(k, cv::CC_STAT_TOP), stats.at<int>(k, cv::CC_STAT_WIDTH),
                       stats.at<int>(k, cv::CC_STAT_HEIGHT), centroids.at<double>(k, 0), centroids.at<double>(k, 1));
      // The first pixel is the component's first in raster order.
      const int l = lab.labels().at<int32_t>(c.first_y, c.first_x);
      EXPECT_EQ(l, k);
      EXPECT_EQ(stats.at<int>(labels.at<int>(c.first_y, c.first_x), cv::CC_STAT_TOP), c.first_y);
    }
    std::sort(mine.begin(), mine.end());
    std::sort(ref.begin(), ref.end());
    for (size_t i = 0; i < mine.size(); ++i) {
      EXPECT_EQ(std::get<0>(mine[i]), std::get<0>(ref[i]));
      EXPECT_EQ(std::get<1>(mine[i]), std::get<1>(ref[i]));
      EXPECT_EQ(std::get<2>(mine[i]), std::get<2>(ref[i]));
      EXPECT_EQ(std::get<3>(mine[i]), std::get<3>(ref[i]));
      EXPECT_EQ(std::get<4>(mine[i]), std::get<4>(ref[i]));
      EXPECT_NEAR(std::get<5>(mine[i]), std::get<5>(ref[i]), 1e-9);
      EXPECT_NEAR(std::get<6>(mine[i]), std::get<6>(ref[i]), 1e-9);
    }
  }
}

TEST(StereoDetectorOps, ContourMatchesFindContoursAndArcLength) {
  const cv::Mat src = random_mask(99);
  detail::Labeler lab;
  lab.init(src.size());
  const cv::Rect whole(0, 0, src.cols, src.rows);
  const int n = lab.label(src, whole);
  int checked = 0;
  for (int k = 1; k <= n; ++k) {
    const detail::Component& c = lab.component(k);
    double perimeter = 0.0, area = 0.0;
    detail::contour_of(src, whole, c, perimeter, area);
    cv::Mat one(src.size(), CV_8UC1, cv::Scalar(0));
    for (int y = c.y0; y <= c.y1; ++y) {
      for (int x = c.x0; x <= c.x1; ++x) {
        if (src.at<uint8_t>(y, x) != 0 && lab.labels().at<int32_t>(y, x) == k) one.at<uint8_t>(y, x) = 255;
      }
    }
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(one, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    ASSERT_EQ(contours.size(), 1u);
    // cv::arcLength takes each step's square root in float: 1e-7 relative.
    EXPECT_NEAR(perimeter, cv::arcLength(contours[0], true), 1e-7 * perimeter) << "component " << k << " area " << c.area;
    EXPECT_NEAR(area, cv::contourArea(contours[0]), 1e-9) << "component " << k;
    ++checked;
  }
  EXPECT_GT(checked, 20);
}

// ---------------------------------------------------------------- triangulation

TEST(StereoDetectorTriangulation, MatchesCvTriangulatePoints) {
  for (const StereoCalibration& cal : {gaze::default_stereo_calibration(), gaze::test::distorted_rotated_calibration()}) {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> ux(-0.3, 0.3), uz(0.4, 3.0);
    std::normal_distribution<double> noise(0.0, 0.5);
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector3d p(ux(rng), ux(rng) * 0.7, uz(rng));
      const Eigen::Vector2d l = cal.left.project(p) + Eigen::Vector2d(noise(rng), noise(rng));
      const Eigen::Vector2d r = cal.right.project(cal.R * p + cal.T_m) + Eigen::Vector2d(noise(rng), noise(rng));
      Eigen::Vector3d mine;
      Eigen::Matrix3d cov;
      ASSERT_TRUE(triangulate(cal, cal.R, cal.T_m, l, r, 0.3, mine, cov));
      cv::Mat xl, xr, X;
      const std::vector<cv::Point2d> pl{{l.x(), l.y()}}, pr{{r.x(), r.y()}};
      cv::undistortPoints(pl, xl, camera_matrix(cal.left), distortion(cal.left));
      cv::undistortPoints(pr, xr, camera_matrix(cal.right), distortion(cal.right));
      cv::Mat P1 = cv::Mat::eye(3, 4, CV_64F), P2(3, 4, CV_64F);
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) P2.at<double>(a, b) = cal.R(a, b);
        P2.at<double>(a, 3) = cal.T_m(a);
      }
      cv::triangulatePoints(P1, P2, xl, xr, X);
      const Eigen::Vector3d ref(X.at<double>(0) / X.at<double>(3), X.at<double>(1) / X.at<double>(3),
                                X.at<double>(2) / X.at<double>(3));
      // cv::undistortPoints stops after 5 iterations by default, ours at convergence: 1e-6 relative.
      EXPECT_LT((mine - ref).norm(), 1e-6 * ref.norm() + 1e-9) << i;
      // Noise-free pixels give the point itself.
      ASSERT_TRUE(triangulate(cal, cal.R, cal.T_m, cal.left.project(p), cal.right.project(cal.R * p + cal.T_m), 0.3,
                              mine, cov));
      EXPECT_LT((mine - p).norm(), 1e-9) << i;
    }
  }
}

TEST(StereoDetectorTriangulation, CovarianceMatchesMonteCarlo) {
  constexpr double sigma = 0.3;
  constexpr int kSamples = 20000;
  for (const StereoCalibration& cal : {gaze::default_stereo_calibration(), gaze::test::distorted_rotated_calibration()}) {
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.05, -0.03, 0.8), Eigen::Vector3d(-0.2, 0.1, 2.0)}) {
      const Eigen::Vector2d l = cal.left.project(p), r = cal.right.project(cal.R * p + cal.T_m);
      Eigen::Vector3d p0;
      Eigen::Matrix3d cov;
      ASSERT_TRUE(triangulate(cal, cal.R, cal.T_m, l, r, sigma, p0, cov));
      // Independent path: perturbed pixels through cv::undistortPoints + cv::triangulatePoints.
      std::mt19937 rng(17);
      std::normal_distribution<double> n(0.0, sigma);
      cv::Mat pl(1, kSamples, CV_64FC2), pr(1, kSamples, CV_64FC2);
      for (int i = 0; i < kSamples; ++i) {
        pl.at<cv::Vec2d>(i) = cv::Vec2d(l.x() + n(rng), l.y() + n(rng));
        pr.at<cv::Vec2d>(i) = cv::Vec2d(r.x() + n(rng), r.y() + n(rng));
      }
      cv::Mat xl, xr, X;
      const auto crit = cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-14);
      cv::undistortPoints(pl, xl, camera_matrix(cal.left), distortion(cal.left), cv::noArray(), cv::noArray(), crit);
      cv::undistortPoints(pr, xr, camera_matrix(cal.right), distortion(cal.right), cv::noArray(), cv::noArray(), crit);
      cv::Mat P1 = cv::Mat::eye(3, 4, CV_64F), P2(3, 4, CV_64F);
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) P2.at<double>(a, b) = cal.R(a, b);
        P2.at<double>(a, 3) = cal.T_m(a);
      }
      cv::triangulatePoints(P1, P2, xl, xr, X);
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      std::vector<Eigen::Vector3d> pts(kSamples);
      for (int i = 0; i < kSamples; ++i) {
        const double w = X.at<double>(3, i);
        pts[static_cast<size_t>(i)] = Eigen::Vector3d(X.at<double>(0, i) / w, X.at<double>(1, i) / w, X.at<double>(2, i) / w);
        mean += pts[static_cast<size_t>(i)] / kSamples;
      }
      Eigen::Matrix3d emp = Eigen::Matrix3d::Zero();
      for (const auto& q : pts) emp += (q - mean) * (q - mean).transpose() / (kSamples - 1);
      for (int a = 0; a < 3; ++a) {
        // 20000 samples: the sigma estimate's own spread is 0.5 %.
        EXPECT_NEAR(std::sqrt(emp(a, a)), std::sqrt(cov(a, a)), 0.03 * std::sqrt(cov(a, a)))
            << "axis " << a << " at " << p.transpose();
      }
      std::printf("  at %.2f %.2f %.2f: sigma model %.3f %.3f %.3f mm, Monte Carlo %.3f %.3f %.3f mm, |emp - model| / |model| %.3f\n",
                  p.x(), p.y(), p.z(), 1e3 * std::sqrt(cov(0, 0)), 1e3 * std::sqrt(cov(1, 1)), 1e3 * std::sqrt(cov(2, 2)),
                  1e3 * std::sqrt(emp(0, 0)), 1e3 * std::sqrt(emp(1, 1)), 1e3 * std::sqrt(emp(2, 2)),
                  (emp - cov).norm() / cov.norm());
      // The whole matrix (correlations: depth with lateral) within 5 % (Frobenius).
      EXPECT_LT((emp - cov).norm(), 0.05 * cov.norm()) << "emp\n" << emp << "\nmodel\n" << cov;
      // Sanity of the scale: depth sigma about Z^2 / (f b) * sigma * sqrt(2).
      const double z_sigma = p.z() * p.z() / (500.0 * 0.093) * sigma * std::sqrt(2.0);
      EXPECT_NEAR(std::sqrt(cov(2, 2)), z_sigma, 0.25 * z_sigma);
    }
  }
}

// ---------------------------------------------------------------- the detector on synthetic pairs

/// The bound on the triangulated error for a ball of radius r_px ~ 10..20 px:
/// the mask centroid is within ~0.1 px of the silhouette's centroid (binary
/// pixels on a disc of >= 300 px, edge noise ~ perimeter^0.5 / area), and the
/// silhouette's centroid is off the projected centre by f (rho/Z)^2 tan(theta)
/// <= 0.1 px for these scenes (rho/Z <= 0.04, theta <= 0.3 rad): 0.25 px per
/// axis per image is the budget, so the depth error is at most
/// Z^2 / (f b) * 0.5 px (disparity error of two 0.25 px errors) and the
/// lateral error Z / f * 0.25 px plus the depth error's share along the ray.
double error_bound_m(const Eigen::Vector3d& p, const StereoCalibration& cal) {
  const double z = p.z();
  const double depth = z * z / (cal.left.fx_px * cal.baseline_m()) * 0.5;
  return depth * p.norm() / z + z / cal.left.fx_px * 0.25;
}

class StereoDetectorScenes : public ::testing::TestWithParam<int> {
 protected:
  StereoCalibration cal() const {
    return GetParam() == 0 ? gaze::default_stereo_calibration() : gaze::test::distorted_rotated_calibration();
  }
};

TEST_P(StereoDetectorScenes, FindsTheBallAtItsTrueCentre) {
  const StereoCalibration c = cal();
  DetectorParams params;
  StereoDetector det(c, params);
  const std::vector<Eigen::Vector3d> centres = {{0.03, -0.02, 0.9}, {-0.15, 0.08, 1.2}, {0.2, 0.1, 0.7},
                                                {0.0, 0.0, 1.8},    {-0.1, -0.1, 0.6}};
  for (size_t i = 0; i < centres.size(); ++i) {
    cv::Mat l, r;
    gaze::test::render_pair(c, {Ball{centres[i], 0.03, gaze::test::red()}}, static_cast<uint32_t>(10 + i), l, r);
    det.reset();
    StereoPoint pt;
    ASSERT_EQ(det.detect(l, r, &pt, 1), 1) << i << " " << to_string(det.last_reject(0));
    const double err = (pt.p_left_m - centres[i]).norm(), bound = error_bound_m(centres[i], c);
    EXPECT_LT(err, bound) << "ball " << i << " at " << centres[i].transpose() << " found " << pt.p_left_m.transpose();
    EXPECT_LT((pt.uv_left_px - c.left.project(centres[i])).norm(), 0.35) << i;
    EXPECT_LT(pt.epipolar_px, 0.5) << i;
    EXPECT_FALSE(pt.roi);
    EXPECT_EQ(pt.target_id, 0u);
    // The covariance is the propagated one (positive, depth the largest).
    EXPECT_GT(pt.cov_left_m2(2, 2), pt.cov_left_m2(0, 0));
    EXPECT_GT(pt.cov_left_m2.determinant(), 0.0);
    std::printf("  ball %zu at %.3f %.3f %.3f: error %.2f mm (bound %.2f mm), epipolar %.3f px\n", i, centres[i].x(),
                centres[i].y(), centres[i].z(), err * 1e3, bound * 1e3, pt.epipolar_px);
  }
  EXPECT_EQ(det.counters().points, centres.size());
}

TEST_P(StereoDetectorScenes, ThreeClassesAsThreeTargetIds) {
  const StereoCalibration c = cal();
  DetectorParams params;
  params.classes = gaze::test::three_classes();
  StereoDetector det(c, params);
  const std::vector<Ball> balls = {Ball{{-0.12, 0.02, 1.0}, 0.03, gaze::test::red()},
                                   Ball{{0.05, -0.06, 0.9}, 0.025, gaze::test::green()},
                                   Ball{{0.16, 0.07, 1.1}, 0.035, gaze::test::blue()}};
  cv::Mat l, r;
  gaze::test::render_pair(c, balls, 3, l, r);
  std::array<StereoPoint, 3> pts;
  for (int frame = 0; frame < 3; ++frame) {  // full search, then the ROI
    ASSERT_EQ(det.detect(l, r, pts.data(), 3), 3);
    for (size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(pts[k].target_id, k);
      EXPECT_LT((pts[k].p_left_m - balls[k].centre_left_m).norm(), error_bound_m(balls[k].centre_left_m, c))
          << "class " << k << " found " << pts[k].p_left_m.transpose();
      EXPECT_EQ(pts[k].roi, frame > 0);
    }
  }
  EXPECT_EQ(det.counters().full_searches, 3u);
  EXPECT_EQ(det.counters().roi_hits, 6u);
}

INSTANTIATE_TEST_SUITE_P(Calibrations, StereoDetectorScenes, ::testing::Values(0, 1),
                         [](const ::testing::TestParamInfo<int>& i) { return i.param == 0 ? "Default" : "DistortedRotated"; });

/// The detector's centroid against OpenCV's pipeline on the full frame
/// (cvtColor, inRange, morphologyEx open then close, connectedComponentsWithStats).
Eigen::Vector2d reference_centroid(const cv::Mat& bgr, const DetectorParams& p, const Eigen::Vector2d& near) {
  cv::Mat m = reference_mask(bgr, p.classes[0]);
  if (p.open_px > 0) {
    cv::morphologyEx(m, m, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * p.open_px + 1, 2 * p.open_px + 1)));
  }
  if (p.close_px > 0) {
    cv::morphologyEx(m, m, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * p.close_px + 1, 2 * p.close_px + 1)));
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(m, labels, stats, centroids, 8, CV_32S);
  Eigen::Vector2d best(1e9, 1e9);
  for (int k = 1; k < n; ++k) {
    const Eigen::Vector2d c(centroids.at<double>(k, 0), centroids.at<double>(k, 1));
    if (stats.at<int>(k, cv::CC_STAT_AREA) >= p.min_area_px && (c - near).norm() < (best - near).norm()) best = c;
  }
  return best;
}

TEST(StereoDetector, RoiGivesTheSamePointAsTheFullFrame) {
  const StereoCalibration c = gaze::test::distorted_rotated_calibration();
  for (int close_px : {0, 2, 4}) {
    DetectorParams params;
    params.close_px = close_px;
    params.roi_half_px = 8;  // smaller than the ball: the window must grow to hold it
    StereoDetector det(c, params);
    const Eigen::Vector3d centre(0.04, 0.03, 0.8);
    cv::Mat l, r;
    gaze::test::render_pair(c, {Ball{centre, 0.04, gaze::test::red()}}, 21, l, r);
    StereoPoint full, roi, predicted;
    ASSERT_EQ(det.detect(l, r, &full, 1), 1);
    ASSERT_EQ(det.detect(l, r, &roi, 1), 1);
    det.reset();
    det.set_prediction(0, centre + Eigen::Vector3d(0.01, -0.01, 0.05));  // from the controller: off by a little
    ASSERT_EQ(det.detect(l, r, &predicted, 1), 1) << to_string(det.last_reject(0));
    EXPECT_FALSE(full.roi);
    EXPECT_TRUE(roi.roi);
    EXPECT_TRUE(predicted.roi);
    EXPECT_EQ(full.uv_left_px, roi.uv_left_px);
    EXPECT_EQ(full.uv_right_px, roi.uv_right_px);
    EXPECT_EQ(full.uv_left_px, predicted.uv_left_px);
    EXPECT_EQ(full.p_left_m, roi.p_left_m);
    EXPECT_EQ(full.area_left_px, roi.area_left_px);
    // Both equal OpenCV's own pipeline on the full frame.
    const Eigen::Vector2d ref_l = reference_centroid(l, params, c.left.project(centre));
    const Eigen::Vector2d ref_r = reference_centroid(r, params, c.right.project(c.R * centre + c.T_m));
    EXPECT_LT((full.uv_left_px - ref_l).norm(), 1e-9) << "close " << close_px;
    EXPECT_LT((full.uv_right_px - ref_r).norm(), 1e-9) << "close " << close_px;
    EXPECT_EQ(det.counters().roi_hits, 2u);
    EXPECT_EQ(det.counters().full_searches, 1u);
  }
}

TEST(StereoDetector, FollowsAMovingBallInTheRoiWithItsOwnPrediction) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  DetectorParams params;
  params.roi_half_px = 16;
  StereoDetector det(c, params);
  // 0.02 m per frame at 1 m: 10 px per frame, more than a fixed ROI around the last point would allow for.
  for (int f = 0; f < 30; ++f) {
    const Eigen::Vector3d centre(-0.3 + 0.02 * f, 0.05 - 0.004 * f, 1.0);
    cv::Mat l, r;
    gaze::test::render_pair(c, {Ball{centre, 0.02, gaze::test::red()}}, static_cast<uint32_t>(100 + f), l, r);
    StereoPoint pt;
    ASSERT_EQ(det.detect(l, r, &pt, 1), 1) << f;
    EXPECT_LT((pt.p_left_m - centre).norm(), error_bound_m(centre, c)) << f;
    EXPECT_EQ(pt.roi, f > 0) << f;
  }
  EXPECT_EQ(det.counters().full_searches, 1u);
}

TEST(StereoDetector, ConstantVelocityPredictionFindsAFastBallThatTheLastPositionWouldMiss) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  DetectorParams params;
  params.roi_half_px = 8;  // window half-size 8 + 2 r = 28 px around the prediction
  StereoDetector det(c, params);
  // 0.12 m per frame at 1 m: 60 px per frame, the ball 10 px in radius.
  std::vector<bool> found, roi;
  for (int f = 0; f < 8; ++f) {
    const Eigen::Vector3d centre(-0.45 + 0.12 * f, 0.0, 1.0);
    cv::Mat l, r;
    gaze::test::render_pair(c, {Ball{centre, 0.02, gaze::test::red()}}, static_cast<uint32_t>(200 + f), l, r);
    StereoPoint pt;
    found.push_back(det.detect(l, r, &pt, 1) == 1);
    roi.push_back(pt.roi);
    if (found.back()) {
      EXPECT_LT((pt.p_left_m - centre).norm(), error_bound_m(centre, c)) << f;
    }
  }
  // 0: full search; 1, 2: one detection only, the window at the last position
  // misses; 3: lost for lost_after_frames (2), full search; 4..7: the velocity
  // from frames 0 and 3 puts the window on the ball.
  EXPECT_EQ(found, (std::vector<bool>{true, false, false, true, true, true, true, true}));
  EXPECT_EQ(roi, (std::vector<bool>{false, false, false, false, true, true, true, true}));
  EXPECT_EQ(det.counters().full_searches, 2u);
}

TEST(StereoDetector, FullSearchAfterLostForLostAfterFrames) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  DetectorParams params;
  params.lost_after_frames = 3;
  StereoDetector det(c, params);
  cv::Mat l, r, el, er;
  gaze::test::render_pair(c, {Ball{{-0.2, 0.0, 1.0}, 0.03, gaze::test::red()}}, 1, l, r);
  gaze::test::render_pair(c, {}, 2, el, er);
  StereoPoint pt;
  ASSERT_EQ(det.detect(l, r, &pt, 1), 1);
  EXPECT_EQ(det.counters().full_searches, 1u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(det.detect(el, er, &pt, 1), 0);
    EXPECT_EQ(det.last_reject(0), DetectReject::kNoBlob);
  }
  EXPECT_EQ(det.counters().full_searches, 1u);  // the three misses were ROI searches
  // Reappears far away: outside the ROI, found by the full search.
  const Eigen::Vector3d far(0.25, 0.1, 1.0);
  gaze::test::render_pair(c, {Ball{far, 0.03, gaze::test::red()}}, 3, l, r);
  ASSERT_EQ(det.detect(l, r, &pt, 1), 1);
  EXPECT_FALSE(pt.roi);
  EXPECT_EQ(det.counters().full_searches, 2u);
  EXPECT_LT((pt.p_left_m - far).norm(), error_bound_m(far, c));
  EXPECT_EQ(det.counters().rejected[static_cast<size_t>(DetectReject::kNoBlob)], 3u);
}

// ---------------------------------------------------------------- bad input and rejections

TEST(StereoDetector, BadFramesAreCountedNotFatal) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  DetectorParams params;
  params.classes = gaze::test::three_classes();
  StereoDetector det(c, params);
  cv::Mat l, r;
  gaze::test::render_pair(c, {Ball{{0.0, 0.0, 1.0}, 0.03, gaze::test::red()}}, 1, l, r);
  std::array<StereoPoint, 3> pts;
  const cv::Mat empty, small(240, 320, CV_8UC3, cv::Scalar(0, 0, 200)), grey(480, 640, CV_8UC1, cv::Scalar(100)),
      float_img(480, 640, CV_32FC3, cv::Scalar(0, 0, 1));
  const std::vector<std::pair<cv::Mat, cv::Mat>> bad = {{empty, r}, {l, empty}, {small, r}, {l, small}, {grey, r},
                                                        {l, float_img}};
  for (const auto& [a, b] : bad) {
    EXPECT_EQ(det.detect(a, b, pts.data(), 3), 0);
    for (size_t k = 0; k < 3; ++k) EXPECT_EQ(det.last_reject(k), DetectReject::kBadFrame);
  }
  EXPECT_EQ(det.counters().rejected[static_cast<size_t>(DetectReject::kBadFrame)], 3u * bad.size());
  EXPECT_EQ(det.detect(l, r, pts.data(), 3), 1);  // and it goes on
  EXPECT_EQ(det.last_reject(0), DetectReject::kCount);
  EXPECT_EQ(det.last_reject(1), DetectReject::kNoBlob);
  // Non-finite extrinsics at the exposure.
  EXPECT_EQ(det.detect(l, r, Eigen::Matrix3d::Constant(NAN), c.T_m, pts.data(), 3), 0);
  EXPECT_EQ(det.last_reject(0), DetectReject::kBadFrame);
}

TEST(StereoDetector, NoBlobAndSaturatedImages) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  StereoDetector det(c, DetectorParams{});
  cv::Mat l, r;
  gaze::test::render_pair(c, {}, 4, l, r);
  StereoPoint pt;
  EXPECT_EQ(det.detect(l, r, &pt, 1), 0);
  EXPECT_EQ(det.last_reject(0), DetectReject::kNoBlob);
  const cv::Mat white(480, 640, CV_8UC3, cv::Scalar(255, 255, 255)), black(480, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Mat all_red(480, 640, CV_8UC3, cv::Scalar(30, 30, 200));
  for (const cv::Mat* m : {&white, &black, &all_red}) {
    EXPECT_EQ(det.detect(*m, *m, &pt, 1), 0);
    // All target colour: one blob larger than max_area_px, so no accepted blob.
    EXPECT_EQ(det.last_reject(0), DetectReject::kNoBlob);
  }
  EXPECT_EQ(det.counters().rejected[static_cast<size_t>(DetectReject::kNoBlob)], 4u);
}

TEST(StereoDetector, TwoEqualBlobsAreAmbiguousUnlessAPredictionSeparatesThem) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  StereoDetector det(c, DetectorParams{});
  const Eigen::Vector3d a(-0.15, 0.0, 1.0), b(0.15, 0.0, 1.0);
  cv::Mat l, r;
  gaze::test::render_pair(c, {Ball{a, 0.03, gaze::test::red()}, Ball{b, 0.03, gaze::test::red()}}, 5, l, r);
  StereoPoint pt;
  EXPECT_EQ(det.detect(l, r, &pt, 1), 0);
  EXPECT_EQ(det.last_reject(0), DetectReject::kAmbiguous);
  EXPECT_EQ(det.counters().rejected[static_cast<size_t>(DetectReject::kAmbiguous)], 1u);
  det.set_prediction(0, b + Eigen::Vector3d(0.02, 0.01, 0.0));
  ASSERT_EQ(det.detect(l, r, &pt, 1), 1);
  EXPECT_LT((pt.p_left_m - b).norm(), error_bound_m(b, c));
  // A clearly larger ball is chosen without a prediction.
  det.reset();
  gaze::test::render_pair(c, {Ball{a, 0.03, gaze::test::red()}, Ball{b, 0.045, gaze::test::red()}}, 6, l, r);
  ASSERT_EQ(det.detect(l, r, &pt, 1), 1);
  EXPECT_LT((pt.p_left_m - b).norm(), error_bound_m(b, c));
}

TEST(StereoDetector, BlobCutByTheBorderIsRejectedAndCounted) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  StereoDetector det(c, DetectorParams{});
  // At the left edge of the left image (u = 0 at x = -0.64 z), fully in the right image.
  const Eigen::Vector3d centre(-0.64, 0.0, 1.0);
  cv::Mat l, r;
  gaze::test::render_pair(c, {Ball{centre, 0.04, gaze::test::red()}}, 7, l, r);
  StereoPoint pt;
  EXPECT_EQ(det.detect(l, r, &pt, 1), 0);
  EXPECT_EQ(det.last_reject(0), DetectReject::kBorder);
  EXPECT_EQ(det.counters().rejected[static_cast<size_t>(DetectReject::kBorder)], 1u);
  // A whole ball elsewhere is taken and the cut one ignored.
  const Eigen::Vector3d whole(0.1, 0.05, 1.0);
  gaze::test::render_pair(c, {Ball{centre, 0.04, gaze::test::red()}, Ball{whole, 0.03, gaze::test::red()}}, 8, l, r);
  ASSERT_EQ(det.detect(l, r, &pt, 1), 1);
  EXPECT_LT((pt.p_left_m - whole).norm(), error_bound_m(whole, c));
}

TEST(StereoDetector, EpipolarAndDisparityViolationsAreRejectedAndCounted) {
  const StereoCalibration c = gaze::default_stereo_calibration();
  StereoDetector det(c, DetectorParams{});
  // The right image shows the ball 20 px lower than the calibrated pair would.
  const Eigen::Vector3d centre(0.0, 0.0, 1.0);
  cv::Mat l, r, l2, r2;
  gaze::test::render_pair(c, {Ball{centre, 0.03, gaze::test::red()}}, 9, l, r);
  gaze::test::render_pair(c, {Ball{centre + Eigen::Vector3d(0.0, 0.04, 0.0), 0.03, gaze::test::red()}}, 9, l2, r2);
  StereoPoint pt;
  EXPECT_EQ(det.detect(l, r2, &pt, 1), 0);
  EXPECT_EQ(det.last_reject(0), DetectReject::kEpipolar);
  EXPECT_EQ(det.counters().rejected[static_cast<size_t>(DetectReject::kEpipolar)], 1u);
  // The images swapped: negative disparity (the point would be behind the cameras).
  det.reset();
  EXPECT_EQ(det.detect(r, l, &pt, 1), 0);
  EXPECT_EQ(det.last_reject(0), DetectReject::kDisparity);
  // Too near for max_disparity_px (0.1 m: 465 px).
  DetectorParams p;
  p.max_disparity_px = 100.0;
  StereoDetector near_det(c, p);
  gaze::test::render_pair(c, {Ball{{0.0, 0.0, 0.4}, 0.01, gaze::test::red()}}, 10, l, r);
  EXPECT_EQ(near_det.detect(l, r, &pt, 1), 0);
  EXPECT_EQ(near_det.last_reject(0), DetectReject::kDisparity);
  EXPECT_EQ(near_det.counters().rejected[static_cast<size_t>(DetectReject::kDisparity)], 1u);
  // The same pair with the limit back: found (so the rejection was the limit's).
  StereoDetector ok_det(c, DetectorParams{});
  EXPECT_EQ(ok_det.detect(l, r, &pt, 1), 1);
}

TEST(StereoDetector, UsesTheExtrinsicsOfTheExposure) {
  // Two-eye head: the right eye panned by 0.04 rad and tilted by 0.02 rad
  // relative to the calibrated pose at this exposure (StereoPoses::R, T).
  const StereoCalibration c = gaze::default_stereo_calibration();
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.04, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d T = -R * Eigen::Vector3d(0.093, 0.0, 0.0);
  const Eigen::Vector3d centre(0.05, 0.02, 1.1);
  cv::Mat l, r;
  gaze::test::render_pair(c, R, T, {Ball{centre, 0.03, gaze::test::red()}}, 30, l, r);
  StereoDetector det(c, DetectorParams{});
  StereoPoint pt;
  ASSERT_EQ(det.detect(l, r, R, T, &pt, 1), 1) << to_string(det.last_reject(0));
  EXPECT_LT((pt.p_left_m - centre).norm(), error_bound_m(centre, c));
  EXPECT_LT(pt.epipolar_px, 0.5);
  // With the calibration's own (parallel) extrinsics the same pair is off its epipolar line.
  det.reset();
  EXPECT_EQ(det.detect(l, r, &pt, 1), 0);
  EXPECT_EQ(det.last_reject(0), DetectReject::kEpipolar);
}

TEST(StereoDetector, RandomImagesAreSurvivedAndEveryClassFrameIsAccountedFor) {
  const StereoCalibration c = gaze::test::distorted_rotated_calibration();
  DetectorParams params;
  params.classes = gaze::test::three_classes();
  StereoDetector det(c, params);
  std::mt19937 rng(3);
  cv::Mat l(480, 640, CV_8UC3), r(480, 640, CV_8UC3);
  std::array<StereoPoint, 3> pts;
  int points = 0;
  for (int f = 0; f < 20; ++f) {
    // Uniform noise, blocky noise (blobs of every size and colour), stripes.
    cv::randu(l, cv::Scalar::all(0), cv::Scalar::all(256));
    cv::randu(r, cv::Scalar::all(0), cv::Scalar::all(256));
    if (f % 3 == 1) {
      cv::Mat small_l(480 / 8, 640 / 8, CV_8UC3), small_r(480 / 8, 640 / 8, CV_8UC3);
      cv::randu(small_l, cv::Scalar::all(0), cv::Scalar::all(256));
      cv::randu(small_r, cv::Scalar::all(0), cv::Scalar::all(256));
      cv::resize(small_l, l, l.size(), 0, 0, cv::INTER_NEAREST);
      cv::resize(small_r, r, r.size(), 0, 0, cv::INTER_NEAREST);
    } else if (f % 3 == 2) {
      for (int x = 0; x < 640; x += 16) cv::line(l, {x, 0}, {x, 479}, cv::Scalar(30, 30, 200), 3);
    }
    const int n = det.detect(l, r, pts.data(), 3);
    ASSERT_GE(n, 0);
    ASSERT_LE(n, 3);
    for (int i = 0; i < n; ++i) {
      EXPECT_TRUE(pts[static_cast<size_t>(i)].p_left_m.allFinite());
      EXPECT_GT(pts[static_cast<size_t>(i)].p_left_m.z(), 0.0);
    }
    points += n;
  }
  const DetectorCounters& k = det.counters();
  uint64_t rejected = 0;
  for (uint64_t v : k.rejected) rejected += v;
  EXPECT_EQ(k.points + rejected, 20u * 3u);  // every class-frame: a point or a counted reason
  EXPECT_EQ(k.points, static_cast<uint64_t>(points));
}

// ---------------------------------------------------------------- parameters

TEST(StereoDetector, ValidateNamesTheFieldAndTheRange) {
  const auto expect_throw = [](DetectorParams p, const std::string& field, const std::string& range) {
    try {
      validate(p);
      ADD_FAILURE() << field << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(field), std::string::npos) << what;
      EXPECT_NE(what.find(range), std::string::npos) << what;
    }
  };
  validate(DetectorParams{});
  DetectorParams p;
  p.classes[0].h_lo = 180;
  expect_throw(p, "classes[0] (red).h_lo", "0 .. 179");
  p = {};
  p.classes[0].h_hi = -1;
  expect_throw(p, "h_hi", "0 .. 179");
  p = {};
  p.classes[0].s_lo = 300;
  expect_throw(p, "s_lo", "0 .. 255");
  p = {};
  p.classes[0].v_hi = 10;
  expect_throw(p, "v_hi", "70 .. 255");
  p = {};
  p.classes.clear();
  expect_throw(p, "classes (count)", "1 .. 8");
  p = {};
  p.classes.push_back(p.classes[0]);
  expect_throw(p, "classes[1].target_id", "distinct");
  p = {};
  p.open_px = 6;
  expect_throw(p, "open_px", "0 .. 5");
  p = {};
  p.close_px = -1;
  expect_throw(p, "close_px", "0 .. 5");
  p = {};
  p.min_area_px = 0.0;
  expect_throw(p, "min_area_px", "1 .. ");
  p = {};
  p.max_area_px = 5.0;
  expect_throw(p, "max_area_px", "12 .. ");
  p = {};
  p.min_circularity = 1.5;
  expect_throw(p, "min_circularity", "0 .. 1");
  p = {};
  p.max_epipolar_px = 0.0;
  expect_throw(p, "max_epipolar_px", "0.001 .. 1000");
  p = {};
  p.min_disparity_px = -1.0;
  expect_throw(p, "min_disparity_px", "0 .. ");
  p = {};
  p.max_disparity_px = 0.5;
  expect_throw(p, "max_disparity_px", "1 .. ");
  p = {};
  p.pixel_sigma_px = NAN;
  expect_throw(p, "pixel_sigma_px", "got nan");
  p = {};
  p.roi_half_px = 2;
  expect_throw(p, "roi_half_px", "8 .. 4096");
  p = {};
  p.lost_after_frames = -1;
  expect_throw(p, "lost_after_frames", "0 .. ");
  p = {};
  p.ambiguous_area_ratio = 1.0;
  expect_throw(p, "ambiguous_area_ratio", "0 .. 0.999");
  // The constructor validates too.
  p = {};
  p.open_px = 9;
  EXPECT_THROW(StereoDetector(gaze::default_stereo_calibration(), p), std::invalid_argument);
  gaze::StereoCalibration bad_cal = gaze::default_stereo_calibration();
  bad_cal.right.width_px = 0;
  EXPECT_THROW(StereoDetector(bad_cal, DetectorParams{}), std::invalid_argument);
}

}  // namespace
