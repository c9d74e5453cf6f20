// Benchmark of the simulated stereo camera (gaze::vision::StereoRenderer;
// Google Benchmark, not a CTest test; docs/VISION.md "The rendered camera").
//
//  BM_RenderPair/balls:B/samples:S/moving:M   one 640x480 pair (default
//      calibration, noise 2 DN on) with B balls (3 cm, at 1.0 and 1.6 m, moving
//      5 mm per instant) over S instants of the exposure; moving:1 the head
//      turns every frame (0.5 mrad per instant: the wall is redrawn every
//      frame, the worst case), moving:0 it holds still (the wall is cached).
//      Each render() is timed with std::chrono::steady_clock; counters
//      mean_us, p50_us, p99_us, max_us per pair.
//  BM_RenderPair/balls:0/...  the wall and the noise alone.
//  .../near:1  the first ball at 0.4 m instead of 1.0 m (radius 37 px instead of 15).
// The budget (issue 20): rendering plus detection at 60 Hz below a quarter of
// one core, i.e. well under ~2.5 ms per pair for the rendering.
// cv::setNumThreads(1): the renderer runs on the vision gateway's own thread.
#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_renderer.hpp"

#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace {

using gaze::vision::RenderInstant;
using gaze::vision::RenderParams;
using gaze::vision::StereoRenderer;

gaze::StereoPoses poses_at(double yaw_rad) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  gaze::StereoPoses p;
  p.T_base_left.linear() = R * gaze::camera_R_optical();
  p.T_base_left.translation() = R * Eigen::Vector3d(0.02, 0.0465, 0.0);
  p.T_base_right.linear() = R * gaze::camera_R_optical();
  p.T_base_right.translation() = R * Eigen::Vector3d(0.02, -0.0465, 0.0);
  p.T_m = Eigen::Vector3d(-0.093, 0.0, 0.0);
  return p;
}

double percentile(const std::vector<int64_t>& sorted, double q) {
  const size_t i = std::min(sorted.size() - 1, static_cast<size_t>(q * static_cast<double>(sorted.size())));
  return static_cast<double>(sorted[i]);
}

void BM_RenderPair(benchmark::State& state) {
  const int n_balls = static_cast<int>(state.range(0));
  const int samples = static_cast<int>(state.range(1));
  const bool moving = state.range(2) != 0;
  const double near_m = state.range(3) != 0 ? 0.4 : 1.0;  // the first ball's distance
  cv::setNumThreads(1);
  RenderParams params;
  params.noise_sigma_dn = 2.0;
  params.blur_samples = samples;
  StereoRenderer renderer(gaze::default_stereo_calibration(), params);
  std::array<RenderInstant, StereoRenderer::kMaxSamples> in{};
  cv::Mat left, right;
  std::vector<int64_t> ns;
  ns.reserve(100000);
  int64_t frame = 0;
  for (auto _ : state) {
    for (int s = 0; s < samples; ++s) {
      const double t = static_cast<double>(frame * samples + s);
      RenderInstant& i = in[static_cast<size_t>(s)];
      i.poses = poses_at(moving ? 0.0005 * static_cast<double>((frame * samples + s) % 400) : 0.0);
      i.n_balls = n_balls;
      i.balls[0].centre_m = Eigen::Vector3d(near_m, 0.1 - 0.005 * static_cast<double>(static_cast<int64_t>(t) % 40), 0.02);
      i.balls[1].centre_m = Eigen::Vector3d(1.6, -0.15, -0.1 + 0.002 * static_cast<double>(static_cast<int64_t>(t) % 50));
      i.balls[1].bgr = {200, 60, 30};
    }
    const auto a = std::chrono::steady_clock::now();
    const bool ok = renderer.render(in.data(), samples, left, right);
    benchmark::DoNotOptimize(ok);
    benchmark::ClobberMemory();
    const auto b = std::chrono::steady_clock::now();
    ns.push_back(std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count());
    ++frame;
  }
  std::sort(ns.begin(), ns.end());
  double sum = 0.0;
  for (int64_t x : ns) sum += static_cast<double>(x);
  state.counters["mean_us"] = sum / static_cast<double>(ns.size()) / 1e3;
  state.counters["p50_us"] = percentile(ns, 0.50) / 1e3;
  state.counters["p99_us"] = percentile(ns, 0.99) / 1e3;
  state.counters["max_us"] = static_cast<double>(ns.back()) / 1e3;
  state.SetLabel(std::to_string(ns.size()) + " pairs");
}

BENCHMARK(BM_RenderPair)
    ->ArgNames({"balls", "samples", "moving", "near"})
    ->ArgsProduct({{0, 1, 2}, {1, 4}, {1, 0}, {0}})
    ->Args({1, 4, 1, 1})
    ->Args({1, 8, 1, 1})
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(1.0);

}  // namespace

BENCHMARK_MAIN();
