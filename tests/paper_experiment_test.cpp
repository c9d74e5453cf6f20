// The paper's experiment (Sect. IV, Figs. 11-14) reproduced in the closed-loop
// simulator: the five controller variants on the paper's trajectory with a
// fixed seed, and each effect the paper reports as an assertion on measured
// numbers. docs/PAPER_RESULTS.md has the table these numbers come from.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"

#include <gtest/gtest.h>

#include <map>

namespace {

struct Run {
  gaze::SimSummary summary;
};

class PaperExperiment : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    config_ = new gaze::GazeConfig(gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml"));
    runs_ = new std::map<gaze::Variant, gaze::SimSummary>();
    for (gaze::Variant v : {gaze::Variant::kFeedback, gaze::Variant::kFeedforward, gaze::Variant::kAdaptive,
                            gaze::Variant::kWeighted, gaze::Variant::kFull}) {
      (*runs_)[v] = run(v, *config_);
    }
  }
  static void TearDownTestSuite() {
    delete runs_;
    delete config_;
  }
  static gaze::SimSummary run(gaze::Variant v, gaze::GazeConfig c) {
    gaze::apply_variant(v, c.controller);
    const auto traj = gaze::make_trajectory("paper", c);
    gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
    return sim.run(gaze::to_string(v));
  }
  static const gaze::SimSummary& at(gaze::Variant v) { return runs_->at(v); }

  static gaze::GazeConfig* config_;
  static std::map<gaze::Variant, gaze::SimSummary>* runs_;
};

gaze::GazeConfig* PaperExperiment::config_ = nullptr;
std::map<gaze::Variant, gaze::SimSummary>* PaperExperiment::runs_ = nullptr;

using gaze::Variant;

TEST_F(PaperExperiment, TrajectoryHasDirectionReversals) {
  // The back-and-forth segment gives the motion direction changes of Fig. 11.
  EXPECT_GE(at(Variant::kFeedback).reversals, 3);
}

TEST_F(PaperExperiment, FeedforwardLowersErrorAtDirectionChanges) {
  // Paper (Fig. 11): about 5 deg less at motion direction changes.
  const auto& fb = at(Variant::kFeedback);
  const auto& ff = at(Variant::kFeedforward);
  EXPECT_LT(ff.reversal_error_deg, fb.reversal_error_deg - 5.0)
      << "feedback " << fb.reversal_error_deg << " deg, feedforward " << ff.reversal_error_deg << " deg";
  EXPECT_LT(ff.pointing_error_deg.rms, 0.6 * fb.pointing_error_deg.rms);
}

TEST_F(PaperExperiment, AdaptiveGainsLowerPeakErrors) {
  // Paper (Fig. 12): peak errors about 3 deg lower. Here the gain is smaller
  // (see docs/PAPER_RESULTS.md), but it is there in peak, p95 and rms.
  const auto& ff = at(Variant::kFeedforward);
  const auto& ad = at(Variant::kAdaptive);
  EXPECT_LT(ad.pointing_error_deg.max, ff.pointing_error_deg.max - 0.5);
  EXPECT_LT(ad.pointing_error_deg.p95, ff.pointing_error_deg.p95 - 0.2);
  EXPECT_LT(ad.pointing_error_deg.rms, ff.pointing_error_deg.rms);
}

TEST_F(PaperExperiment, WeightedPseudoinverseUsesTheEyesAndKeepsRollOffItsLimit) {
  // Paper (Fig. 13): the eyes (q5, q6) use clearly more of their range and
  // q2 avoids its lower position limit.
  const auto& ad = at(Variant::kAdaptive);
  const auto& w = at(Variant::kWeighted);
  for (size_t eye : {4u, 5u}) {
    EXPECT_GT(w.joint_range_used[eye], 1.25 * ad.joint_range_used[eye]) << "joint " << eye + 1;
  }
  const gaze::Joint& q2 = config_->head->joint(1);
  const double margin_unweighted = ad.joint_min_rad[1] - q2.q_min_rad;
  const double margin_weighted = w.joint_min_rad[1] - q2.q_min_rad;
  EXPECT_LT(margin_unweighted, 0.15) << "without W, q2 should come near its lower limit (as in the paper)";
  EXPECT_GT(margin_weighted, 0.3) << "with W, q2 should stay well off its lower limit";
  // The neck works less: its joints together use less range.
  EXPECT_LT(w.joint_range_used[0] + w.joint_range_used[1] + w.joint_range_used[2],
            ad.joint_range_used[0] + ad.joint_range_used[1] + ad.joint_range_used[2]);
}

TEST_F(PaperExperiment, SelfMotionBringsAComfortablePostureWhenTheTargetStops) {
  // Paper (Fig. 14). H0 cannot reach 0 while the gaze is held on an
  // off-centre target: the test asks that, within 2 s of the stop, at least
  // half of the reduction that self-motion achieves by the end has happened,
  // that H0 ends 35 % below its value at the stop, and that without
  // self-motion H0 does not fall like that.
  const auto& full = at(Variant::kFull);
  const auto& w = at(Variant::kWeighted);
  const double achieved = full.posture_cost_at_stop - full.posture_cost_final;
  EXPECT_GT(achieved, 0.0);
  EXPECT_LE(full.posture_cost_stop_plus_2s - full.posture_cost_final, 0.5 * achieved);
  EXPECT_LT(full.posture_cost_final, 0.65 * full.posture_cost_at_stop);
  EXPECT_LT(full.posture_cost_final, 0.8 * w.posture_cost_final);
  // ... while the head keeps looking at the target (rms over the rest period;
  // the peaks are the estimator's noise, see docs/PAPER_RESULTS.md).
  // The rest floor of sigma_Q (estimator.rest_b_sigma_q) keeps the head steady at rest: measured 0.97 deg.
  EXPECT_LT(full.pointing_error_after_stop_rms_deg, 1.0);
}

TEST_F(PaperExperiment, NoVariantViolatesALimit) {
  for (const auto& [v, s] : *runs_) {
    EXPECT_EQ(s.joint_limit_violations, 0) << gaze::to_string(v);
    EXPECT_EQ(s.velocity_limit_violations, 0) << gaze::to_string(v);
    EXPECT_EQ(s.observations_rejected, 0u) << gaze::to_string(v);
  }
}

TEST_F(PaperExperiment, FusingAtCaptureTimeBeatsFusingAtArrival) {
  // Beyond the paper: fusing at the capture time removes the vision latency
  // from the lag. Measured at 40 ms and 80 ms latency on the full controller.
  for (double latency : {0.040, 0.080}) {
    gaze::GazeConfig c = *config_;
    c.camera.latency_s = latency;
    c.controller.estimator.fuse_at_capture = true;
    const auto capture = run(Variant::kFull, c);
    c.controller.estimator.fuse_at_capture = false;
    const auto arrival = run(Variant::kFull, c);
    EXPECT_LT(capture.reversal_error_deg, arrival.reversal_error_deg) << "latency " << latency;
    EXPECT_LT(capture.pointing_error_deg.p95, arrival.pointing_error_deg.p95) << "latency " << latency;
  }
}

TEST_F(PaperExperiment, SameSeedSameResult) {
  const auto again = run(Variant::kFull, *config_);
  EXPECT_DOUBLE_EQ(again.pointing_error_deg.rms, at(Variant::kFull).pointing_error_deg.rms);
}

}  // namespace
