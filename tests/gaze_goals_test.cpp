// Application goals in the core, in closed loop with the simulated camera and
// head (docs/GOALS.md). Every result is judged on the simulated head's joint
// state and the true geometry (the goal point, the true target positions),
// not on the controller's report of itself.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/make_trajectory.hpp"
#include "gaze/posture.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

namespace {

using namespace gaze;
constexpr double kDeg = std::numbers::pi / 180.0;

const GazeConfig& config() {
  static const GazeConfig c = load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
  return c;
}

GazeGoal goal(GoalMode m, uint64_t seq) {
  GazeGoal g;
  g.client_id = 7;
  g.goal_seq = seq;
  g.mode = m;
  return g;
}

GazeGoal look_at(const Eigen::Vector3d& p, uint64_t seq) {
  GazeGoal g = goal(GoalMode::kLookAtPoint, seq);
  g.point_m = p;
  return g;
}

struct SimRun {
  SimSummary summary;
  std::vector<CycleRecord> records;
};

SimRun run(const std::string& trajectory, std::vector<TimedGoal> goals, double duration_s,
        const std::vector<std::string>& extra = {}, GazeControllerParams params = config().controller) {
  const auto traj = make_trajectory(trajectory, config());
  std::vector<std::unique_ptr<Trajectory>> targets;
  SimParams sp = config().sim;
  sp.duration_s = duration_s;
  ClosedLoopSim sim(*config().head, params, config().sim_head, config().camera, *traj, sp);
  for (const std::string& s : extra) {
    targets.push_back(make_trajectory(s, config()));
    sim.add_target(*targets.back());
  }
  sim.set_goals(std::move(goals));
  SimRun r;
  r.summary = sim.run("full");
  r.records = sim.records();
  return r;
}

int count(const SimSummary& s, GazeEventType type, uint64_t seq) {
  int n = 0;
  for (const GazeEvent& e : s.events) n += e.type == type && e.goal_seq == seq && e.client_id == 7 ? 1 : 0;
  return n;
}

/// Angle between the simulated head's camera axis and the direction to p [rad].
double error_to(const VecJ& q, const Eigen::Vector3d& p) {
  KinematicsData k;
  forward_kinematics(*config().head, q, k);
  const Eigen::Vector3d d = p - k.p_m;
  return std::atan2(k.n.cross(d).norm(), k.n.dot(d));
}

const CycleRecord& at(const SimRun& r, double t_s) {
  for (const CycleRecord& c : r.records) {
    if (c.t_s >= t_s - 1e-9) return c;
  }
  return r.records.back();
}

TEST(GazeGoals, LookAtReachesThePointAndSaysMotionDone) {
  const Eigen::Vector3d p(1.0, 0.35, 0.05);
  const SimRun r = run("static", {{1.0, look_at(p, 1)}}, 4.0);
  ASSERT_EQ(r.summary.goals.size(), 1u);
  const GoalResult& g = r.summary.goals[0];
  EXPECT_TRUE(g.accepted);
  EXPECT_TRUE(g.reached);
  EXPECT_LT(g.time_to_reach_s, 1.0);
  EXPECT_EQ(count(r.summary, GazeEventType::kGoalAccepted, 1), 1);
  EXPECT_EQ(count(r.summary, GazeEventType::kMotionOnset, 1), 1);
  EXPECT_EQ(count(r.summary, GazeEventType::kMotionDone, 1), 1);
  // Judged on the head: the camera axis on the point, within the default tolerance.
  EXPECT_LT(error_to(r.records.back().q_rad, p), config().controller.goals.tolerance_rad);
  // ... and MOTION_DONE came only once the head was there (not before).
  for (const GazeEvent& e : r.summary.events) {
    if (e.type == GazeEventType::kMotionDone && e.client_id == 7) {
      EXPECT_LT(error_to(at(r, e.t_s).q_rad, p), config().controller.goals.tolerance_rad * 1.5);
    }
  }
  EXPECT_EQ(r.summary.joint_limit_violations, 0);
  EXPECT_EQ(r.summary.velocity_limit_violations, 0);
}

TEST(GazeGoals, NoGoalTracksTargetZeroExactlyAsBefore) {
  // The default goal is the paper's controller: a run with an empty script
  // and a run whose only goal is rejected give identical records.
  const SimRun a = run("paper", {}, 8.0);
  GazeGoal bad = look_at({-1.0, 0.0, 0.0}, 1);
  const SimRun b = run("paper", {{2.0, bad}}, 8.0);
  ASSERT_EQ(a.records.size(), b.records.size());
  ASSERT_FALSE(b.summary.goals.front().accepted);
  for (size_t i = 0; i < a.records.size(); ++i) {
    ASSERT_EQ(a.records[i].qd_cmd_radps, b.records[i].qd_cmd_radps) << "cycle " << i;
  }
  EXPECT_EQ(a.records.back().status, GazeStatus::kTracking);
}

// The run's pointing error is judged against the goal in force (as the
// monitor judges it, docs/MONITORING.md): target 1's true position while it
// is tracked, the goal's point while looking at it, nothing under RELAX; the
// error against target 0 stays in target0_pointing_error_rad. Checked cycle
// by cycle against the angles computed here from the recorded joints.
TEST(GazeGoals, TheRunsPointingErrorIsJudgedAgainstTheGoalInForce) {
  const Eigen::Vector3d t1(1.2, -0.4, 0.3), p(1.0, 0.3, 0.25);
  GazeGoal track = goal(GoalMode::kTrackTarget, 1);
  track.target_id = 1;
  const SimRun r = run("static", {{1.0, track}, {3.0, look_at(p, 2)}, {5.0, goal(GoalMode::kRelax, 3)}}, 7.0,
                       {"point:1.2,-0.4,0.3"});
  long relaxed = 0, judged_after_settle = 0;
  for (const CycleRecord& c : r.records) {
    SCOPED_TRACE(c.t_s);
    EXPECT_NEAR(c.target0_pointing_error_rad, error_to(c.q_rad, c.target_true_m), 1e-9);
    if (c.t_s >= 1.0 + 1e-9 && c.t_s < 3.0 - 1e-9) {
      EXPECT_NEAR(c.pointing_error_rad, error_to(c.q_rad, t1), 1e-9);
    } else if (c.t_s >= 3.0 + 1e-9 && c.t_s < 5.0 - 1e-9) {
      EXPECT_NEAR(c.pointing_error_rad, error_to(c.q_rad, p), 1e-9);
    } else if (c.t_s >= 5.0 + 1e-9) {
      EXPECT_TRUE(std::isnan(c.pointing_error_rad)) << "RELAX is not judged";
      ++relaxed;
    }
    judged_after_settle += c.t_s >= config().sim.settle_s && std::isfinite(c.pointing_error_rad) ? 1 : 0;
  }
  EXPECT_GT(relaxed, 50);
  EXPECT_EQ(r.summary.cycles_judged, judged_after_settle);
  // Settled on each goal (2 s after it): well below target 0's error, which is what was judged before.
  EXPECT_LT(error_to(at(r, 2.9).q_rad, t1), 1.0 * kDeg);
  EXPECT_GT(at(r, 2.9).target0_pointing_error_rad, 20.0 * kDeg);
  EXPECT_LT(r.summary.pointing_error_deg.rms, 0.6 * r.summary.target0_pointing_error_deg.rms);
  ASSERT_EQ(r.summary.goals.size(), 3u);
  EXPECT_TRUE(std::isnan(r.summary.goals[2].final_error_deg)) << "RELAX has no final error";
}

TEST(GazeGoals, SecondGoalPreemptsTheFirst) {
  const SimRun r = run("static", {{1.0, look_at({1.0, 0.4, 0.0}, 1)}, {1.09, look_at({1.0, -0.3, 0.2}, 2)}}, 4.0);
  EXPECT_EQ(count(r.summary, GazeEventType::kGoalPreempted, 1), 1);
  EXPECT_EQ(count(r.summary, GazeEventType::kMotionDone, 1), 0);
  EXPECT_EQ(count(r.summary, GazeEventType::kMotionDone, 2), 1);
  EXPECT_TRUE(r.summary.goals[0].preempted);
  EXPECT_LT(error_to(r.records.back().q_rad, {1.0, -0.3, 0.2}), 0.01);
}

TEST(GazeGoals, HoldKeepsTheFixationPointWhileTheTargetMoves) {
  // Track target 0 on the paper's trajectory at rest (lead-in), then hold:
  // the target keeps moving, the head stays on the held point.
  GazeGoal hold = goal(GoalMode::kHold, 1);
  const SimRun r = run("paper", {{1.2, hold}}, 6.0);
  ASSERT_TRUE(r.summary.goals[0].accepted);
  const CycleRecord& c0 = at(r, 1.5);
  KinematicsData k;
  forward_kinematics(*config().head, c0.q_rad, k);
  const Eigen::Vector3d held = k.p_m + k.n * (c0.target_true_m - k.p_m).norm();
  double max_err = 0.0, target_motion = 0.0;
  for (const CycleRecord& c : r.records) {
    if (c.t_s < 1.5) continue;
    max_err = std::max(max_err, error_to(c.q_rad, held));
    target_motion = std::max(target_motion, error_to(c.q_rad, c.target_true_m));
  }
  EXPECT_LT(max_err, 0.5 * kDeg);
  EXPECT_GT(target_motion, 10.0 * kDeg);  // the target really went elsewhere
}

TEST(GazeGoals, HomeReturnsToTheLowestCostPostureLookingStraightAhead) {
  const SimRun r = run("static", {{0.5, look_at({1.0, 0.4, 0.3}, 1)}, {2.5, goal(GoalMode::kHome, 2)}}, 6.0);
  ASSERT_TRUE(r.summary.goals[1].reached);
  const GazeController c(*config().head, config().controller);
  const VecJ& q = r.records.back().q_rad;
  EXPECT_LT((q - c.home_posture()).cwiseAbs().maxCoeff(), config().controller.goals.home_joint_tolerance_rad + 1e-3);
  // Independent check of the posture: looking straight ahead, and no posture
  // looking at the same point has a lower cost.
  KinematicsData k;
  forward_kinematics(*config().head, q, k);
  const Eigen::Vector2d th = pointing_angles(k.n);
  EXPECT_LT(std::abs(th[0]), 0.5 * kDeg);
  EXPECT_LT(std::abs(th[1]), 0.5 * kDeg);
  const Eigen::Vector3d ahead = k.p_m + k.n * config().controller.goals.home_distance_m;
  const PostureSolution best = comfortable_posture_on_target(*config().head, ahead, config().head->centre());
  EXPECT_LT(posture_cost(*config().head, q), best.cost * 1.02 + 1e-5);
}

TEST(GazeGoals, NeckLockedMovesOnlyTheEyes) {
  // Relaxed first, so that the head is still when the goal starts.
  GazeGoal g = look_at({1.0, 0.4, 0.3}, 2);
  g.lock_mask = 0b001111;  // neck pitch, roll, yaw, head tilt
  const SimRun r = run("static", {{0.2, goal(GoalMode::kRelax, 1)}, {1.0, g}}, 3.0);
  ASSERT_TRUE(r.summary.goals[1].accepted);
  EXPECT_TRUE(r.summary.goals[1].reached);
  const VecJ q0 = at(r, 1.0).q_rad, q1 = r.records.back().q_rad;
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(q1[i], q0[i], 1e-6) << "neck joint " << i << " moved";
  EXPECT_GT((q1.tail(2) - q0.tail(2)).norm(), 0.1);  // the eyes did the work
  EXPECT_LT(error_to(q1, g.point_m), 0.01);
  // Out of the eyes' reach (they pan +-30 deg): rejected, and nothing moves.
  GazeGoal far = look_at({0.5, 0.9, 0.0}, 2);
  far.lock_mask = 0b001111;
  const SimRun r2 = run("static", {{1.0, goal(GoalMode::kRelax, 1)}, {1.5, far}}, 2.5);
  EXPECT_FALSE(r2.summary.goals[1].accepted);
  EXPECT_EQ(r2.summary.goals[1].reason, GoalRejectReason::kOutOfReach);
  EXPECT_LT((r2.records.back().q_rad - at(r2, 1.5).q_rad).norm(), 1e-9);
}

TEST(GazeGoals, AGoalReachableOnlyFromAnotherPostureIsReachedThroughJointSpace) {
  // From far down right, a point far up left: the gaze law alone stops at a
  // joint limit 50 deg short (measured before the joint-space route); the
  // validation found a posture from HOME, and the head gets there.
  const Eigen::Vector3d down_right(0.01, -1.0, -1.0), up_left(0.05, 1.0, 1.0);
  const SimRun r = run("static", {{0.5, look_at(down_right, 1)}, {4.0, look_at(up_left, 2)}}, 9.0);
  ASSERT_TRUE(r.summary.goals[0].reached);
  ASSERT_TRUE(r.summary.goals[1].accepted);
  EXPECT_TRUE(r.summary.goals[1].reached);
  EXPECT_LT(error_to(r.records.back().q_rad, up_left), config().controller.goals.tolerance_rad);
  EXPECT_EQ(r.summary.joint_limit_violations, 0);
  EXPECT_EQ(r.summary.velocity_limit_violations, 0);
}

TEST(GazeGoals, TrackSwitchesBetweenTwoTargetsPredictively) {
  GazeGoal t1 = goal(GoalMode::kTrackTarget, 1);
  t1.target_id = 1;
  GazeGoal t0 = goal(GoalMode::kTrackTarget, 2);
  t0.target_id = 0;
  const SimRun r = run("paper", {{3.0, t1}, {6.0, t0}}, 9.0, {"point:1.2,-0.4,0.3"});
  ASSERT_TRUE(r.summary.goals[0].accepted);
  ASSERT_TRUE(r.summary.goals[1].accepted);
  EXPECT_EQ(count(r.summary, GazeEventType::kTargetAcquired, 1), 1);
  // On target 1 (at rest) 0.6 s after the switch, on moving target 0 after the switch back.
  for (const CycleRecord& c : r.records) {
    if (c.t_s > 3.6 && c.t_s < 6.0) {
      ASSERT_LT(error_to(c.q_rad, {1.2, -0.4, 0.3}), 1.0 * kDeg) << "t " << c.t_s;
    }
  }
  EXPECT_LT(r.summary.goals[1].final_error_deg, 4.0);
  // Predictive from the first cycle: target 1's estimator ran all along.
  EXPECT_LT((at(r, 3.01).target_est_m - Eigen::Vector3d(1.2, -0.4, 0.3)).norm(), 0.03);
}

TEST(GazeGoals, SaccadeIsFasterThanSmoothAndDoesNotOvershoot) {
  for (const double jump_deg : {10.0, 20.0, 30.0}) {
    auto script = [&](SaccadeOption s) {
      GazeGoal a = goal(GoalMode::kLookAtAngles, 1);
      a.saccades = SaccadeOption::kOff;
      GazeGoal b = goal(GoalMode::kLookAtAngles, 2);
      b.angles_rad = Eigen::Vector2d(jump_deg * kDeg, 0.0);
      b.saccades = s;
      return std::vector<TimedGoal>{{0.5, a}, {2.0, b}};
    };
    const SimRun on = run("static", script(SaccadeOption::kOn), 4.0);
    const SimRun off = run("static", script(SaccadeOption::kOff), 4.0);
    const GoalResult& s = on.summary.goals[1];
    const GoalResult& f = off.summary.goals[1];
    EXPECT_EQ(s.saccades, 1) << jump_deg;
    EXPECT_EQ(f.saccades, 0) << jump_deg;
    ASSERT_GT(s.time_within_1deg_s, 0.0);
    ASSERT_GT(f.time_within_1deg_s, 0.0);
    if (jump_deg == 20.0) {
      EXPECT_LE(s.time_within_1deg_s, 0.6 * f.time_within_1deg_s + 1e-9);
    }
    EXPECT_LT(s.time_within_1deg_s, f.time_within_1deg_s) << jump_deg;
    EXPECT_LT(s.overshoot_deg, 1.0) << jump_deg;
    EXPECT_EQ(on.summary.joint_limit_violations, 0);
    EXPECT_EQ(on.summary.velocity_limit_violations, 0);
    EXPECT_EQ(count(on.summary, GazeEventType::kSaccadeOnset, 2), 1);
    EXPECT_EQ(count(on.summary, GazeEventType::kSaccadeDone, 2), 1);
  }
}

TEST(GazeGoals, BadGoalsAreRejectedWithTheirReasonAndNeverMoveTheHead) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::pair<GazeGoal, GoalRejectReason>> cases;
  auto add = [&](GazeGoal g, GoalRejectReason r) { cases.emplace_back(g, r); };
  uint64_t seq = 10;
  add(look_at({nan, 0.0, 0.0}, ++seq), GoalRejectReason::kNotFinite);
  add(look_at({1.0, std::numeric_limits<double>::infinity(), 0.0}, ++seq), GoalRejectReason::kNotFinite);
  add(look_at({-0.5, 0.0, 0.1}, ++seq), GoalRejectReason::kBehindHead);
  add(look_at({9.0, 0.0, 0.0}, ++seq), GoalRejectReason::kOutOfRange);
  add(look_at({0.05, 0.0, 0.1}, ++seq), GoalRejectReason::kOutOfRange);
  { GazeGoal g = look_at({1.0, 1.2, 0.0}, ++seq); g.lock_mask = 0b001111; add(g, GoalRejectReason::kOutOfReach); }
  { GazeGoal g = look_at({1.0, 0.0, 0.0}, ++seq); g.frame = GoalFrame::kWorld; add(g, GoalRejectReason::kUnknownFrame); }
  { GazeGoal g = goal(GoalMode::kTrackTarget, ++seq); g.target_id = 42; add(g, GoalRejectReason::kUnknownTarget); }
  { GazeGoal g = goal(static_cast<GoalMode>(kGoalModeCount), ++seq); add(g, GoalRejectReason::kUnknownMode); }
  { GazeGoal g = look_at({1.0, 0.0, 0.0}, ++seq); g.lock_mask = 0b111111; add(g, GoalRejectReason::kAllJointsLocked); }
  { GazeGoal g = look_at({1.0, 0.0, 0.0}, ++seq); g.lock_mask = 1U << 6; add(g, GoalRejectReason::kBadLockMask); }
  { GazeGoal g = goal(GoalMode::kLookAtPixel, ++seq); g.pixel_px = {700.0, 10.0, 0.0, 0.0}; g.depth_m = 1.0;
    add(g, GoalRejectReason::kPixelOutsideImage); }
  { GazeGoal g = goal(GoalMode::kLookAtPixel, ++seq); g.pixel_px = {320.0, -1.0, 0.0, 0.0}; g.depth_m = 1.0;
    add(g, GoalRejectReason::kPixelOutsideImage); }
  { GazeGoal g = goal(GoalMode::kLookAtPixel, ++seq); g.stereo = true; g.pixel_px = {300.0, 240.0, 310.0, 240.0};
    add(g, GoalRejectReason::kBadDisparity); }
  { GazeGoal g = goal(GoalMode::kLookAtPixel, ++seq); g.camera = 3; g.pixel_px = {320.0, 240.0, 0, 0}; g.depth_m = 1.0;
    add(g, GoalRejectReason::kBadCamera); }
  { GazeGoal g = look_at({1.0, 0.0, 0.0}, ++seq); g.tolerance_rad = -0.1; add(g, GoalRejectReason::kBadOption); }
  { GazeGoal g = look_at({1.0, 0.0, 0.0}, ++seq); g.saccades = static_cast<SaccadeOption>(9); add(g, GoalRejectReason::kBadOption); }
  { GazeGoal g = goal(GoalMode::kLookAtAngles, ++seq); g.angles_rad = {0.0, 1.56}; add(g, GoalRejectReason::kOutOfReach); }
  { GazeGoal g = look_at({1.0, 0.0, 0.0}, 0); add(g, GoalRejectReason::kBadIdentity); }
  { GazeGoal g = look_at({1.0, 0.0, 0.0}, 5); add(g, GoalRejectReason::kStaleSequence); }  // below seq 10 of this client

  std::vector<TimedGoal> script{{0.5, goal(GoalMode::kRelax, 10)}};
  for (auto& c : cases) script.push_back({1.0, c.first});
  const SimRun r = run("static", script, 2.0);
  ASSERT_EQ(r.summary.goals.size(), cases.size() + 1);
  ASSERT_TRUE(r.summary.goals[0].accepted);
  for (size_t i = 0; i < cases.size(); ++i) {
    EXPECT_FALSE(r.summary.goals[i + 1].accepted) << "case " << i;
    EXPECT_EQ(r.summary.goals[i + 1].reason, cases[i].second)
        << "case " << i << ": got " << to_string(r.summary.goals[i + 1].reason);
  }
  int rejected_events = 0;
  for (const GazeEvent& e : r.summary.events) {
    if (e.type != GazeEventType::kGoalRejected) continue;
    ++rejected_events;
    EXPECT_GT(std::strlen(e.text.data()), 10u);  // a reason in words
  }
  EXPECT_EQ(rejected_events, static_cast<int>(cases.size()));
  // Relaxed before, relaxed after: not one joint moved.
  EXPECT_LT((r.records.back().q_rad - at(r, 0.9).q_rad).norm(), 1e-12);
  for (const CycleRecord& c : r.records) {
    if (c.t_s >= 0.6) {
      EXPECT_EQ(c.qd_cmd_radps.norm(), 0.0);
    }
  }
}

TEST(GazeGoals, PixelGoalsLookAtWhatThePixelShows) {
  // The pixel of the image centre at 1.2 m is the point 1.2 m along the
  // camera axis; a stereo pair with the disparity of 1.0 m gives that depth.
  const GoalParams& gp = config().controller.goals;
  GazeGoal relax = goal(GoalMode::kRelax, 1);
  GazeGoal px = goal(GoalMode::kLookAtPixel, 2);
  px.pixel_px = {gp.principal_u_px + 100.0, gp.principal_v_px - 50.0, 0.0, 0.0};
  px.depth_m = 1.2;
  const SimRun r = run("static", {{0.5, relax}, {1.0, px}}, 3.0);
  ASSERT_TRUE(r.summary.goals[1].accepted);
  EXPECT_TRUE(r.summary.goals[1].reached);
  // Where that pixel pointed when the goal was sent (camera frame: x axis, y left, z up).
  KinematicsData k;
  forward_kinematics(*config().head, at(r, 1.0).q_rad, k);
  const Eigen::Vector3d p = k.T_base_cam * Eigen::Vector3d(1.2, -100.0 / gp.focal_length_px * 1.2, 50.0 / gp.focal_length_px * 1.2);
  EXPECT_LT(error_to(r.records.back().q_rad, p), 0.012);
  EXPECT_GT(error_to(at(r, 1.0).q_rad, p), 5.0 * kDeg);  // it really had to move

  GazeGoal st = goal(GoalMode::kLookAtPixel, 3);
  const double d = gp.focal_length_px * gp.stereo_baseline_m / 1.0;  // disparity of 1 m
  st.stereo = true;
  st.pixel_px = {gp.principal_u_px + d / 2.0, gp.principal_v_px, gp.principal_u_px - d / 2.0, gp.principal_v_px};
  const SimRun r2 = run("static", {{0.5, relax}, {1.0, st}}, 2.0);
  ASSERT_TRUE(r2.summary.goals[1].accepted);
  EXPECT_TRUE(r2.summary.goals[1].reached);  // already on the axis: done after the dwell
  EXPECT_LT(r2.summary.goals[1].time_to_reach_s, 0.3);
}

}  // namespace

// --- World-frame goals (issue 23, part 5; docs/GOALS.md "World-frame goals") --

/// A run on the torso yawing +-20 deg at 0.5 Hz (the simulated IMU feeding
/// the controller), with the true base kept for the judgement.
struct BaseRun {
  SimRun run;
  std::unique_ptr<BaseMotionSource> base;
};
BaseRun run_on_torso_yaw(std::vector<TimedGoal> goals, double duration_s) {
  BaseRun r;
  r.base = make_base_motion("torso-yaw");
  const auto traj = make_trajectory("static", config());
  SimParams sp = config().sim;
  sp.duration_s = duration_s;
  ClosedLoopSim sim(*config().head, config().controller, config().sim_head, config().camera, *traj, sp);
  sim.set_base_motion(*r.base, config().sim_imu);
  sim.set_goals(std::move(goals));
  r.run.summary = sim.run("full");
  r.run.records = sim.records();
  return r;
}

/// Largest angle [rad] from t_from_s on between the simulated head's camera
/// axis and the world point p_w seen from the true base (the simulator's
/// BaseMotionSource, not the IMU samples the controller had).
double max_error_to_world_point(const BaseRun& r, const Eigen::Vector3d& p_w, double t_from_s) {
  double worst = 0.0;
  for (const CycleRecord& c : r.run.records) {
    if (c.t_s < t_from_s) continue;
    worst = std::max(worst, error_to(c.q_rad, to_base(r.base->at(c.t_s), p_w)));
  }
  return worst;
}

// LOOK_AT_POINT in W while the torso yaws: the gaze stays on the world point
// (within 1 deg once reached, while the point swings +-20 deg in B); the same
// numbers as a head-base-frame goal do not (the point is carried with the
// base: 15+ deg off the world point). Catches a world point taken as a B
// point, mapped with the inverse pose (R instead of R^T), or with the pose
// of the acceptance only (no per-cycle mapping), and a missing feedforward
// of the base's motion (the lag then exceeds 1 deg at 0.5 Hz, 20 deg).
TEST(GazeGoals, AWorldPointIsHeldWhileTheTorsoYaws) {
  const Eigen::Vector3d p_w(1.2, 0.15, 0.2);
  GazeGoal world = look_at(p_w, 1);
  world.frame = GoalFrame::kWorld;
  const BaseRun w = run_on_torso_yaw({{1.0, world}}, 7.0);
  ASSERT_EQ(w.run.summary.goals.size(), 1u);
  ASSERT_TRUE(w.run.summary.goals[0].accepted) << to_string(w.run.summary.goals[0].reason);
  EXPECT_TRUE(w.run.summary.goals[0].reached);
  EXPECT_EQ(count(w.run.summary, GazeEventType::kMotionDone, 1), 1);
  const double world_err = max_error_to_world_point(w, p_w, 2.5);
  // The point moved in B by the base's yaw (+-20 deg about an axis 0.1 m behind).
  double swing = 0.0;
  for (const CycleRecord& c : w.run.records) {
    if (c.t_s < 2.5) continue;
    swing = std::max(swing, angle_between(to_base(w.base->at(c.t_s), p_w), p_w));
  }
  const BaseRun b = run_on_torso_yaw({{1.0, look_at(p_w, 1)}}, 7.0);
  ASSERT_TRUE(b.run.summary.goals[0].accepted);
  const double base_err = max_error_to_world_point(b, p_w, 2.5);
  std::printf("torso-yaw: world goal max %.2f deg off the world point (final %.3f deg), base-frame goal %.2f deg; "
              "the point swung %.1f deg in B\n",
              world_err / kDeg, w.run.summary.goals[0].final_error_deg, base_err / kDeg, swing / kDeg);
  EXPECT_GT(swing, 15.0 * kDeg);
  EXPECT_LT(world_err, 1.0 * kDeg);
  EXPECT_LT(w.run.summary.goals[0].final_error_deg, 1.0);  // the summary judges it in W too
  EXPECT_GT(base_err, 15.0 * kDeg);
  EXPECT_EQ(w.run.summary.joint_limit_violations, 0);
  EXPECT_EQ(w.run.summary.velocity_limit_violations, 0);
}

// The controller alone with a synthetic base pose: the torso turned 30 deg
// left, a world point straight ahead of W is 30 deg right in B, which is
// what the goal's error and the accepted goal's aim say; without a base
// pose, and once the stream is stale, a world goal is refused with the reason.
TEST(GazeGoals, AWorldGoalIsMappedWithTheBasePoseOrRefusedWithoutIt) {
  GazeController ctl(*config().head, config().controller);
  CycleInput in;
  in.q_rad = ctl.home_posture();
  in.t_s = 0.03;
  ctl.step(in);
  const Eigen::Vector3d p_w(1.5, 0.0, 0.1);
  GazeGoal g = look_at(p_w, 1);
  g.frame = GoalFrame::kWorld;
  EXPECT_EQ(ctl.submit_goal(g, 0.04), GoalRejectReason::kUnknownFrame);
  GazeEvent e;
  std::string text;
  while (ctl.events().pop(e)) text = e.text.data();
  EXPECT_NE(text.find("frame world needs a fresh base-motion stream"), std::string::npos) << text;

  BaseMotion base;
  base.R_wb = Eigen::AngleAxisd(30.0 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (int i = 0; i <= 10; ++i) {
    base.t_s = 0.05 + 0.005 * i;
    base.seq = static_cast<uint64_t>(i + 1);
    EXPECT_EQ(ctl.add_base_motion(base, base.t_s), BaseMotionVerdict::kAccepted);
  }
  g.goal_seq = 2;
  ASSERT_EQ(ctl.submit_goal(g, 0.1), GoalRejectReason::kNone);
  in.t_s = 0.1;
  const CycleOutput& out = ctl.step(in);
  // The reference: the world point in B by hand, p_B = R^T p_W (the base at the origin).
  const Eigen::Vector3d p_b = base.R_wb.transpose() * p_w;
  EXPECT_NEAR(pointing_angles(p_b)[0], -30.0 * kDeg, 1e-9);
  EXPECT_NEAR(out.goal_error_rad, error_to(in.q_rad, p_b), 1e-9);
  EXPECT_GT(out.goal_error_rad, 25.0 * kDeg);  // not the B point p_w straight ahead
  EXPECT_EQ(out.goal_mode, GoalMode::kLookAtPoint);

  // The stream stops: STALE, and a new world goal is refused.
  in.t_s = 0.3;
  ctl.step(in);
  EXPECT_EQ(ctl.egomotion_state(), EgomotionState::kStale);
  g.goal_seq = 3;
  EXPECT_EQ(ctl.submit_goal(g, 0.31), GoalRejectReason::kUnknownFrame);
}

// "look-at 0 0 1" is above the head, not behind it (issue 23, part 6): the
// rejection's text says where the point is.
TEST(GazeGoals, APointNotInFrontSaysWhereItIs) {
  GazeController ctl(*config().head, config().controller);
  const struct {
    Eigen::Vector3d p;
    const char* where;
  } cases[] = {{{0.0, 0.0, 1.0}, "above the head"}, {{-1.0, 0.0, 0.0}, "behind the head"},
               {{0.0, 0.0, -1.0}, "below the head"}, {{0.0, 1.0, 0.2}, "left of the head"},
               {{-0.1, -1.0, 0.0}, "right of the head"}};
  uint64_t seq = 0;
  for (const auto& c : cases) {
    EXPECT_EQ(ctl.submit_goal(look_at(c.p, ++seq), 0.01), GoalRejectReason::kBehindHead);
    GazeEvent e;
    std::string text;
    while (ctl.events().pop(e)) text = e.text.data();
    EXPECT_NE(text.find(c.where), std::string::npos) << text;
    EXPECT_EQ(text.find(c.where == std::string("behind the head") ? "above" : "behind"), std::string::npos) << text;
  }
}

// Every event's text says more than its type (issue 23, part 6: no
// "SACCADE_ONSET: SACCADE_ONSET"): a script with saccades, a preemption,
// a target, HOME and a rejection. Catches an event pushed without words.
TEST(GazeGoals, EveryEventSaysMoreThanItsType) {
  GazeGoal track1 = goal(GoalMode::kTrackTarget, 2);
  track1.target_id = 1;
  const SimRun r = run("static",
                       {{1.0, look_at({1.0, 0.4, 0.2}, 1)},
                        {2.0, track1},
                        {3.5, goal(GoalMode::kHome, 3)},
                        {5.0, look_at({-1.0, 0.0, 0.0}, 4)},
                        {5.1, goal(GoalMode::kRelax, 5)}},
                       6.0, {"point:1.2,-0.4,0.3"});
  std::array<int, kGazeEventTypeCount> seen{};
  for (const GazeEvent& e : r.summary.events) {
    const std::string text = e.text.data(), type = to_string(e.type);
    ++seen[static_cast<size_t>(e.type)];
    EXPECT_GT(text.size(), 10u) << type;
    EXPECT_EQ(text.find(type), std::string::npos) << type << ": " << text;
  }
  for (GazeEventType t : {GazeEventType::kGoalAccepted, GazeEventType::kGoalRejected, GazeEventType::kGoalPreempted,
                          GazeEventType::kMotionOnset, GazeEventType::kMotionDone, GazeEventType::kSaccadeOnset,
                          GazeEventType::kSaccadeDone, GazeEventType::kTargetAcquired}) {
    EXPECT_GT(seen[static_cast<size_t>(t)], 0) << to_string(t) << " not seen: the script does not cover it";
  }
}
