// StereoDetector::detect allocates nothing once warmed up. As tests/alloc_test.cpp
// every global operator new is replaced by a counting one, and here the C
// allocator too (malloc, calloc, realloc, posix_memalign, aligned_alloc,
// memalign, forwarded to glibc's __libc_* entry points): OpenCV's cv::Mat and
// its internal buffers come from cv::fastMalloc (posix_memalign), which an
// operator new counter would not see. Counting is on only around frames
// 10..100 of a run that has every path: ROI tracking of three classes, the
// target lost then the full-frame search, a second target, bad frames,
// ambiguous and border-cut blobs.
#include "gaze/vision/stereo_detector.hpp"
#include "support/stereo_scene.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define GAZE_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define GAZE_COUNT_MALLOC 0
#endif
#endif
#ifndef GAZE_COUNT_MALLOC
#define GAZE_COUNT_MALLOC 1
#endif

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocs{0};
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

#if GAZE_COUNT_MALLOC
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);

void* malloc(size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  count();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  count();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
int posix_memalign(void** p, size_t a, size_t n) {
  count();
  *p = __libc_memalign(a, n);
  return *p != nullptr ? 0 : 12;  // ENOMEM
}
void* aligned_alloc(size_t a, size_t n) {
  count();
  return __libc_memalign(a, n);
}
void* memalign(size_t a, size_t n) {
  count();
  return __libc_memalign(a, n);
}
}
#endif

// operator new goes through malloc when the C allocator is counted; count it
// here otherwise (sanitizer builds, where only operator new is replaced).
namespace {
void* counted_new(std::size_t n) {
  if (!GAZE_COUNT_MALLOC) count();
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
}  // namespace
void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

using gaze::test::Ball;
using namespace gaze::vision;

TEST(StereoDetectorAlloc, NoAllocationPerFrameAfterWarmUp) {
  const gaze::StereoCalibration cal = gaze::test::distorted_rotated_calibration();
  DetectorParams params;
  params.classes = gaze::test::three_classes();
  StereoDetector det(cal, params);
  // The frames, rendered beforehand (rendering allocates).
  constexpr int kFrames = 101;
  std::vector<cv::Mat> left(kFrames), right(kFrames);
  for (int f = 0; f < kFrames; ++f) {
    std::vector<Ball> balls;
    const double t = f / 100.0;
    balls.push_back(Ball{{-0.2 + 0.3 * t, 0.05 * std::sin(6.0 * t), 1.0}, 0.03, gaze::test::red()});
    if (f < 40 || f > 55) balls.push_back(Ball{{0.1, -0.05 + 0.1 * t, 0.9}, 0.025, gaze::test::green()});  // lost 40..55
    if (f > 70) balls.push_back(Ball{{0.2, 0.1, 1.2}, 0.03, gaze::test::blue()});                          // appears
    if (f >= 60 && f < 65) balls.push_back(Ball{{-0.62, 0.0, 1.0}, 0.04, gaze::test::blue()});            // cut by the border
    if (f >= 80 && f < 85) balls.push_back(Ball{{-0.2, 0.25, 1.0}, 0.03, gaze::test::green()});           // two greens
    if (f >= 66 && f < 70) {  // two equal blues, no track yet: ambiguous
      balls.push_back(Ball{{-0.25, -0.15, 1.0}, 0.03, gaze::test::blue()});
      balls.push_back(Ball{{0.3, -0.15, 1.0}, 0.03, gaze::test::blue()});
    }
    gaze::test::render_pair(cal, balls, static_cast<uint32_t>(f), left[static_cast<size_t>(f)],
                            right[static_cast<size_t>(f)]);
  }
  const cv::Mat bad(100, 100, CV_8UC3, cv::Scalar(0, 0, 0)), empty;
  std::array<StereoPoint, 3> pts;
  long allocs_at_10 = 0;
  int points = 0;
  for (int f = 0; f < kFrames; ++f) {
    if (f == 10) {
      g_allocs = 0;
      g_counting = true;
    }
    const auto i = static_cast<size_t>(f);
    if (f == 30) {
      points += det.detect(bad, right[i], pts.data(), 3);
    } else if (f == 31) {
      points += det.detect(left[i], empty, pts.data(), 3);
    } else {
      points += det.detect(left[i], right[i], pts.data(), 3);
    }
    if (f == 10) allocs_at_10 = g_allocs.load();
  }
  g_counting = false;
  EXPECT_EQ(g_allocs.load(), 0) << "allocations over frames 10..100 (" << allocs_at_10 << " in frame 10)";
  // Every path ran.
  const DetectorCounters& c = det.counters();
  EXPECT_GT(points, 150);
  EXPECT_GT(c.roi_hits, 100u);
  EXPECT_GT(c.full_searches, 20u);
  EXPECT_GT(c.rejected[static_cast<size_t>(DetectReject::kBadFrame)], 0u);
  EXPECT_GT(c.rejected[static_cast<size_t>(DetectReject::kNoBlob)], 0u);
  EXPECT_GT(c.rejected[static_cast<size_t>(DetectReject::kBorder)], 0u);
  EXPECT_GT(c.rejected[static_cast<size_t>(DetectReject::kAmbiguous)], 0u);
  std::printf("  points %d, roi hits %llu, full searches %llu, no blob %llu, border %llu, ambiguous %llu, bad %llu\n",
              points, static_cast<unsigned long long>(c.roi_hits), static_cast<unsigned long long>(c.full_searches),
              static_cast<unsigned long long>(c.rejected[0]),
              static_cast<unsigned long long>(c.rejected[static_cast<size_t>(DetectReject::kBorder)]),
              static_cast<unsigned long long>(c.rejected[static_cast<size_t>(DetectReject::kAmbiguous)]),
              static_cast<unsigned long long>(c.rejected[static_cast<size_t>(DetectReject::kBadFrame)]));
}

// The counter itself sees OpenCV's allocations (else the test above could not fail).
TEST(StereoDetectorAlloc, TheCounterSeesOpenCvAllocations) {
  if (!GAZE_COUNT_MALLOC) GTEST_SKIP() << "sanitizer build: only operator new is counted";
  g_allocs = 0;
  g_counting = true;
  cv::Mat m(480, 640, CV_8UC3);
  m.setTo(cv::Scalar(1, 2, 3));
  g_counting = false;
  EXPECT_GE(g_allocs.load(), 1);
}

}  // namespace
