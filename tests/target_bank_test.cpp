// The controller's targets (target_bank.hpp, docs/GOALS.md "Several
// targets"): slot handling (claim, eviction, refusal, the tracked target
// kept), the intake of observations and of the ideal-sensing truth, the
// counts, and the restarts. No head model, no simulator.
#include "gaze/target_bank.hpp"

#include <gtest/gtest.h>

#include <cstdint>

namespace {

using namespace gaze;

Measurement obs(uint32_t id, double t_s, uint64_t seq, const Eigen::Vector3d& p = {1.0, 0.1, 0.2}) {
  Measurement m;
  m.target_id = id;
  m.capture_time_s = t_s;
  m.seq = seq;
  m.p_m = p;
  return m;
}

constexpr uint32_t kNone = UINT32_MAX;

// Catches: a new id not given a free slot, two slots for one id, an unknown
// id found.
TEST(TargetBank, NewIdsTakeFreeSlotsAndKeepThem) {
  TargetBank bank(EstimatorParams{}, 3, 2.0);
  EXPECT_EQ(bank.slots().size(), 3U);
  EXPECT_EQ(bank.find(4), nullptr);
  TargetSlot* a = bank.claim(4, 0.0, kNone);
  ASSERT_NE(a, nullptr);
  EXPECT_TRUE(a->used);
  EXPECT_EQ(a->id, 4U);
  EXPECT_EQ(a, &bank.slots()[0]);
  EXPECT_EQ(bank.claim(4, 0.1, kNone), a);
  TargetSlot* b = bank.claim(9, 0.1, kNone);
  EXPECT_EQ(b, &bank.slots()[1]);
  EXPECT_EQ(bank.find(9), b);
  EXPECT_EQ(bank.find(5), nullptr);
  EXPECT_EQ(bank.counters().rejected_no_target_slot, 0U);
}

// Catches: a fused observation not stamped on its slot, a refused one
// stamped, a lost target not cleared by its return, target_known ignoring
// target_memory_s.
TEST(TargetBank, FusedObservationsStampTheSlot) {
  TargetBank bank(EstimatorParams{}, 2, 2.0);
  TargetSlot* s = bank.claim(1, 0.05, kNone);
  ASSERT_NE(s, nullptr);
  s->lost = true;
  EXPECT_EQ(bank.fuse(*s, obs(1, 0.01, 1), 0.05, nullptr), MeasurementVerdict::kFused);
  EXPECT_EQ(s->last_capture_s, 0.01);
  EXPECT_EQ(s->last_arrival_s, 0.05);
  EXPECT_FALSE(s->lost);
  EXPECT_TRUE(s->estimator.initialised());
  EXPECT_EQ(bank.fuse(*s, obs(1, 0.01, 1), 0.08, nullptr), MeasurementVerdict::kRejectedDuplicate);
  EXPECT_EQ(s->last_arrival_s, 0.05);
  EXPECT_TRUE(bank.known(1, 2.05));
  EXPECT_FALSE(bank.known(1, 2.06));
  EXPECT_FALSE(bank.known(2, 0.1));
  EXPECT_EQ(bank.counters().fused, 1U);
  EXPECT_EQ(bank.counters().rejected_duplicate, 1U);
}

// Catches: a recently seen target's slot taken by a newcomer, the tracked
// target's slot taken however old, an eviction that is not the longest
// unseen, the evicted estimator's counts lost, a refusal not counted.
TEST(TargetBank, AFullBankEvictsOnlyForgottenUntrackedTargets) {
  TargetBank bank(EstimatorParams{}, 2, 1.0);
  TargetSlot* a = bank.claim(1, 0.0, kNone);
  bank.fuse(*a, obs(1, 0.0, 1), 0.0, nullptr);
  TargetSlot* b = bank.claim(2, 0.5, kNone);
  bank.fuse(*b, obs(2, 0.5, 1), 0.5, nullptr);
  // Both seen within the memory: a third is refused and counted.
  EXPECT_EQ(bank.claim(3, 0.9, kNone), nullptr);
  EXPECT_EQ(bank.counters().rejected_no_target_slot, 1U);
  // Target 1 forgotten (1.2 s > 1 s) but tracked: kept.
  EXPECT_EQ(bank.claim(3, 1.2, 1), nullptr);
  EXPECT_EQ(bank.counters().rejected_no_target_slot, 2U);
  // Not tracked: its slot goes to target 3, a fresh estimator, counts kept.
  TargetSlot* c = bank.claim(3, 1.2, 2);
  EXPECT_EQ(c, a);
  EXPECT_EQ(c->id, 3U);
  EXPECT_FALSE(c->estimator.initialised());
  EXPECT_EQ(c->last_arrival_s, -1e300);
  EXPECT_EQ(bank.find(1), nullptr);
  EXPECT_EQ(bank.counters().fused, 2U);
  // Both forgotten: the one seen longest ago goes (target 3 was never fused).
  TargetSlot* d = bank.claim(4, 5.0, kNone);
  EXPECT_EQ(d, c);
}

// Catches: the estimator of the tracked target not the one answered, or no
// answer for a target that has none yet.
TEST(TargetBank, EstimatorOfFallsBackToTheFirstSlot) {
  TargetBank bank(EstimatorParams{}, 2, 2.0);
  TargetSlot* a = bank.claim(7, 0.0, kNone);
  TargetSlot* b = bank.claim(8, 0.0, kNone);
  bank.fuse(*b, obs(8, 0.0, 1), 0.0, nullptr);
  EXPECT_EQ(&bank.estimator_of(8), &b->estimator);
  EXPECT_EQ(&bank.estimator_of(7), &a->estimator);
  EXPECT_EQ(&bank.estimator_of(99), &bank.slots().front().estimator);
}

// Catches: an observation fused in B while the filters run in W, the base
// pose of the wrong instant, the truth's velocity without the base's motion.
TEST(TargetBank, ABasePoseTakesTheIntakeIntoTheWorldFrame) {
  BaseMotion base;
  base.R_wb = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  base.p_wb_m = Eigen::Vector3d(0.2, -0.1, 0.05);
  base.omega_w_radps = Eigen::Vector3d(0.0, 0.0, 0.5);
  base.v_w_mps = Eigen::Vector3d(0.1, 0.0, 0.0);
  TargetBank bank(EstimatorParams{}, 1, 2.0);
  TargetSlot* s = bank.claim(0, 0.0, kNone);
  const Eigen::Vector3d p_b(1.0, 0.2, 0.1);
  ASSERT_EQ(bank.fuse(*s, obs(0, 0.0, 1, p_b), 0.0, &base), MeasurementVerdict::kFused);
  s->estimator.predict_to(0.0);
  EXPECT_LT((s->estimator.estimate_m() - to_world(base, p_b)).norm(), 1e-12);

  const Eigen::Vector3d v_b(0.0, 0.3, 0.0), a_b(0.0, 0.0, 1.0);
  bank.set_truth(*s, 1.0, p_b, v_b, a_b, &base);
  EXPECT_EQ(s->last_capture_s, 1.0);
  EXPECT_EQ(s->last_arrival_s, 1.0);
  s->estimator.predict_to(1.0);
  EXPECT_LT((s->estimator.estimate_m() - to_world(base, p_b)).norm(), 1e-12);
  const Eigen::Vector3d v_w = (s->estimator.prediction_m() - s->estimator.estimate_m()) / EstimatorParams{}.period_s;
  EXPECT_LT((v_w - world_velocity(base, p_b, v_b)).norm(), 0.05);  // the prediction also carries the acceleration
  bank.set_truth(*s, 2.0, p_b, v_b, a_b, nullptr);
  s->estimator.predict_to(2.0);
  EXPECT_LT((s->estimator.estimate_m() - p_b).norm(), 1e-12);
}

// Catches: a restart that skips a used slot or touches a free one.
TEST(TargetBank, ResetAllRestartsEveryUsedEstimator) {
  TargetBank bank(EstimatorParams{}, 3, 2.0);
  TargetSlot* a = bank.claim(1, 0.0, kNone);
  TargetSlot* b = bank.claim(2, 0.0, kNone);
  bank.fuse(*a, obs(1, 0.0, 1), 0.0, nullptr);
  bank.fuse(*b, obs(2, 0.0, 1), 0.0, nullptr);
  bank.reset_all();
  EXPECT_FALSE(a->estimator.initialised());
  EXPECT_FALSE(b->estimator.initialised());
  EXPECT_TRUE(a->used);
  EXPECT_FALSE(bank.slots()[2].used);
  EXPECT_EQ(bank.counters().fused, 2U);  // counts survive a restart
}

}  // namespace
