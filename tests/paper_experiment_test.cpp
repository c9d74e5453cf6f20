// The paper's experiment (Sect. IV, Figs. 11-14) reproduced in the closed-loop
// simulator: the five controller variants on the paper's trajectory with a
// fixed seed, and each effect the paper reports as an assertion on measured
// numbers. docs/PAPER_RESULTS.md has the table these numbers come from.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "gaze/inverse_kinematics.hpp"
#include "gaze/make_trajectory.hpp"
#include "gaze/posture.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>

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
  // Paper (Fig. 14). While the gaze holds the resting target, H0 cannot go
  // below the lowest H0 of all postures that look at it (the floor, from
  // gaze::comfortable_posture_on_target): at the end of the paper's
  // trajectory, 27 deg to the side, that floor is 0.0058, 39-48 % of H0 at the
  // stop (seeds 1-8), so "halved" is at the edge of what the geometry allows
  // there (measured: -54 % in 2 s; -48 to -57 % over seeds 1-8). The test asks
  // for most of the way to the floor within 2 s (measured 94 %; 92-95 % over
  // seeds 1-8), that without self-motion H0 does not fall like that, and that
  // the gaze stays on the target. The plain halving is the next test, where
  // the geometry always allows it.
  const auto& full = at(Variant::kFull);
  const auto& w = at(Variant::kWeighted);
  ASSERT_GT(full.posture_cost_floor, 0.0) << "the floor was not found";
  EXPECT_LT(full.posture_cost_floor, full.posture_cost_at_stop);
  EXPECT_GE(full.self_motion_progress_2s, 0.85)
      << "H0 at stop " << full.posture_cost_at_stop << ", 2 s later " << full.posture_cost_stop_plus_2s
      << ", floor " << full.posture_cost_floor;
  EXPECT_LT(full.posture_cost_final, 0.65 * full.posture_cost_at_stop);
  EXPECT_LT(full.posture_cost_final, 0.8 * w.posture_cost_final);
  EXPECT_LT(w.self_motion_progress_2s, 0.5) << "without self-motion the posture should not improve like that";
  // ... while the head keeps looking at the target, from 0.5 s after the stop
  // (the IMM filter's static model, estimator.imm: measured rms 0.25 deg,
  // p95 0.49 deg, one cycle of 150 at 1.03 deg; the paper's filter alone
  // gave 0.97 deg rms, 2.5 deg max).
  EXPECT_LT(full.pointing_error_after_stop_rms_deg, 0.5);
  EXPECT_LT(full.pointing_error_after_stop_p95_deg, 1.0);
  EXPECT_LT(full.pointing_error_after_stop_max_deg, 1.5);
}

// Fig. 14 in its plain form: the head looks at a resting target in an
// uncomfortable posture (neck turned one way, eyes the other, as a head is
// after a fast motion that the eyes took); self-motion at least halves H0
// within 2 s while the gaze stays on the target.
TEST_F(PaperExperiment, SelfMotionHalvesThePostureCostOfAnAwkwardGazeWithin2s) {
  gaze::GazeConfig c = *config_;
  gaze::apply_variant(Variant::kFull, c.controller);
  const gaze::HeadModel& m = *c.head;
  const Eigen::Vector3d target_m{1.10, 0.25, 0.25};
  // The awkward posture: the closest to "neck yawed 0.45 rad left, eyes
  // panned and tilted toward their limits" that looks exactly at the target.
  gaze::VecJ awkward = m.centre();
  awkward[2] += 0.45;
  awkward[4] -= 0.25;
  awkward[5] -= 0.45;
  const gaze::PostureSolution start = gaze::posture_on_target(m, target_m, awkward, awkward);
  ASSERT_TRUE(start.converged);
  const gaze::PostureSolution best = gaze::comfortable_posture_on_target(m, target_m, start.q_rad);
  ASSERT_TRUE(best.converged);
  const double h_start = gaze::posture_cost(m, start.q_rad);
  ASSERT_GT(h_start, 4.0 * best.cost) << "the start posture should be clearly awkward";

  c.sim_head.q_initial_rad = start.q_rad;
  c.sim.settle_s = 0.0;
  c.sim.duration_s = 4.0;
  const auto traj = gaze::make_static_trajectory(target_m);
  gaze::ClosedLoopSim sim(m, c.controller, c.sim_head, c.camera, *traj, c.sim);
  sim.run("full");
  double h_2s = -1.0, sq = 0.0;
  long n = 0;
  for (const gaze::CycleRecord& r : sim.records()) {
    if (r.t_s <= 2.0) h_2s = r.h0;
    if (r.t_s >= 0.2) {  // from the first fused observations on
      sq += r.pointing_error_rad * r.pointing_error_rad;
      ++n;
    }
  }
  const double rms_deg = std::sqrt(sq / static_cast<double>(n)) * 180.0 / std::numbers::pi;
  std::printf("awkward gaze: H0 %.4f -> %.4f after 2 s (floor %.4f, end %.4f); pointing error rms %.2f deg\n", h_start,
              h_2s, best.cost, sim.records().back().h0, rms_deg);
  EXPECT_LT(h_2s, 0.5 * h_start);
  // Without self-motion the awkward posture stays.
  gaze::GazeConfig c_off = c;
  c_off.controller.ik.self_motion = false;
  gaze::ClosedLoopSim still(m, c_off.controller, c_off.sim_head, c_off.camera, *traj, c_off.sim);
  still.run("weighted");
  double sq_still = 0.0;
  for (const gaze::CycleRecord& r : still.records()) {
    if (r.t_s >= 0.2) sq_still += r.pointing_error_rad * r.pointing_error_rad;
  }
  const double rms_still_deg = std::sqrt(sq_still / static_cast<double>(n)) * 180.0 / std::numbers::pi;
  std::printf("without self-motion: H0 %.4f at the end; pointing error rms %.2f deg\n", still.records().back().h0,
              rms_still_deg);
  EXPECT_GT(still.records().back().h0, 0.7 * h_start);
  // The self-motion does not cost pointing accuracy: the error is the
  // estimator's at rest, the same with and without it.
  EXPECT_LT(rms_deg, rms_still_deg + 0.1);
  EXPECT_LT(rms_deg, 1.0);
}

// Beyond the paper: eq. (21) reacts to the previous command, so a joint at its
// velocity limit is nearly stopped in the next cycle and released in the one
// after. The low-pass filtered weight (ik.velocity_weight_smoothing) takes
// that chatter down without costing tracking.
TEST_F(PaperExperiment, SmoothedVelocityWeightsChatterLessAtEqualTracking) {
  gaze::GazeConfig as_printed = *config_;
  as_printed.controller.ik.velocity_weight_smoothing = 1.0;
  ASSERT_LT(config_->controller.ik.velocity_weight_smoothing, 1.0) << "config/gaze.yaml should smooth";
  const gaze::SimSummary printed = run(Variant::kFull, as_printed);
  const gaze::SimSummary& smoothed = at(Variant::kFull);
  std::printf("joint velocity chatter: eq. (21) as printed %ld, smoothed %ld; rms %.3f vs %.3f deg\n",
              printed.joint_velocity_chatter, smoothed.joint_velocity_chatter, printed.pointing_error_deg.rms,
              smoothed.pointing_error_deg.rms);
  EXPECT_LT(static_cast<double>(smoothed.joint_velocity_chatter), 0.85 * static_cast<double>(printed.joint_velocity_chatter));
  EXPECT_LT(smoothed.pointing_error_deg.rms, 1.03 * printed.pointing_error_deg.rms);
  EXPECT_LT(smoothed.pointing_error_deg.max, 1.05 * printed.pointing_error_deg.max);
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
    for (const auto* r : {&capture, &arrival}) {
      EXPECT_EQ(r->joint_limit_violations, 0) << "latency " << latency;
      EXPECT_EQ(r->velocity_limit_violations, 0) << "latency " << latency;
    }
  }
}

TEST_F(PaperExperiment, SameSeedSameResult) {
  const auto again = run(Variant::kFull, *config_);
  EXPECT_DOUBLE_EQ(again.pointing_error_deg.rms, at(Variant::kFull).pointing_error_deg.rms);
}

}  // namespace
