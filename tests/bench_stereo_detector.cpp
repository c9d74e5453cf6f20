// Benchmarks of StereoDetector::detect on one 640x480 stereo pair (Google
// Benchmark; not a CTest test; docs/VISION.md "The stereo colour detector"). The pair: the
// built-in calibration, balls of radius 0.03 m at about 1 m (about 15 px in
// radius), over the noisy textured background of tests/support/stereo_scene.hpp.
//
//  BM_Detect/full/<classes>  the full-frame search every frame (reset() before each detect)
//  BM_Detect/roi/<classes>   the region of interest (the detector's own track)
//  BM_Detect/clutter_full/3  the worst case: both images 8 x 8 px blocks of random
//                            colour (no ball), the full-frame search every frame
//
// Each iteration is timed with std::chrono::steady_clock (wall: p50_us, p99_us,
// max_us) and with the thread's CPU clock (CLOCK_THREAD_CPUTIME_ID: cpu_p50_us,
// cpu_p99_us): on a loaded machine the wall p99 is the scheduler's (the
// thread waiting for a core), the CPU p99 the detector's own. One thread.
//   build/bin/bench_stereo_detector --benchmark_repetitions=1
#include "gaze/vision/stereo_detector.hpp"
#include "support/stereo_scene.hpp"

#include <benchmark/benchmark.h>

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

BENCHMARK_CAPTURE(BM_Detect, full/1, false, 1)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, roi/1, true, 1)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, full/3, false, 3)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, roi/3, true, 3)->MinTime(2.0)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Detect, clutter_full/3, false, 3, true)->MinTime(2.0)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
