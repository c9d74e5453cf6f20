// The servo gateway's safety layer: whatever it is asked, the output never
// exceeds the velocity limit, never changes faster than the acceleration
// limit, never drives a joint past its position limit, and a stop reaches
// zero within v/a.
#include "gaze/config.hpp"
#include "gaze/servo_limiter.hpp"

#include <gtest/gtest.h>

#include <random>

namespace gaze {
namespace {

GazeConfig cfg() { return load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml"); }

TEST(ServoLimiter, ClampsVelocityAndRamps) {
  const GazeConfig c = cfg();
  const HeadModel& m = *c.head;
  const double dt = 0.001;
  ServoLimiter lim(m, c.sim_head.accel_max_radps2, dt);
  VecJ q = VecJ::Zero(m.dof());
  for (int i = 0; i < m.dof(); ++i) q[i] = m.joint(i).centre_rad();
  VecJ req = VecJ::Constant(m.dof(), 1e6);
  VecJ prev = VecJ::Zero(m.dof());
  for (int k = 0; k < 50; ++k) {
    const VecJ& v = lim.step(req, q);
    for (int i = 0; i < m.dof(); ++i) {
      EXPECT_LE(std::abs(v[i]), m.joint(i).qd_max_radps + 1e-12);
      EXPECT_LE(std::abs(v[i] - prev[i]), c.sim_head.accel_max_radps2[i] * dt + 1e-12);
    }
    prev = v;
  }
  EXPECT_GT(lim.counters().velocity_clamped, 0u);
  EXPECT_GT(lim.counters().accel_limited, 0u);
}

// A command applied on its arrival, between two ticks (servo_gateway.apply_on_arrival):
// the step at the arrival and the tick after it share one period's ramp.
TEST(ServoLimiter, StepsBetweenTicksShareOnePeriodsRamp) {
  const GazeConfig c = cfg();
  const HeadModel& m = *c.head;
  const double dt = 0.001;
  const VecJ& a = c.sim_head.accel_max_radps2;
  ServoLimiter lim(m, a, dt);
  VecJ q = m.centre();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), frac(0.02, 0.98);
  VecJ prev_tick = lim.output();
  for (int k = 0; k < 400; ++k) {
    VecJ r1(m.dof()), r2(m.dof());
    for (int i = 0; i < m.dof(); ++i) {
      r1[i] = 3.0 * u(rng);
      r2[i] = 3.0 * u(rng);
    }
    const double f = frac(rng);
    const VecJ before = lim.output();
    const VecJ v1 = lim.step(r1, q, f);  // the arrival, f of a period after the tick
    const VecJ v2 = lim.step(r2, q, 1.0 - f);  // the next tick
    for (int i = 0; i < m.dof(); ++i) {
      ASSERT_LE(std::abs(v1[i] - before[i]), a[i] * dt * f + 1e-12) << "the step between ticks: " << f << " of a period";
      ASSERT_LE(std::abs(v2[i] - v1[i]), a[i] * dt * (1.0 - f) + 1e-12);
      ASSERT_LE(std::abs(v2[i] - prev_tick[i]), a[i] * dt + 1e-12) << "over the whole period: one period's change";
    }
    prev_tick = v2;
  }
  // Fractions out of range: at most one period's change (above 1, a NaN), none at or below 0.
  const VecJ big = VecJ::Constant(m.dof(), 1e6);
  const VecJ start = lim.output();
  const VecJ& z = lim.step(big, q, 0.0);
  for (int i = 0; i < m.dof(); ++i) EXPECT_DOUBLE_EQ(z[i], start[i]);
  const VecJ s1 = lim.step(big, q, 5.0);
  for (int i = 0; i < m.dof(); ++i) EXPECT_LE(std::abs(s1[i] - start[i]), a[i] * dt + 1e-12);
  const VecJ s2 = lim.step(big, q, std::nan(""));
  for (int i = 0; i < m.dof(); ++i) EXPECT_LE(std::abs(s2[i] - s1[i]), a[i] * dt + 1e-12);
}

TEST(ServoLimiter, NonFiniteRequestIsTreatedAsZero) {
  const GazeConfig c = cfg();
  const HeadModel& m = *c.head;
  ServoLimiter lim(m, c.sim_head.accel_max_radps2, 0.001);
  VecJ q = VecJ::Zero(m.dof());
  VecJ req = VecJ::Constant(m.dof(), std::numeric_limits<double>::quiet_NaN());
  const VecJ& v = lim.step(req, q);
  for (int i = 0; i < m.dof(); ++i) EXPECT_EQ(v[i], 0.0);
}

// Property: integrating the output from random postures with random absurd
// requests never leaves the position limits; random stop requests reach zero
// within max|v|/a plus one tick.
TEST(ServoLimiter, NeverLeavesPositionLimitsAndStopsInTime) {
  const GazeConfig c = cfg();
  const HeadModel& m = *c.head;
  const int n = m.dof();
  const double dt = 0.001;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    ServoLimiter lim(m, c.sim_head.accel_max_radps2, dt);
    VecJ q(n);
    for (int i = 0; i < n; ++i) q[i] = m.joint(i).centre_rad() + 0.45 * u(rng) * m.joint(i).range_rad();
    VecJ req(n);
    for (int k = 0; k < 3000; ++k) {
      if (k % 200 == 0) {
        for (int i = 0; i < n; ++i) req[i] = 20.0 * u(rng);
      }
      const VecJ& v = lim.step(req, q);
      q += v * dt;
      for (int i = 0; i < n; ++i) {
        ASSERT_GE(q[i], m.joint(i).q_min_rad) << "joint " << i << " trial " << trial;
        ASSERT_LE(q[i], m.joint(i).q_max_rad) << "joint " << i << " trial " << trial;
      }
    }
    // Controlled stop from the current velocity.
    double t_bound = 0.0;
    for (int i = 0; i < n; ++i) t_bound = std::max(t_bound, std::abs(lim.output()[i]) / c.sim_head.accel_max_radps2[i]);
    int ticks = 0;
    while (!lim.stopped() && ticks < 100000) {
      const VecJ prev = lim.output();
      const VecJ& v = lim.stop(q);
      for (int i = 0; i < n; ++i) ASSERT_LE(std::abs(v[i] - prev[i]), c.sim_head.accel_max_radps2[i] * dt + 1e-12);
      q += v * dt;
      ++ticks;
    }
    EXPECT_LE(ticks * dt, t_bound + 2 * dt);
  }
}

}  // namespace
}  // namespace gaze
