// Tests of the adaptive Kalman filter of Sect. III-B: the constant-acceleration
// model (eqs. 7-9), the process noise Q of the paper, the adaptation law of
// eq. (10), measurement gating, and fusion at the capture time.
#include "gaze/target_estimator.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

namespace {

using gaze::EstimatorParams;
using gaze::Measurement;
using gaze::MeasurementVerdict;
using gaze::TargetEstimator;

Measurement meas(double t_s, uint64_t seq, const Eigen::Vector3d& p) {
  Measurement m;
  m.capture_time_s = t_s;
  m.seq = seq;
  m.p_m = p;
  return m;
}

// ---------------------------------------------------------------------------
// Eq. (8) transition A_i and the paper's Q_i
// ---------------------------------------------------------------------------

TEST(TargetEstimatorModel, TransitionMatchesThePaperAtT30ms) {
  const Eigen::Matrix3d a = TargetEstimator::transition(0.03);
  Eigen::Matrix3d expected;
  expected << 1.0, 0.03, 0.00045,  // 1, T, T^2/2
      0.0, 1.0, 0.03,              // 0, 1, T
      0.0, 0.0, 1.0;
  EXPECT_LT((a - expected).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(TargetEstimatorModel, ProcessNoiseMatchesThePaperAtT30ms) {
  // sigma_Q = 2: sigma^2 = 4 times
  // [T^5/20 T^4/8 T^3/6; T^4/8 T^3/3 T^2/2; T^3/6 T^2/2 T] at T = 0.03:
  // T^5/20 = 1.215e-9, T^4/8 = 1.0125e-7, T^3/6 = 4.5e-6, T^3/3 = 9e-6, T^2/2 = 4.5e-4.
  const Eigen::Matrix3d q = TargetEstimator::process_noise(0.03, 2.0);
  Eigen::Matrix3d expected;
  expected << 1.215e-9, 1.0125e-7, 4.5e-6,  //
      1.0125e-7, 9e-6, 4.5e-4,               //
      4.5e-6, 4.5e-4, 0.03;
  expected *= 4.0;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(q(r, c), expected(r, c), 1e-12 * std::abs(expected(r, c))) << r << "," << c;
  }
  EXPECT_LT((q - q.transpose()).norm(), 1e-20);
  EXPECT_EQ(q.llt().info(), Eigen::Success);  // positive definite
}

TEST(TargetEstimatorModel, ProcessNoiseComposesOverTime) {
  // Continuous white-jerk model: Q(t1 + t2) = A(t2) Q(t1) A(t2)^T + Q(t2), so
  // predicting in two steps equals predicting in one.
  for (const auto& [t1, t2] : {std::pair{0.03, 0.02}, std::pair{0.007, 0.043}, std::pair{0.05, 0.05},
                               std::pair{0.5, 0.001}, std::pair{0.123, 0.3}}) {
    const double s = 8.0;
    const Eigen::Matrix3d a2 = TargetEstimator::transition(t2);
    const Eigen::Matrix3d lhs = a2 * TargetEstimator::process_noise(t1, s) * a2.transpose() + TargetEstimator::process_noise(t2, s);
    const Eigen::Matrix3d rhs = TargetEstimator::process_noise(t1 + t2, s);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(lhs(r, c), rhs(r, c), 1e-12 * std::abs(rhs(r, c))) << "t1 = " << t1 << " t2 = " << t2;
      }
    }
    // And A composes: A(t1) A(t2) = A(t1 + t2).
    EXPECT_LT((TargetEstimator::transition(t1) * a2 - TargetEstimator::transition(t1 + t2)).cwiseAbs().maxCoeff(), 1e-15);
  }
}

// ---------------------------------------------------------------------------
// Eq. (10): sigma_Q,i = a |dp_i| + b, clamped to [b, sigma_q_max]
// ---------------------------------------------------------------------------

TEST(TargetEstimatorAdaptation, HandValues) {
  EstimatorParams p;
  p.adaptive = true;
  p.a_sigma_q = 400.0;
  p.b_sigma_q = 8.0;
  p.sigma_q_max = 40.0;
  p.deadband_m = 0.0;
  const TargetEstimator f(p);
  // 400 * 0.01 + 8 = 12; 400 * 0.05 + 8 = 28 (sign ignored); 400 * 0.2 + 8 = 88 -> 40.
  const Eigen::Vector3d s = f.adapt_sigma_q({0.01, -0.05, 0.2});
  EXPECT_NEAR(s[0], 12.0, 1e-12);
  EXPECT_NEAR(s[1], 28.0, 1e-12);
  EXPECT_NEAR(s[2], 40.0, 1e-12);
  EXPECT_EQ(f.adapt_sigma_q(Eigen::Vector3d::Zero()), Eigen::Vector3d::Constant(8.0));

  // Adaptation off: sigma_Q = b whatever the correction.
  p.adaptive = false;
  const TargetEstimator off(p);
  EXPECT_EQ(off.adapt_sigma_q({0.01, -0.05, 0.2}), Eigen::Vector3d::Constant(8.0));

  // A cap below b cannot push sigma_Q under b.
  p.adaptive = true;
  p.sigma_q_max = 5.0;
  const TargetEstimator low_cap(p);
  EXPECT_EQ(low_cap.adapt_sigma_q({0.01, -0.05, 0.2}), Eigen::Vector3d::Constant(8.0));

  // Deadband (beyond the paper): a max(0, |dp| - deadband) + b.
  p.sigma_q_max = 40.0;
  p.deadband_m = 0.005;
  const TargetEstimator db(p);
  const Eigen::Vector3d s2 = db.adapt_sigma_q({0.003, 0.01, -0.02});
  EXPECT_NEAR(s2[0], 8.0, 1e-12);
  EXPECT_NEAR(s2[1], 8.0 + 400.0 * 0.005, 1e-12);
  EXPECT_NEAR(s2[2], 8.0 + 400.0 * 0.015, 1e-12);
}

TEST(TargetEstimatorAdaptation, FilterUsesTheCorrectionOfEachFusion) {
  // Eq. (10) applied to dp = p(k) - p(k-1|k-1) (new estimate minus the
  // prediction it corrects).
  EstimatorParams p;
  p.adaptive = true;
  TargetEstimator f(p);
  ASSERT_EQ(f.add_measurement(meas(0.0, 1, {1.0, 0.0, 0.2}), 0.01), MeasurementVerdict::kFused);
  EXPECT_EQ(f.sigma_q(), Eigen::Vector3d::Constant(p.b_sigma_q));
  const std::vector<Eigen::Vector3d> ps{{1.0, 0.01, 0.2}, {1.02, 0.03, 0.21}, {1.0, 0.2, 0.1}};
  for (size_t k = 0; k < ps.size(); ++k) {
    const double t = 0.05 * static_cast<double>(k + 1);
    f.predict_to(t);
    const Eigen::Vector3d predicted = f.estimate_m();
    ASSERT_EQ(f.add_measurement(meas(t, k + 2, ps[k]), t + 0.01), MeasurementVerdict::kFused);
    f.predict_to(t);
    const Eigen::Vector3d dp = f.estimate_m() - predicted;
    EXPECT_LT((f.sigma_q() - f.adapt_sigma_q(dp)).norm(), 1e-9) << "fusion " << k;
  }
  EXPECT_GT(f.sigma_q().maxCoeff(), p.b_sigma_q);  // the jump at the end opened Q up
}

// ---------------------------------------------------------------------------
// Tracking a noiseless constant-acceleration target (the model of eq. 8)
// ---------------------------------------------------------------------------

struct CaTruth {
  Eigen::Vector3d p0{1.1, -0.2, 0.15}, v0{0.2, 0.4, -0.1}, a{-0.05, 0.1, 0.08};
  Eigen::Vector3d at(double t) const { return p0 + v0 * t + 0.5 * a * t * t; }
};

/// Feeds measurements of truth(t) (50 ms, sigma_R noise scaled by noise,
/// 40 ms latency) to f on the 30 ms grid up to t_end; calls check(t_k, f)
/// after each predict_to.
template <class Truth, class Check>
void feed(TargetEstimator& f, Truth truth, double t_end, double noise, uint64_t seed, Check check) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double T = 0.03, latency = 0.040, period = 0.050;
  double next_capture = 0.011;
  uint64_t seq = 0;
  std::vector<Measurement> in_flight;
  for (int k = 0; k * T <= t_end; ++k) {
    const double t_k = k * T;
    while (next_capture <= t_k) {
      Eigen::Vector3d m = truth(next_capture);
      for (int i = 0; i < 3; ++i) m[i] += noise * f.params().sigma_r_m[i] * n01(rng);
      in_flight.push_back(meas(next_capture, ++seq, m));
      next_capture += period;
    }
    for (auto it = in_flight.begin(); it != in_flight.end();) {
      if (it->capture_time_s + latency <= t_k) {
        ASSERT_EQ(f.add_measurement(*it, t_k), MeasurementVerdict::kFused);
        it = in_flight.erase(it);
      } else {
        ++it;
      }
    }
    f.predict_to(t_k);
    if (f.initialised()) check(t_k, f);
  }
}

TEST(TargetEstimatorTracking, ConvergesOnANoiselessConstantAccelerationTarget) {
  EstimatorParams p;
  p.adaptive = false;
  TargetEstimator f(p);
  const CaTruth truth;
  const double T = p.period_s;  // 30 ms control grid; captures at 50 ms off that grid, 40 ms latency
  int checked = 0;
  feed(f, [&](double t) { return truth.at(t); }, 4.2, 0.0, 1, [&](double t_k, const TargetEstimator& e) {
    if (t_k < 3.0) return;
    ++checked;
    EXPECT_LT((e.estimate_m() - truth.at(t_k)).norm(), 1e-4) << "t = " << t_k;       // p_t^f(k)
    EXPECT_LT((e.prediction_m() - truth.at(t_k + T)).norm(), 1e-4) << "t = " << t_k;  // p_t^f(k+1)
    EXPECT_LT((e.velocity_mps() - (truth.v0 + truth.a * t_k)).norm(), 1e-2) << "t = " << t_k;
  });
  EXPECT_GT(checked, 30);
  EXPECT_EQ(f.counters().rejected(), 0u);
}

// ---------------------------------------------------------------------------
// Consistency: on data from the model itself, NIS ~ chi^2(3), mean 3
// ---------------------------------------------------------------------------

TEST(TargetEstimatorTracking, NormalisedInnovationIsConsistent) {
  EstimatorParams p;
  p.adaptive = false;  // sigma_Q = b_sigma_q, as in the generator
  TargetEstimator f(p);
  std::mt19937_64 rng(123456789);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> jitter(-0.01, 0.01);

  // Truth: per axis (pos, vel, acc), initial spread as the filter assumes.
  Eigen::Matrix<double, 3, 3> x;  // column i = axis i
  for (int i = 0; i < 3; ++i) {
    x(0, i) = n01(rng);
    x(1, i) = p.init_sigma_v_mps * n01(rng);
    x(2, i) = p.init_sigma_a_mps2 * n01(rng);
  }
  double t = 0.0;
  double nis_sum = 0.0;
  int nis_count = 0;
  for (int j = 0; j < 2000; ++j) {
    if (j > 0) {
      const double dt = 0.050 + jitter(rng);  // irregular capture times
      t += dt;
      const Eigen::Matrix3d a = TargetEstimator::transition(dt);
      const Eigen::Matrix3d L = TargetEstimator::process_noise(dt, p.b_sigma_q).llt().matrixL();
      for (int i = 0; i < 3; ++i) {
        const Eigen::Vector3d w(n01(rng), n01(rng), n01(rng));
        x.col(i) = a * x.col(i) + L * w;  // eq. (8) with v ~ N(0, Q)
      }
    }
    Eigen::Vector3d m;
    for (int i = 0; i < 3; ++i) m[i] = x(0, i) + p.sigma_r_m[i] * n01(rng);  // eq. (9)
    ASSERT_EQ(f.add_measurement(meas(t, static_cast<uint64_t>(j + 1), m), t + 0.02), MeasurementVerdict::kFused);
    if (j >= 20) {
      nis_sum += f.last_nis();
      ++nis_count;
    }
  }
  const double mean_nis = nis_sum / nis_count;
  RecordProperty("mean_nis", std::to_string(mean_nis));
  EXPECT_GE(mean_nis, 2.7);
  EXPECT_LE(mean_nis, 3.3);
}

// ---------------------------------------------------------------------------
// Gating: every rejected measurement is counted and leaves the state alone
// ---------------------------------------------------------------------------

class TargetEstimatorGating : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(f_.add_measurement(meas(0.00, 1, {1.0, 0.0, 0.2}), 0.04), MeasurementVerdict::kFused);
    ASSERT_EQ(f_.add_measurement(meas(0.05, 2, {1.0, 0.02, 0.2}), 0.09), MeasurementVerdict::kFused);
    ASSERT_EQ(f_.add_measurement(meas(0.10, 3, {1.0, 0.04, 0.21}), 0.12), MeasurementVerdict::kFused);
  }

  /// Offers `m` at `now`; checks the verdict, that exactly `counter` went up by
  /// one and that the state predicted to t = 0.12 is unchanged.
  void expect_rejected(const Measurement& m, double now, MeasurementVerdict verdict,
                       uint64_t gaze::EstimatorCounters::*counter) {
    f_.predict_to(0.12);
    const TargetEstimator::State x_before = f_.state();
    const TargetEstimator::Cov p_before = f_.covariance();
    const Eigen::Vector3d pred_before = f_.prediction_m();
    const gaze::EstimatorCounters c_before = f_.counters();
    const double t_fusion_before = f_.last_fusion_time_s();

    EXPECT_EQ(f_.add_measurement(m, now), verdict) << gaze::to_string(verdict);

    f_.predict_to(0.12);
    EXPECT_EQ(f_.state(), x_before);
    EXPECT_EQ(f_.covariance(), p_before);
    EXPECT_EQ(f_.prediction_m(), pred_before);
    EXPECT_EQ(f_.last_fusion_time_s(), t_fusion_before);
    const gaze::EstimatorCounters& c = f_.counters();
    EXPECT_EQ(c.*counter, c_before.*counter + 1);
    EXPECT_EQ(c.fused, c_before.fused);
    EXPECT_EQ(c.rejected(), c_before.rejected() + 1);
  }

  TargetEstimator f_{EstimatorParams{}};
};

TEST_F(TargetEstimatorGating, NaNPosition) {
  expect_rejected(meas(0.11, 4, {std::nan(""), 0.0, 0.2}), 0.12, MeasurementVerdict::kRejectedNotFinite,
                  &gaze::EstimatorCounters::rejected_not_finite);
  expect_rejected(meas(0.11, 4, {1.0, std::numeric_limits<double>::infinity(), 0.2}), 0.12,
                  MeasurementVerdict::kRejectedNotFinite, &gaze::EstimatorCounters::rejected_not_finite);
}

TEST_F(TargetEstimatorGating, InfiniteCaptureTime) {
  expect_rejected(meas(std::numeric_limits<double>::infinity(), 4, {1.0, 0.0, 0.2}), 0.12,
                  MeasurementVerdict::kRejectedNotFinite, &gaze::EstimatorCounters::rejected_not_finite);
  expect_rejected(meas(std::nan(""), 4, {1.0, 0.0, 0.2}), 0.12, MeasurementVerdict::kRejectedNotFinite,
                  &gaze::EstimatorCounters::rejected_not_finite);
}

TEST_F(TargetEstimatorGating, DuplicateSequenceNumber) {
  expect_rejected(meas(0.11, 3, {1.0, 0.05, 0.2}), 0.12, MeasurementVerdict::kRejectedDuplicate,
                  &gaze::EstimatorCounters::rejected_duplicate);
}

TEST_F(TargetEstimatorGating, DuplicateCaptureTime) {
  expect_rejected(meas(0.10, 4, {1.0, 0.05, 0.2}), 0.12, MeasurementVerdict::kRejectedDuplicate,
                  &gaze::EstimatorCounters::rejected_duplicate);
}

TEST_F(TargetEstimatorGating, OutOfOrder) {
  expect_rejected(meas(0.08, 4, {1.0, 0.03, 0.2}), 0.12, MeasurementVerdict::kRejectedOutOfOrder,
                  &gaze::EstimatorCounters::rejected_out_of_order);
}

TEST_F(TargetEstimatorGating, TooOld) {
  // Captured after the last fused one (0.10), but 0.6 s old at arrival (> max_age_s = 0.5).
  expect_rejected(meas(0.40, 4, {1.0, 0.03, 0.2}), 1.0, MeasurementVerdict::kRejectedTooOld,
                  &gaze::EstimatorCounters::rejected_too_old);
}

TEST_F(TargetEstimatorGating, Future) {
  // Captured 10 ms after "now" (> max_future_s = 5 ms).
  expect_rejected(meas(0.13, 4, {1.0, 0.03, 0.2}), 0.12, MeasurementVerdict::kRejectedFuture,
                  &gaze::EstimatorCounters::rejected_future);
}

TEST_F(TargetEstimatorGating, AValidMeasurementIsStillFusedAfterRejections) {
  f_.add_measurement(meas(0.08, 4, {1.0, 0.03, 0.2}), 0.12);
  f_.add_measurement(meas(0.11, 3, {1.0, 0.05, 0.2}), 0.12);
  f_.predict_to(0.16);
  const TargetEstimator::State before = f_.state();
  EXPECT_EQ(f_.add_measurement(meas(0.15, 5, {1.0, 0.06, 0.2}), 0.16), MeasurementVerdict::kFused);
  f_.predict_to(0.16);
  EXPECT_NE(f_.state(), before);
  EXPECT_EQ(f_.counters().fused, 4u);
  EXPECT_EQ(f_.counters().rejected(), 2u);
  EXPECT_DOUBLE_EQ(f_.last_fusion_time_s(), 0.15);
}

TEST(TargetEstimatorGatingBeforeInit, RejectedMeasurementDoesNotInitialise) {
  TargetEstimator f{EstimatorParams{}};
  EXPECT_EQ(f.add_measurement(meas(0.0, 1, {std::nan(""), 0.0, 0.0}), 0.0), MeasurementVerdict::kRejectedNotFinite);
  EXPECT_EQ(f.add_measurement(meas(1.0, 1, {1.0, 0.0, 0.0}), 0.0), MeasurementVerdict::kRejectedFuture);
  EXPECT_FALSE(f.initialised());
  EXPECT_EQ(f.add_measurement(meas(0.0, 1, {1.0, 0.0, 0.0}), 0.0), MeasurementVerdict::kFused);
  EXPECT_TRUE(f.initialised());
}

// ---------------------------------------------------------------------------
// Fusion at the capture time vs at the arrival time (paper)
// ---------------------------------------------------------------------------

struct LatencyRun {
  double mean_norm_capture = 0.0, mean_norm_arrival = 0.0;  // mean |estimate - truth| [m]
  Eigen::Vector3d bias_capture = Eigen::Vector3d::Zero(), bias_arrival = Eigen::Vector3d::Zero();  // mean error [m]
};

/// Both filters (fuse at capture / at arrival) on the same constant-velocity
/// target seen with 80 ms latency, compared at the control instants t_k >= 2 s.
LatencyRun run_latency(double noise_scale) {
  EstimatorParams at_capture;
  at_capture.fuse_at_capture = true;
  EstimatorParams at_arrival = at_capture;
  at_arrival.fuse_at_capture = false;
  TargetEstimator fc(at_capture), fa(at_arrival);

  const Eigen::Vector3d p0(1.1, -0.4, 0.1), v(0.0, 0.8, 0.3);  // constant velocity
  auto truth = [&](double t) -> Eigen::Vector3d { return p0 + v * t; };
  std::mt19937_64 rng(77);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double T = 0.03, latency = 0.080, period = 0.050, phase = 0.013;
  std::vector<Measurement> in_flight;
  double next_capture = phase;
  uint64_t seq = 0;
  LatencyRun r;
  int n = 0;
  for (int k = 0; k <= 200; ++k) {  // 6 s
    const double t_k = k * T;
    while (next_capture <= t_k) {
      Eigen::Vector3d m = truth(next_capture);
      for (int i = 0; i < 3; ++i) m[i] += noise_scale * at_capture.sigma_r_m[i] * n01(rng);
      in_flight.push_back(meas(next_capture, ++seq, m));
      next_capture += period;
    }
    for (auto it = in_flight.begin(); it != in_flight.end();) {
      if (it->capture_time_s + latency <= t_k) {
        EXPECT_EQ(fc.add_measurement(*it, t_k), MeasurementVerdict::kFused);
        EXPECT_EQ(fa.add_measurement(*it, t_k), MeasurementVerdict::kFused);
        it = in_flight.erase(it);
      } else {
        ++it;
      }
    }
    fc.predict_to(t_k);
    fa.predict_to(t_k);
    if (t_k >= 2.0) {
      const Eigen::Vector3d ec = fc.estimate_m() - truth(t_k), ea = fa.estimate_m() - truth(t_k);
      r.mean_norm_capture += ec.norm();
      r.mean_norm_arrival += ea.norm();
      r.bias_capture += ec;
      r.bias_arrival += ea;
      ++n;
    }
  }
  r.mean_norm_capture /= n;
  r.mean_norm_arrival /= n;
  r.bias_capture /= n;
  r.bias_arrival /= n;
  return r;
}

TEST(TargetEstimatorLatency, FusingAtCaptureRemovesTheLatencyLag) {
  // Noiseless camera: only the latency separates the two.
  const LatencyRun r = run_latency(0.0);
  RecordProperty("mean_error_capture_m", std::to_string(r.mean_norm_capture));
  RecordProperty("mean_error_arrival_m", std::to_string(r.mean_norm_arrival));
  const double lag = std::hypot(0.8, 0.3) * 0.080;  // |v| * latency ~ 68 mm
  EXPECT_GT(r.mean_norm_arrival, 0.8 * lag);        // fused at arrival: lags by ~|v| latency
  EXPECT_LT(r.mean_norm_capture / r.mean_norm_arrival, 0.3);
  EXPECT_LT(r.mean_norm_capture, 1e-3);
}

TEST(TargetEstimatorLatency, FusingAtCaptureRemovesTheLagWithNoisyMeasurements) {
  // With the paper's sigma_R, the systematic lag (mean error vector) is what
  // fusing at the capture time removes. (The mean error norm is not compared:
  // with the default, loose sigma_Q the extrapolation from the capture time
  // to t_k amplifies the noise, see the report of this test.)
  const LatencyRun r = run_latency(1.0);
  RecordProperty("mean_error_capture_m", std::to_string(r.mean_norm_capture));
  RecordProperty("mean_error_arrival_m", std::to_string(r.mean_norm_arrival));
  RecordProperty("bias_capture_m", std::to_string(r.bias_capture.norm()));
  RecordProperty("bias_arrival_m", std::to_string(r.bias_arrival.norm()));
  EXPECT_LT(r.bias_capture.norm() / r.bias_arrival.norm(), 0.3);
  // The arrival bias points backward along the motion.
  EXPECT_LT(r.bias_arrival.dot(Eigen::Vector3d(0.0, 0.8, 0.3).normalized()), -0.05);
}

}  // namespace

// ---------------------------------------------------------------------------
// IMM (beyond the paper): a static model mixed with the paper's adaptive one
// ---------------------------------------------------------------------------

EstimatorParams imm_params() {
  EstimatorParams p;
  p.imm = true;
  p.imm_steady_sigma_q = 0.005;
  p.imm_stay_steady = 0.95;
  p.imm_stay_manoeuvre = 0.95;
  p.rest_b_sigma_q = 0.5;
  p.rest_speed_mps = 0.5;
  return p;
}

TEST(TargetEstimatorImm, TracksANoiselessConstantAccelerationTargetAsThePaperFilterDoes) {
  // On a moving target the static model's likelihood vanishes: the estimate
  // is the manoeuvring model's (the static model's residual weight, >= 1e-6
  // and renewed by the switching, leaves a bias far below the camera noise).
  TargetEstimator f(imm_params());
  const CaTruth truth;
  int checked = 0;
  feed(f, [&](double t) { return truth.at(t); }, 4.2, 0.0, 1, [&](double t_k, const TargetEstimator& e) {
    if (t_k < 3.0) return;
    ++checked;
    EXPECT_LT((e.estimate_m() - truth.at(t_k)).norm(), 5e-4) << "t = " << t_k;
    EXPECT_LT((e.prediction_m() - truth.at(t_k + 0.03)).norm(), 5e-4) << "t = " << t_k;
    EXPECT_LT(e.steady_probability(), 0.01) << "t = " << t_k;
  });
  EXPECT_GT(checked, 30);
}

TEST(TargetEstimatorImm, SmoothsARestingTargetFarBetterThanThePaperFilter) {
  // A target at rest with the paper's sigma_R: the IMM settles on the static
  // model (probability > 0.9) and its error is a fraction of the paper
  // filter's, whose extrapolated velocity noise moves the estimate.
  EstimatorParams paper = imm_params();
  paper.imm = false;
  const Eigen::Vector3d p(1.1, 0.3, 0.25);
  for (uint64_t seed : {1u, 2u, 3u}) {
    TargetEstimator fi(imm_params()), fp(paper);
    double sq_imm = 0.0, sq_paper = 0.0, min_steady = 1.0;
    int n = 0;
    auto at = [&](double) { return p; };
    feed(fi, at, 6.0, 1.0, seed, [&](double t_k, const TargetEstimator& e) {
      if (t_k < 2.0) return;
      sq_imm += (e.estimate_m() - p).squaredNorm();
      min_steady = std::min(min_steady, e.steady_probability());
      ++n;
    });
    feed(fp, at, 6.0, 1.0, seed, [&](double t_k, const TargetEstimator& e) {
      if (t_k >= 2.0) sq_paper += (e.estimate_m() - p).squaredNorm();
    });
    const double rms_imm = std::sqrt(sq_imm / n), rms_paper = std::sqrt(sq_paper / n);
    std::printf("seed %llu: resting target, estimate error rms IMM %.1f mm, paper filter %.1f mm\n",
                static_cast<unsigned long long>(seed), 1e3 * rms_imm, 1e3 * rms_paper);
    EXPECT_LT(rms_imm, 0.4 * rms_paper) << "seed " << seed;
    EXPECT_LT(rms_imm, 0.008) << "seed " << seed;  // below one measurement's sigma_R (18.9 mm in 3-D)
    EXPECT_GT(min_steady, 0.5) << "seed " << seed;
  }
}

TEST(TargetEstimatorImm, ATargetThatMovesOffIsFollowedAtOnce) {
  // At rest for 2 s, then off at 8 m/s^2 along y: within 0.2 s of the start
  // the manoeuvring model has taken over, and from then on the estimate is
  // within 15 mm of the paper filter's distance to the truth.
  EstimatorParams paper = imm_params();
  paper.imm = false;
  const Eigen::Vector3d p0(1.1, -0.3, 0.2);
  auto truth = [&](double t) -> Eigen::Vector3d {
    const double s = t > 2.0 ? 0.5 * 8.0 * (t - 2.0) * (t - 2.0) : 0.0;
    return p0 + Eigen::Vector3d(0.0, s, 0.0);
  };
  TargetEstimator fi(imm_params()), fp(paper);
  std::vector<double> err_imm, err_paper, steady;
  feed(fi, truth, 2.6, 1.0, 5, [&](double t_k, const TargetEstimator& e) {
    if (t_k >= 2.0) {
      err_imm.push_back((e.estimate_m() - truth(t_k)).norm());
      steady.push_back(e.steady_probability());
    }
  });
  feed(fp, truth, 2.6, 1.0, 5, [&](double t_k, const TargetEstimator& e) {
    if (t_k >= 2.0) err_paper.push_back((e.estimate_m() - truth(t_k)).norm());
  });
  ASSERT_EQ(err_imm.size(), err_paper.size());
  EXPECT_GT(steady.front(), 0.5) << "at rest before the start";
  const size_t after_200ms = 7;  // cycles of 30 ms
  for (size_t k = after_200ms; k < steady.size(); ++k) {
    EXPECT_LT(steady[k], 0.1) << "cycle " << k << " after the start";
    EXPECT_LT(err_imm[k], err_paper[k] + 0.015) << "cycle " << k << " after the start";
  }
}

// The smooth model (full_controller.imm_smooth_sigma_q): a third model for
// slow, steady motion, between the steady and the manoeuvring one.
EstimatorParams imm3_params() {
  EstimatorParams p = imm_params();
  p.imm_smooth_sigma_q = {0.03, 0.0, 0.0};
  p.imm_stay_smooth = 0.99;
  p.imm_enter_smooth = 0.0;
  return p;
}

struct Drift {  // a slow ellipse, 0.1 m/s, 13 s a turn, at 1.1 m (the suite's drift class)
  Eigen::Vector3d at(double t) const {
    const double w = 2.0 * std::numbers::pi / 13.0;
    return {1.1, 0.2 * std::cos(w * t), 0.15 + 0.12 * std::sin(w * t)};
  }
};

/// rms of the estimate at t_k against the truth after t_from, and the mean smooth probability.
template <class Truth>
std::pair<double, double> estimate_rms(const EstimatorParams& p, Truth truth, double t_end, double t_from, uint64_t seed) {
  TargetEstimator f(p);
  double sq = 0.0, smooth = 0.0;
  int n = 0;
  feed(f, [&](double t) { return truth(t); }, t_end, 1.0, seed, [&](double t_k, const TargetEstimator& e) {
    if (t_k < t_from) return;
    sq += (e.estimate_m() - truth(t_k)).squaredNorm();
    smooth += e.smooth_probability();
    ++n;
  });
  return {std::sqrt(sq / n), smooth / n};
}

TEST(TargetEstimatorImmSmooth, FollowsASlowDriftWithFarLessErrorThanTwoModels) {
  // The steady model holds a 0.1 m/s drift back (its position is pinned) and
  // the manoeuvring one follows it with the noise a 2 m/s hand needs: the
  // smooth model takes over and the estimate error falls to about half.
  const Drift d;
  for (uint64_t seed : {1u, 2u, 3u}) {
    const auto [rms3, smooth3] = estimate_rms(imm3_params(), [&](double t) { return d.at(t); }, 20.0, 4.0, seed);
    const auto [rms2, smooth2] = estimate_rms(imm_params(), [&](double t) { return d.at(t); }, 20.0, 4.0, seed);
    std::printf("seed %llu: drift, estimate error rms three models %.1f mm (smooth %.2f), two %.1f mm\n",
                static_cast<unsigned long long>(seed), 1e3 * rms3, smooth3, 1e3 * rms2);
    EXPECT_LT(rms3, 0.7 * rms2) << "seed " << seed;
    EXPECT_GT(smooth3, 0.5) << "seed " << seed;
    EXPECT_EQ(smooth2, 0.0) << "two models have no smooth probability";
  }
}

TEST(TargetEstimatorImmSmooth, AManoeuvringTargetIsNotHandedToTheSmoothModel) {
  // A 1 Hz, 0.2 m sine (1.26 m/s, jerk 50 m/s^3): the smooth model cannot
  // follow it; its probability stays low and the estimate is the two-model
  // one within 5 %.
  auto sine = [](double t) { return Eigen::Vector3d(1.1, 0.2 * std::sin(2.0 * std::numbers::pi * t), 0.15); };
  for (uint64_t seed : {1u, 2u}) {
    const auto [rms3, smooth3] = estimate_rms(imm3_params(), sine, 8.0, 2.0, seed);
    const auto [rms2, smooth2] = estimate_rms(imm_params(), sine, 8.0, 2.0, seed);
    std::printf("seed %llu: 1 Hz sine, estimate error rms three models %.1f mm (smooth %.3f), two %.1f mm\n",
                static_cast<unsigned long long>(seed), 1e3 * rms3, smooth3, 1e3 * rms2);
    EXPECT_LT(smooth3, 0.1) << "seed " << seed;
    EXPECT_LT(rms3, 1.05 * rms2) << "seed " << seed;
  }
}

TEST(TargetEstimatorImmSmooth, OffIsTheTwoModelFilterWhateverItsOtherKeys) {
  // imm_smooth_sigma_q = 0: the smooth model takes no part, its other keys
  // change nothing, and a target at rest is still the steady model's.
  EstimatorParams a = imm_params(), b = imm_params();
  b.imm_stay_smooth = 0.6;
  b.imm_enter_smooth = 0.04;
  TargetEstimator fa(a), fb(b);
  const Drift d;
  feed(fa, [&](double t) { return d.at(t); }, 5.0, 1.0, 7, [](double, const TargetEstimator&) {});
  feed(fb, [&](double t) { return d.at(t); }, 5.0, 1.0, 7, [](double, const TargetEstimator&) {});
  EXPECT_EQ(fa.state(), fb.state());
  EXPECT_EQ(fa.smooth_probability(), 0.0);
  // With it on, a resting target still settles on the steady model.
  TargetEstimator f3(imm3_params());
  const Eigen::Vector3d p(1.1, 0.3, 0.25);
  double min_steady = 1.0;
  feed(f3, [&](double) { return p; }, 6.0, 1.0, 3, [&](double t_k, const TargetEstimator& e) {
    if (t_k >= 2.0) min_steady = std::min(min_steady, e.steady_probability());
  });
  EXPECT_GT(min_steady, 0.5);
  EXPECT_LE(f3.steady_probability() + f3.smooth_probability(), 1.0);
  EXPECT_GE(f3.smooth_probability(), 1e-6 * 0.5);  // kept alive at its floor
}

TEST(TargetEstimatorImm, AddedVelocityMovesEveryMovingModelAndThePrediction) {
  // add_velocity (the egomotion fallback): the estimate's velocity changes by
  // dv at once, the next fusions start from it, and the prediction over T
  // moves by dv T; non-finite dv and an empty filter are left alone.
  for (bool imm : {false, true}) {
    EstimatorParams p = imm3_params();
    p.imm = imm;
    TargetEstimator f(p), g(p);
    const CaTruth truth;
    feed(f, [&](double t) { return truth.at(t); }, 2.0, 1.0, 3, [](double, const TargetEstimator&) {});
    feed(g, [&](double t) { return truth.at(t); }, 2.0, 1.0, 3, [](double, const TargetEstimator&) {});
    const Eigen::Vector3d dv(0.3, -0.5, 0.2);
    g.add_velocity(dv);
    EXPECT_NEAR((g.velocity_mps() - f.velocity_mps() - dv).norm(), 0.0, 1e-12) << "imm " << imm;
    f.predict_to(2.1);
    g.predict_to(2.1);
    EXPECT_GT((g.estimate_m() - f.estimate_m()).dot(dv), 0.0) << "imm " << imm;
    g.add_velocity(Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0));
    EXPECT_TRUE(g.state().allFinite());
  }
  // A resting target (the steady model's) in a frame that starts to move: the
  // manoeuvring model takes it over with the velocity.
  {
    TargetEstimator r(imm3_params());
    const Eigen::Vector3d p(1.1, 0.3, 0.25);
    feed(r, [&](double) { return p; }, 3.0, 1.0, 4, [](double, const TargetEstimator&) {});
    ASSERT_GT(r.steady_probability(), 0.5);
    r.add_velocity(Eigen::Vector3d(0.0, 0.01, 0.0));  // below 0.05 m/s: a still base, nothing moves over
    EXPECT_GT(r.steady_probability(), 0.5);
    r.add_velocity(Eigen::Vector3d(0.0, 0.6, 0.0));
    EXPECT_LT(r.steady_probability(), 1e-5);
    r.predict_to(3.1);
    EXPECT_NEAR(r.velocity_mps()[1], 0.61, 0.05);
  }
  TargetEstimator empty(imm3_params());
  empty.add_velocity(Eigen::Vector3d(1.0, 0.0, 0.0));
  EXPECT_FALSE(empty.initialised());
}

TEST(TargetEstimatorImm, RejectsBadMeasurementsLikeThePaperFilter) {
  TargetEstimator f(imm_params());
  ASSERT_EQ(f.add_measurement(meas(0.00, 1, {1.0, 0.0, 0.2}), 0.04), MeasurementVerdict::kFused);
  ASSERT_EQ(f.add_measurement(meas(0.05, 2, {1.0, 0.0, 0.2}), 0.09), MeasurementVerdict::kFused);
  f.predict_to(0.12);
  const TargetEstimator::State before = f.state();
  Measurement bad = meas(0.10, 3, {std::numeric_limits<double>::quiet_NaN(), 0.0, 0.2});
  EXPECT_EQ(f.add_measurement(bad, 0.12), MeasurementVerdict::kRejectedNotFinite);
  EXPECT_EQ(f.add_measurement(meas(0.05, 3, {1.0, 0.0, 0.2}), 0.12), MeasurementVerdict::kRejectedDuplicate);
  EXPECT_EQ(f.add_measurement(meas(0.02, 4, {1.0, 0.0, 0.2}), 0.12), MeasurementVerdict::kRejectedOutOfOrder);
  f.predict_to(0.12);
  EXPECT_EQ(f.state(), before);
  // A wild but finite measurement is fused without breaking the filter.
  EXPECT_EQ(f.add_measurement(meas(0.10, 5, {1e3, -1e3, 1e3}), 0.12), MeasurementVerdict::kFused);
  f.predict_to(0.15);
  EXPECT_TRUE(f.state().allFinite());
  EXPECT_TRUE(f.covariance().allFinite());
  EXPECT_GE(f.steady_probability(), 0.0);
  EXPECT_LE(f.steady_probability(), 1.0);
}

namespace {

// Beyond the paper (full_controller.jump_reset_nis): a jump restarts the
// filter at the new point; smooth noisy motion never does.
TEST(TargetEstimatorJumpReset, AJumpStartsAfreshWithoutOvershootAndSmoothMotionNever) {
  EstimatorParams p;
  p.imm = true;
  p.rest_b_sigma_q = 0.5;
  p.rest_speed_mps = 0.5;
  p.jump_reset_nis = 100.0;
  EstimatorParams off = p;
  off.jump_reset_nis = 0.0;
  TargetEstimator e(p), e_off(off);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  uint64_t seq = 0;
  auto feed = [&](double t, const Eigen::Vector3d& truth) {
    Measurement m;
    m.capture_time_s = t;
    m.seq = ++seq;
    m.p_m = truth + Eigen::Vector3d(p.sigma_r_m[0] * n(rng), p.sigma_r_m[1] * n(rng), p.sigma_r_m[2] * n(rng));
    EXPECT_EQ(e.add_measurement(m, t + 0.04), MeasurementVerdict::kFused);
    e_off.add_measurement(m, t + 0.04);
  };
  const Eigen::Vector3d a(1.1, 0.0, 0.15), b(1.1, 0.3, 0.0);
  double t = 0.0;
  for (; t < 2.0; t += 0.05) feed(t, a);
  EXPECT_EQ(e.counters().jump_resets, 0u);
  feed(t, b);  // 34 cm: about 30 sigma
  t += 0.05;
  EXPECT_EQ(e.counters().jump_resets, 1u);
  EXPECT_EQ(e.counters().fused, e_off.counters().fused);  // a reset is a fusion, not a rejection
  // After the jump the estimate (predicted 90 ms on) stays near b; without the reset it overshoots.
  double worst = 0.0, worst_off = 0.0;
  for (int k = 0; k < 10; ++k, t += 0.05) {
    feed(t, b);
    e.predict_to(t + 0.09);
    e_off.predict_to(t + 0.09);
    worst = std::max(worst, (e.estimate_m() - b).norm());
    worst_off = std::max(worst_off, (e_off.estimate_m() - b).norm());
  }
  EXPECT_LT(worst, 0.05);
  EXPECT_GT(worst_off, 1.5 * worst);
  EXPECT_EQ(e.counters().jump_resets, 1u);
  // Fast smooth motion with the camera's noise: a 2 m/s circle, no reset.
  TargetEstimator s(p);
  for (double u = 0.0; u < 10.0; u += 0.05) {
    Measurement m;
    m.capture_time_s = u;
    m.seq = static_cast<uint64_t>(u * 20.0) + 1;
    m.p_m = a + 0.3 * Eigen::Vector3d(0.0, std::cos(6.67 * u), std::sin(6.67 * u)) +
            Eigen::Vector3d(p.sigma_r_m[0] * n(rng), p.sigma_r_m[1] * n(rng), p.sigma_r_m[2] * n(rng));
    s.add_measurement(m, u + 0.04);
  }
  EXPECT_EQ(s.counters().jump_resets, 0u);
}

}  // namespace
