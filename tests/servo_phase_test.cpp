// ServoPhaseAligner against a model of the loop: a controller publishing every
// 30 ms (with jitter), a transit, a servo ticking every 1 ms that applies a
// command at the first tick after it arrived. The wait is computed by the
// model (tick - arrival), never by the aligner.
#include "gaze/servo_phase.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

namespace {

struct Loop {
  int64_t publish_offset_ns;  ///< the controller's phase within the servo period
  std::mt19937_64 rng{7};
  int64_t jitter_ns = 40000, transit_ns = 150000;
  /// One cycle: the wait of its command at the servo.
  int64_t wait() {
    std::uniform_int_distribution<int64_t> j(0, jitter_ns);
    const int64_t arrival = publish_offset_ns + transit_ns + j(rng);
    const int64_t period = 1000000;
    const int64_t k = arrival >= 0 ? arrival / period : -((-arrival + period - 1) / period);  // floor
    const int64_t next_tick = (k + 1) * period;  // ticks at k ms; applied at the first after arrival
    return next_tick - arrival;
  }
};

double median(std::vector<int64_t> v) {
  std::sort(v.begin(), v.end());
  return static_cast<double>(v[v.size() / 2]);
}

TEST(ServoPhaseAligner, ConvergesToTheTargetWaitFromAnyPhase) {
  for (int64_t start = 0; start < 1000000; start += 50000) {
    gaze::ServoPhaseAligner a{gaze::ServoPhaseParams{}};
    Loop loop{start};
    std::vector<int64_t> before, after;
    for (int k = 0; k < 200; ++k) {  // 6 s
      const int64_t w = loop.wait();
      (k < 5 ? before : after).push_back(w);
      a.observe(w);
      loop.publish_offset_ns += a.step();
    }
    std::vector<int64_t> tail(after.end() - 100, after.end());
    SCOPED_TRACE("start phase " + std::to_string(start) + " ns, first wait " + std::to_string(before[0]));
    // Median of the last 3 s within 0.1 ms of the 0.2 ms target: the jitter
    // (40 us) and transit (150 us) are in the model, not known to the aligner.
    EXPECT_NEAR(median(tail), 200000.0, 100000.0);
    EXPECT_LE(*std::max_element(tail.begin(), tail.end()), 400000);  // no command misses its tick
    EXPECT_LE(std::abs(a.total_shift_ns()), 600000) << "the shifts add up to no more than the nearest phase";
  }
}

TEST(ServoPhaseAligner, OffIsNoStepAndBadWaitsAreIgnored) {
  gaze::ServoPhaseParams p;
  p.target_wait_ns = 0;
  gaze::ServoPhaseAligner off(p);
  for (int k = 0; k < 20; ++k) {
    off.observe(900000);
    EXPECT_EQ(off.step(), 0);
  }
  gaze::ServoPhaseAligner on{gaze::ServoPhaseParams{}};
  for (int k = 0; k < 20; ++k) on.observe(k % 2 ? -5 : 5000000);  // a stall, a clock step
  EXPECT_EQ(on.step(), 0);
  EXPECT_EQ(on.ignored(), 20u);
}

TEST(ServoPhaseAligner, StepsAreBoundedAndOnlyNewWaitsCount) {
  gaze::ServoPhaseAligner a{gaze::ServoPhaseParams{}};
  for (int k = 0; k < 4; ++k) a.observe(500000);
  EXPECT_EQ(a.step(), 0);  // 4 < 5 samples
  a.observe(500000);
  EXPECT_EQ(a.step(), 250000);  // 0.4 ms late: the largest step
  EXPECT_EQ(a.step(), 0);       // the old waits are gone
  for (int k = 0; k < 5; ++k) a.observe(950000);
  EXPECT_EQ(a.step(), -250000);  // 0.95 ms (target 0.2): 0.25 ms too early for the tick before, not 0.75 ms late
  EXPECT_EQ(a.total_shift_ns(), 0);
  EXPECT_FALSE(a.settled()) << "no decision found the target yet";
  for (int k = 0; k < 5; ++k) a.observe(220000);
  EXPECT_EQ(a.step(), 0);  // within the deadband
  EXPECT_TRUE(a.settled());
  EXPECT_EQ(a.last_median_ns(), 220000);
  for (int k = 0; k < 5; ++k) a.observe(100000);
  EXPECT_EQ(a.step(), -100000);  // too close to the tick: earlier
  EXPECT_FALSE(a.settled());
}

}  // namespace
