// Benchmarks of StereoDetector::detect on one 640x480 stereo pair (Google
// Benchmark; not a CTest test; docs/VISION.md "The stereo colour detector"). The pair: the
// built-in calibration, balls of radius 0.03 m at about 1 m (about 15 px in
// radius), over the noisy textured background of tests/support/stereo_scene.hpp.
//
//  BM_Detect/full/<classes>  the full-frame search every frame (reset() before each detect)
//  BM_Detect/roi/<classes>   the region of interest (the detector's own track)
//  BM_Detect/clutter_full/3  the worst case: both images 8 x 8 px blocks of random
//                            colour (no ball), the full-frame search every frame
//  BM_OpenCvPipeline/full/1  the peer: the same red ball found the textbook way with
//                            OpenCV's functions on the full frame of both images
//                            (cvtColor to HSV, two inRange for the wrapping hue, OR,
//                            morphologyEx open + close with the same kernels,
//                            connectedComponentsWithStats, the largest component's
//                            moments; undistortPoints + triangulatePoints), one thread
//
// Each iteration is timed with std::chrono::steady_clock (wall: p50_us, p99_us,
// max_us) and with the thread's CPU clock (CLOCK_THREAD_CPUTIME_ID: cpu_p50_us,
// cpu_p99_us): on a loaded machine the wall p99 is the scheduler's (the
// thread waiting for a core), the CPU p99 the detector's own. One thread.
//   build/bin/bench_stereo_detector --benchmark_repetitions=1
#include "gaze/vision/stereo_detector.hpp"
#include "support/stereo_scene.hpp"

#include <benchmark/benchmark.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <vector>

namespace {

using gaze::test::Ball;
using namespace gaze::vision;

double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

double quantile(std::vector<double>& v, double f) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(f * static_cast<double>(v.size())))];
}

void BM_Detect(benchmark::State& state, bool roi, int classes, bool clutter = false) {
  cv::setNumThreads(1);
  const gaze::StereoCalibration cal = gaze::default_stereo_calibration();
  DetectorParams params;
  std::vector<Ball> balls = {Ball{{-0.1, 0.02, 1.0}, 0.03, gaze::test::red()}};
  if (classes == 3) {
    params.classes = gaze::test::three_classes();
    balls.push_back(Ball{{0.08, -0.07, 0.9}, 0.03, gaze::test::green()});
    balls.push_back(Ball{{0.2, 0.08, 1.1}, 0.03, gaze::test::blue()});
  }
  cv::Mat l, r;
  gaze::test::render_pair(cal, balls, 42, l, r);
  if (clutter) {  // 8 x 8 px blocks of uniformly random colour: thousands of candidates
    cv::Mat small(480 / 8, 640 / 8, CV_8UC3);
    cv::randu(small, cv::Scalar::all(0), cv::Scalar::all(256));
    cv::resize(small, l, l.size(), 0, 0, cv::INTER_NEAREST);
    cv::randu(small, cv::Scalar::all(0), cv::Scalar::all(256));
    cv::resize(small, r, r.size(), 0, 0, cv::INTER_NEAREST);
  }
  StereoDetector det(cal, params);
  std::array<StereoPoint, 3> pts;
  for (int i = 0; i < 20; ++i) det.detect(l, r, pts.data(), 3);  // warm-up
  std::vector<double> us, cpu;
  us.reserve(1 << 20);
  cpu.reserve(1 << 20);
  int found = 0;
  for (auto _ : state) {
    if (!roi) det.reset();
    const double c0 = thread_cpu_us();
    const auto t0 = std::chrono::steady_clock::now();
    found += det.detect(l, r, pts.data(), 3);
    const auto t1 = std::chrono::steady_clock::now();
    cpu.push_back(thread_cpu_us() - c0);
    us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  state.counters["p50_us"] = quantile(us, 0.5);
  state.counters["p99_us"] = quantile(us, 0.99);
  state.counters["max_us"] = us.back();
  state.counters["cpu_p50_us"] = quantile(cpu, 0.5);
  state.counters["cpu_p99_us"] = quantile(cpu, 0.99);
  state.counters["points_per_frame"] = static_cast<double>(found) / static_cast<double>(us.size());
  if (!clutter && found != classes * static_cast<int>(us.size())) state.SkipWithError("a ball was not found");
}

/// The centroid of the largest red component of one image, OpenCV's way [px].
bool opencv_centroid(const cv::Mat& bgr, cv::Mat& hsv, cv::Mat& m1, cv::Mat& m2, cv::Mat& mask, cv::Mat& labels,
                     cv::Mat& stats, cv::Mat& centroids, const cv::Mat& k_open, const cv::Mat& k_close,
                     cv::Point2d& out) {
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  cv::inRange(hsv, cv::Scalar(170, 120, 70), cv::Scalar(179, 255, 255), m1);
  cv::inRange(hsv, cv::Scalar(0, 120, 70), cv::Scalar(10, 255, 255), m2);
  cv::bitwise_or(m1, m2, mask);
  cv::morphologyEx(mask, mask, cv::MORPH_OPEN, k_open);
  cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, k_close);
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int best = 0, best_area = 0;
  for (int i = 1; i < n; ++i) {
    const int a = stats.at<int>(i, cv::CC_STAT_AREA);
    if (a > best_area) best_area = a, best = i;
  }
  if (best == 0) return false;
  const cv::Moments mo = cv::moments(labels == best, true);
  out = cv::Point2d(mo.m10 / mo.m00, mo.m01 / mo.m00);
  return true;
}

void BM_OpenCvPipeline(benchmark::State& state) {
  cv::setNumThreads(1);
  const gaze::StereoCalibration cal = gaze::default_stereo_calibration();
  cv::Mat l, r;
  gaze::test::render_pair(cal, {Ball{{-0.1, 0.02, 1.0}, 0.03, gaze::test::red()}}, 42, l, r);
  const cv::Mat k_open = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3));
  const cv::Mat k_close = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5));
  const cv::Mat K1 = camera_matrix(cal.left), D1 = distortion(cal.left);
  const cv::Mat K2 = camera_matrix(cal.right), D2 = distortion(cal.right);
  cv::Mat P1 = cv::Mat::eye(3, 4, CV_64F), P2(3, 4, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) P2.at<double>(i, j) = cal.R(i, j);
    P2.at<double>(i, 3) = cal.T_m[i];
  }
  cv::Mat hsv, m1, m2, mask, labels, stats, centroids, X;
  std::vector<double> us, cpu;
  int found = 0;
  for (auto _ : state) {
    const double c0 = thread_cpu_us();
    const auto t0 = std::chrono::steady_clock::now();
    cv::Point2d cl, cr;
    if (opencv_centroid(l, hsv, m1, m2, mask, labels, stats, centroids, k_open, k_close, cl) &&
        opencv_centroid(r, hsv, m1, m2, mask, labels, stats, centroids, k_open, k_close, cr)) {
      std::vector<cv::Point2d> pl{cl}, pr{cr}, ul, ur;
      cv::undistortPoints(pl, ul, K1, D1);
      cv::undistortPoints(pr, ur, K2, D2);
      cv::triangulatePoints(P1, P2, ul, ur, X);
      ++found;
    }
    const auto t1 = std::chrono::steady_clock::now();
    cpu.push_back(thread_cpu_us() - c0);
    us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  state.counters["p50_us"] = quantile(us, 0.5);
  state.counters["p99_us"] = quantile(us, 0.99);
  state.counters["cpu_p50_us"] = quantile(cpu, 0.5);
  state.counters["cpu_p99_us"] = quantile(cpu, 0.99);
  if (found != static_cast<int>(us.size())) state.SkipWithError("the ball was not found");
}

BENCHMARK_CAPTURE(BM_Detect, full/1, false, 1)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, roi/1, true, 1)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, full/3, false, 3)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, roi/3, true, 3)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, clutter_full/3, false, 3, true)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_OpenCvPipeline)->Name("BM_OpenCvPipeline/full/1")->MinTime(2.0)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
