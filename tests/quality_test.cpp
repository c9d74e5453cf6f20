// Tracking quality on every motion class of the trajectory suite (docs/QUALITY.md),
// seeds 1-3, in process: the full controller against plain feedback, against
// the ideal-sensing floor (gaze_sim --sensing ideal), and the paper's goals.
// Judged on the true target (SimSummary::pointing_error_deg), never on the
// controller's own error. The bounds per class are the measured worst seed
// plus about 10 %: a change that makes any class worse fails here.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "gaze/make_trajectory.hpp"
#include "gaze/trajectory_suite.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <limits>
#include <ostream>
#include <stdexcept>
#include <array>
#include <string>

namespace {

using gaze::Variant;

gaze::GazeConfig base_config() { return gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml"); }
/// The shipped configuration with the full controller's additions on
/// (full_controller.beyond_paper: the shipped default; set here so that the
/// tests of the additions stay tests of them whatever the file says).
gaze::GazeConfig beyond_config() {
  gaze::GazeConfig c = base_config();
  c.controller.full.beyond_paper = true;
  return c;
}
/// The paper's full controller (full_controller.beyond_paper: false).
gaze::GazeConfig paper_config() {
  gaze::GazeConfig c = base_config();
  c.controller.full.beyond_paper = false;
  return c;
}

gaze::SimSummary run(const std::string& spec, uint64_t seed, Variant v, gaze::Sensing sensing, gaze::GazeConfig c) {
  c.camera.seed = seed;
  c.sim.sensing = sensing;
  gaze::apply_variant(v, c.controller);
  const auto traj = gaze::make_trajectory(spec, c);
  gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
  return sim.run(gaze::to_string(v));
}

struct ClassBound {
  const char* cls;
  double max_rms_deg;       ///< full controller, any seed
  double max_floor_ratio;   ///< full rms / ideal-sensing rms, any seed
  double max_vs_feedback;   ///< full rms / feedback rms, any seed (1 = never worse)
};

// Measured (scripts/quality-table.sh, docs/QUALITY.md) with the shipped
// configuration (full_controller.beyond_paper true, gains 60/60/7.5/18):
// worst seed of rms, full / floor, full / feedback; bound = measured + ~10 %,
// and full / feedback never above 1 (the full controller never worse than
// plain feedback).
constexpr ClassBound kBounds[] = {
    {"paper", 1.52, 5.78, 0.25},  // 1.42, 5.39, 0.23
    {"multisine", 5.32, 9.49, 0.61},  // 4.84, 8.63, 0.56
    {"stopgo", 2.61, 11.62, 0.64},  // 2.37, 10.57, 0.58
    {"steps", 8.86, 1.36, 1.00},  // 8.05, 1.23, 0.97
    {"depth", 0.95, 12.03, 0.64},  // 0.87, 10.94, 0.58 (1.17, 13.39, 0.75 before the smooth IMM models)
    {"elevation", 1.29, 7.40, 0.35},  // 1.17, 6.73, 0.32 (1.33, 8.55, 0.41 before)
    {"figure8", 1.84, 6.60, 0.29},  // 1.68, 6.00, 0.26
    {"drift", 0.40, 20.38, 0.50},  // 0.36, 18.53, 0.45 (0.63, 32.40, 0.78 before the smooth IMM models)
    {"walk", 4.15, 12.38, 0.77},  // 3.78, 11.25, 0.70
};

void PrintTo(const ClassBound& b, std::ostream* os) { *os << b.cls; }

class Quality : public ::testing::TestWithParam<ClassBound> {};

TEST_P(Quality, FullControllerAgainstFeedbackAndTheIdealFloor) {
  const ClassBound b = GetParam();
  const gaze::GazeConfig c = base_config();
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const std::string spec = std::string(b.cls) == "paper" ? "paper" : std::string(b.cls) + ":" + std::to_string(seed);
    const gaze::SimSummary full = run(spec, seed, Variant::kFull, gaze::Sensing::kCamera, c);
    const gaze::SimSummary fb = run(spec, seed, Variant::kFeedback, gaze::Sensing::kCamera, c);
    const gaze::SimSummary floor = run(spec, seed, Variant::kFull, gaze::Sensing::kIdeal, c);
    const double rms = full.pointing_error_deg.rms;
    SCOPED_TRACE(spec + " seed " + std::to_string(seed) + ": full " + std::to_string(rms) + ", feedback " +
                 std::to_string(fb.pointing_error_deg.rms) + ", floor " + std::to_string(floor.pointing_error_deg.rms));
    EXPECT_LE(rms, b.max_rms_deg);
    EXPECT_LE(rms, b.max_floor_ratio * floor.pointing_error_deg.rms);
    EXPECT_LE(rms, b.max_vs_feedback * fb.pointing_error_deg.rms);
    EXPECT_GT(floor.pointing_error_deg.rms, 0.0);
    EXPECT_EQ(full.joint_limit_violations, 0);
    EXPECT_EQ(full.velocity_limit_violations, 0);
    EXPECT_EQ(floor.joint_limit_violations, 0);
  }
}

INSTANTIATE_TEST_SUITE_P(Classes, Quality, ::testing::ValuesIn(kBounds),
                         [](const ::testing::TestParamInfo<ClassBound>& i) { return std::string(i.param.cls); });

// The tuned-filter reference (docs/QUALITY.md "The references"): the shipped
// full controller with its estimator replaced by the paper's single Kalman
// filter at the fixed sigma_Q that is best for the class in hindsight
// (scripts/quality-table.sh sweeps 0.03 ... 64 m/s^2.5; the best ones are
// recorded here). It is what the camera leaves to a filter that knows the
// kind of motion in advance; the goal is full <= 1.3 x it on every class and
// seed (measured 0.91-1.27, elevation seed 3 the worst). Broken builds it
// catches: the smooth IMM model off (drift 2.1 x), the paper's estimator and
// gains (multisine 1.7 x).
struct TunedReference {
  const char* cls;
  double sigma_q;  ///< [m/s^2.5]
};
constexpr TunedReference kTuned[] = {
    {"paper", 8.0}, {"multisine", 32.0}, {"stopgo", 16.0}, {"steps", 8.0},   {"depth", 1.0},
    {"elevation", 3.0}, {"figure8", 8.0}, {"drift", 0.03}, {"walk", 32.0},
};
constexpr double kGoalVsTuned = 1.3;

void PrintTo(const TunedReference& t, std::ostream* os) { *os << t.cls; }

class QualityVsTuned : public ::testing::TestWithParam<TunedReference> {};

TEST_P(QualityVsTuned, FullControllerWithinTheTunedFilter) {
  const TunedReference t = GetParam();
  const gaze::GazeConfig c = base_config();
  gaze::GazeConfig tuned = c;
  gaze::apply_fixed_filter(t.sigma_q, tuned.controller);
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const std::string spec = std::string(t.cls) == "paper" ? "paper" : std::string(t.cls) + ":" + std::to_string(seed);
    const double full = run(spec, seed, Variant::kFull, gaze::Sensing::kCamera, c).pointing_error_deg.rms;
    // apply_variant (in run) keeps the fixed filter: it only switches the control stages.
    const double ref = run(spec, seed, Variant::kFull, gaze::Sensing::kCamera, tuned).pointing_error_deg.rms;
    std::printf("%s seed %llu: full %.3f deg rms, tuned filter (sigma_Q %g) %.3f, ratio %.2f\n", t.cls,
                static_cast<unsigned long long>(seed), full, t.sigma_q, ref, full / ref);
    EXPECT_LE(full, kGoalVsTuned * ref) << spec << " seed " << seed;
  }
}

INSTANTIATE_TEST_SUITE_P(Classes, QualityVsTuned, ::testing::ValuesIn(kTuned),
                         [](const ::testing::TestParamInfo<TunedReference>& i) { return std::string(i.param.cls); });

TEST(TunedReference, IsTheFixedFilterAndLeavesTheControlStagesAlone) {
  gaze::GazeConfig c = base_config();
  gaze::apply_variant(Variant::kFull, c.controller);
  gaze::GazeControllerParams p = c.controller;
  gaze::apply_fixed_filter(3.0, p);
  EXPECT_FALSE(p.estimator.imm);
  EXPECT_FALSE(p.estimator.adaptive);
  EXPECT_EQ(p.estimator.b_sigma_q, 3.0);
  EXPECT_EQ(p.estimator.rest_b_sigma_q, 0.0);
  EXPECT_EQ(gaze::effective_params(p).estimator.imm_smooth_sigma_q, (std::array<double, 3>{}));
  EXPECT_EQ(p.control.a_kp, c.controller.control.a_kp);
  EXPECT_EQ(p.full.extrapolation_fraction, c.controller.full.extrapolation_fraction);
  gaze::apply_fixed_filter(64.0, p);
  EXPECT_GE(p.estimator.sigma_q_max, 64.0);
  EXPECT_THROW(gaze::apply_fixed_filter(0.0, p), std::invalid_argument);
  EXPECT_THROW(gaze::apply_fixed_filter(std::numeric_limits<double>::quiet_NaN(), p), std::invalid_argument);
}

TEST(QualityGoals, TheSmoothModelsHelpTheSlowClassesAndCostTheOthersLittle) {
  // full_controller.imm_smooth_sigma_q [0.03, 2.0] against none (seeds 1-3,
  // rms): drift 0.58 / 0.63 / 0.52 -> 0.34 / 0.36 / 0.30 deg (0.57-0.58 x),
  // depth 0.73-0.84 x, elevation 0.79-0.88 x; over the seeds, paper +2.4 %,
  // figure8 +3.7 % (seed 3 +10 %), walk +0.6 %, the others unchanged.
  const gaze::GazeConfig on = base_config();
  gaze::GazeConfig off = on;
  off.controller.full.imm_smooth_sigma_q = {};
  ASSERT_GT(on.controller.full.imm_smooth_sigma_q[0], 0.0) << "the shipped configuration has smooth models";
  for (const gaze::MotionClass m : gaze::kMotionClasses) {
    const std::string cls = gaze::to_string(m);
    double sum_on = 0.0, sum_off = 0.0;
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      const std::string spec = cls + ":" + std::to_string(seed);
      const double a = run(spec, seed, Variant::kFull, gaze::Sensing::kCamera, on).pointing_error_deg.rms;
      const double b = run(spec, seed, Variant::kFull, gaze::Sensing::kCamera, off).pointing_error_deg.rms;
      std::printf("%s: smooth models %.3f deg rms, none %.3f (%.2f x)\n", spec.c_str(), a, b, a / b);
      if (m == gaze::MotionClass::kDrift) {
        EXPECT_LT(a, 0.65 * b) << spec;
      }
      if (cls == "depth" || cls == "elevation") {
        EXPECT_LT(a, 0.92 * b) << spec;
      }
      sum_on += a;
      sum_off += b;
    }
    EXPECT_LT(sum_on, 1.05 * sum_off) << cls << " over seeds 1-3";
  }
}

TEST(QualityGoals, PaperTrajectoryRmsMaxAndRest) {
  // On the paper's trajectory, every seed: rms <= 1.5, max <= 6 and at rest
  // <= 0.3 deg rms (the goals; measured 1.28-1.38 rms, 4.87-5.78 max).
  const gaze::GazeConfig c = beyond_config();
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const gaze::SimSummary s = run("paper", seed, Variant::kFull, gaze::Sensing::kCamera, c);
    SCOPED_TRACE("seed " + std::to_string(seed));
    EXPECT_LE(s.pointing_error_deg.rms, 1.5);
    EXPECT_LE(s.pointing_error_deg.max, 6.0);
    EXPECT_LE(s.pointing_error_after_stop_rms_deg, 0.3);
  }
}

TEST(QualityGoals, BeyondThePaperIsOneSwitchAwayAndBetter) {
  // full_controller.beyond_paper false gives the paper's full controller; ours beats it.
  const gaze::GazeConfig paper = paper_config();
  const gaze::SimSummary p = run("paper", 1, Variant::kFull, gaze::Sensing::kCamera, paper);
  const gaze::SimSummary ours = run("paper", 1, Variant::kFull, gaze::Sensing::kCamera, beyond_config());
  EXPECT_LT(ours.pointing_error_deg.rms, 0.8 * p.pointing_error_deg.rms);
  EXPECT_LT(ours.pointing_error_deg.max, p.pointing_error_deg.max - 1.5);
  // The paper's rungs do not change with it: the weighted variant is the same run.
  const gaze::SimSummary w1 = run("paper", 1, Variant::kWeighted, gaze::Sensing::kCamera, paper);
  const gaze::SimSummary w2 = run("paper", 1, Variant::kWeighted, gaze::Sensing::kCamera, beyond_config());
  EXPECT_DOUBLE_EQ(w1.pointing_error_deg.rms, w2.pointing_error_deg.rms);
}

TEST(QualityGoals, NoLimitViolationAtSlowVisionWithDroppedFrames) {
  // 80 ms vision latency and 10 % dropped frames, every class, seeds 1-3:
  // the shipped controller, the additions with the paper's gains, and the
  // paper's full controller. (Before the position limiter braked from the
  // joint's previous command, multisine:1 hit an eye's hard stop with the
  // additions, and multisine:2 with the paper's full controller in gaze_sim.)
  gaze::GazeConfig shipped = beyond_config();
  gaze::GazeConfig paper_gains = beyond_config();
  paper_gains.controller.full.a_kp = 30.0;
  paper_gains.controller.full.b_kp = 20.0;
  paper_gains.controller.full.c_kp = 5.0;
  paper_gains.controller.full.kp_max = 12.0;
  gaze::GazeConfig paper = paper_config();
  for (gaze::GazeConfig* c : {&shipped, &paper_gains, &paper}) {
    c->camera.latency_s = 0.080;
    c->camera.dropout_probability = 0.10;
  }
  const std::pair<const char*, const gaze::GazeConfig*> configs[] = {
      {"shipped", &shipped}, {"additions with the paper's gains", &paper_gains}, {"paper", &paper}};
  for (const auto& [name, c] : configs) {
    for (const gaze::MotionClass m : gaze::kMotionClasses) {
      for (uint64_t seed = 1; seed <= 3; ++seed) {
        const std::string spec = std::string(gaze::to_string(m)) + ":" + std::to_string(seed);
        const gaze::SimSummary s = run(spec, seed, Variant::kFull, gaze::Sensing::kCamera, *c);
        SCOPED_TRACE(std::string(name) + " " + spec);
        EXPECT_EQ(s.joint_limit_violations, 0);
        EXPECT_EQ(s.velocity_limit_violations, 0);
        EXPECT_GT(s.observations_fused, 0u);
      }
    }
  }
}

TEST(QualityGoals, DelayCapKeepsAStrongGainStableOnASlowNetwork) {
  // 40 ms between controller and servos: the gain capped by the loop delay
  // (full_controller.kp_delay_margin_rad) beats the same gains uncapped.
  gaze::GazeConfig capped = beyond_config();
  capped.sim.command_delay_s = 0.040;
  // The strongest gains of the sweep (docs/QUALITY.md): where the cap matters most.
  capped.controller.full.a_kp = capped.controller.full.b_kp = 100.0;
  capped.controller.full.c_kp = 10.0;
  capped.controller.full.kp_max = 25.0;
  gaze::GazeConfig uncapped = capped;
  uncapped.controller.full.kp_delay_margin_rad = 0.0;
  const gaze::SimSummary a = run("paper", 1, Variant::kFull, gaze::Sensing::kCamera, capped);
  const gaze::SimSummary b = run("paper", 1, Variant::kFull, gaze::Sensing::kCamera, uncapped);
  EXPECT_LT(a.pointing_error_deg.rms, 0.8 * b.pointing_error_deg.rms);
  EXPECT_LT(a.pointing_error_deg.max, 0.8 * b.pointing_error_deg.max);
}

// Property: with ideal sensing, a slow target is followed with almost no error
// (the control law, IK and servos add nothing but the servos' lag).
TEST(IdealSensing, SlowTargetsHaveNearZeroError) {
  const gaze::GazeConfig c = beyond_config();  // feed-forward at low speed
  for (const char* spec : {"static", "drift:1", "drift:2", "drift:3"}) {
    const gaze::SimSummary s = run(spec, 1, Variant::kFull, gaze::Sensing::kIdeal, c);
    SCOPED_TRACE(spec);
    EXPECT_LT(s.pointing_error_deg.rms, 0.05);
    EXPECT_LT(s.pointing_error_deg.max, 0.1);
    EXPECT_EQ(s.sensing, "ideal");
  }
}

TEST(IdealSensing, IsTheFloorOfTheCameraRun) {
  // The ideal run is better than the camera run on every class (seed 1).
  const gaze::GazeConfig c = base_config();
  for (const gaze::MotionClass m : gaze::kMotionClasses) {
    const std::string spec = std::string(gaze::to_string(m)) + ":1";
    const double ideal = run(spec, 1, Variant::kFull, gaze::Sensing::kIdeal, c).pointing_error_deg.rms;
    const double camera = run(spec, 1, Variant::kFull, gaze::Sensing::kCamera, c).pointing_error_deg.rms;
    EXPECT_LT(ideal, camera) << spec;
  }
}

TEST(TrajectorySuite, SeededReproducibleInFrontAndAtRestAtTheEnds) {
  for (const gaze::MotionClass m : gaze::kMotionClasses) {
    for (uint64_t seed : {1, 2, 3}) {
      const auto a = gaze::make_suite_trajectory(m, seed);
      const auto b = gaze::make_suite_trajectory(m, seed);
      const auto other = gaze::make_suite_trajectory(m, seed + 100);
      SCOPED_TRACE(a->name());
      EXPECT_EQ(a->name(), std::string(gaze::to_string(m)) + ":" + std::to_string(seed));
      const double d = a->duration_s();
      EXPECT_GT(d, 10.0);
      EXPECT_LT(d, 60.0);
      double peak_speed = 0.0, differs = 0.0;
      for (double t = 0.0; t <= d; t += 0.01) {
        const Eigen::Vector3d p = a->position_m(t);
        EXPECT_EQ(p, b->position_m(t));
        ASSERT_TRUE(p.allFinite());
        ASSERT_GT(p.x(), 0.3) << t;   // in front of the head
        ASSERT_LT(p.norm(), 3.0) << t;
        differs = std::max(differs, (p - other->position_m(t)).norm());
        if (m != gaze::MotionClass::kSteps) peak_speed = std::max(peak_speed, gaze::target_motion(*a, t).v_mps.norm());
      }
      EXPECT_GT(differs, 0.05);  // the seed matters
      if (m != gaze::MotionClass::kSteps) {
        // Starts and ends at rest (the 1 ms central difference at t = 0 sees half a millisecond of motion).
        EXPECT_LT(gaze::target_motion(*a, 0.0).v_mps.norm(), 1e-3);
        EXPECT_LT(gaze::target_motion(*a, d + 0.01).v_mps.norm(), 1e-6);
        EXPECT_LT(peak_speed, 3.5);
        EXPECT_GT(peak_speed, m == gaze::MotionClass::kDrift ? 0.05 : 0.3);
      }
      if (m == gaze::MotionClass::kMultiSine) {
        EXPECT_NEAR(peak_speed, 2.7, 0.05);
      }
    }
  }
}

TEST(TrajectorySuite, TargetMotionMatchesFiniteDifferencesOfTheKnots) {
  // target_motion's velocity integrates back to the position (C1 motion).
  for (const gaze::MotionClass m : {gaze::MotionClass::kStopAndGo, gaze::MotionClass::kRandomWalk, gaze::MotionClass::kDepth}) {
    const auto t = gaze::make_suite_trajectory(m, 7);
    Eigen::Vector3d p = t->position_m(0.0);
    const double dt = 1e-3;
    for (double s = 0.0; s < t->duration_s(); s += dt) p += dt * gaze::target_motion(*t, s + 0.5 * dt).v_mps;
    EXPECT_LT((p - t->position_m(t->duration_s())).norm(), 1e-3) << t->name();
  }
}

TEST(TrajectorySuite, SpecsParseAndBadSeedsAreClearErrors) {
  const gaze::GazeConfig c = base_config();
  EXPECT_EQ(gaze::make_trajectory("walk:5", c)->name(), "walk:5");
  EXPECT_EQ(gaze::make_trajectory("multisine", c)->name(), "multisine:1");
  EXPECT_EQ(gaze::make_trajectory("figure8", c)->name(), "figure8");  // the fault trials' 10 min figure-eight
  EXPECT_THROW(gaze::make_trajectory("walk:x", c), gaze::TrajectoryError);
  EXPECT_THROW(gaze::make_trajectory("walk:-1", c), gaze::TrajectoryError);
  EXPECT_THROW(gaze::make_trajectory("walk:3000000000", c), gaze::TrajectoryError);
}

}  // namespace
