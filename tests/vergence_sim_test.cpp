// The two-eye head in the closed-loop simulator (gaze_sim --model 7dof): both
// eyes on the target and the vergence against the true target's, on the
// paper's trajectory and the depth approaches (2.5 -> 0.5 m, 2.5 -> 0.3 m),
// with the shipped configuration. Bounds: the worst of seeds 1-3 measured
// when written (docs/CORE.md "Two eyes") + 10 %. At 0.3 m and 0.2 m to the
// left the right eye reaches its pan limit: the vergence error peaks there.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "gaze/make_trajectory.hpp"
#include "gaze/vergence.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

namespace {

struct Bounds {
  double left_rms, left_max, right_rms, right_max, vergence_rms, vergence_max;
};

gaze::SimSummary run(const std::string& trajectory, uint64_t seed, const std::string& model = "7dof") {
  gaze::GazeConfig c = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml", model);
  c.camera.seed = seed;
  gaze::apply_variant(gaze::Variant::kFull, c.controller);
  const auto traj = gaze::make_trajectory(trajectory, c);
  gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
  return sim.run("full");
}

void check(const std::string& trajectory, const Bounds& b) {
  for (uint64_t seed : {1, 2, 3}) {
    const gaze::SimSummary s = run(trajectory, seed);
    std::printf("%s seed %llu: left %.3f/%.3f/%.3f right %.3f/%.3f/%.3f vergence %.3f/%.3f/%.3f (rms/p95/max deg)\n",
                trajectory.c_str(), static_cast<unsigned long long>(seed), s.left_eye_error_deg.rms,
                s.left_eye_error_deg.p95, s.left_eye_error_deg.max, s.right_eye_error_deg.rms, s.right_eye_error_deg.p95,
                s.right_eye_error_deg.max, s.vergence_error_deg.rms, s.vergence_error_deg.p95, s.vergence_error_deg.max);
    ASSERT_TRUE(s.two_eyes);
    EXPECT_EQ(s.joint_range_used.size(), 7u);
    EXPECT_DOUBLE_EQ(s.left_eye_error_deg.rms, s.pointing_error_deg.rms);  // the main axis is the left eye
    EXPECT_LE(s.left_eye_error_deg.rms, b.left_rms) << trajectory << " seed " << seed;
    EXPECT_LE(s.left_eye_error_deg.max, b.left_max) << trajectory << " seed " << seed;
    EXPECT_LE(s.right_eye_error_deg.rms, b.right_rms) << trajectory << " seed " << seed;
    EXPECT_LE(s.right_eye_error_deg.max, b.right_max) << trajectory << " seed " << seed;
    EXPECT_LE(s.vergence_error_deg.rms, b.vergence_rms) << trajectory << " seed " << seed;
    EXPECT_LE(s.vergence_error_deg.max, b.vergence_max) << trajectory << " seed " << seed;
    EXPECT_EQ(s.joint_limit_violations, 0) << trajectory << " seed " << seed;
    EXPECT_EQ(s.velocity_limit_violations, 0) << trajectory << " seed " << seed;
  }
}

// Bounds re-measured with the shipped full controller (full_controller.beyond_paper
// true, gains 60/60/7.5/18), worst of seeds 1-3 in the comments.
TEST(VergenceSim, PaperTrajectoryBothEyesOnTheTarget) {
  check("paper", {1.52, 6.38, 1.53, 6.40, 0.13, 1.41});  // 1.38, 5.80, 1.39, 5.82, 0.12, 1.28
}

TEST(VergenceSim, DepthApproachTo05m) {
  check("depth", {1.28, 6.46, 1.34, 6.52, 0.32, 1.36});  // 1.16, 5.87, 1.22, 5.93, 0.29, 1.24
}

TEST(VergenceSim, DepthApproachTo03m) {
  check("depth_near", {2.03, 9.11, 2.44, 10.61, 0.98, 9.27});  // 1.85, 8.29, 2.22, 9.64, 0.90, 8.43
}

// The right eye is used: its pan follows the depth (it would stay near its
// centre without the vergence row).
TEST(VergenceSim, RightPanFollowsTheDepth) {
  const gaze::SimSummary s = run("depth_near", 1);
  EXPECT_GT(s.joint_max_rad[6] - s.joint_min_rad[6], 0.2);
}

// Both eyes settle on a near target at rest (tracking), and on a near
// look-at point (a goal: the vergence row aims at the goal point).
TEST(VergenceSim, BothEyesSettleOnANearTargetAndOnALookAtPoint) {
  gaze::GazeConfig c = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml", "7dof");
  gaze::apply_variant(gaze::Variant::kFull, c.controller);
  c.sim.duration_s = 5.0;
  const Eigen::Vector3d near(0.45, 0.1, 0.25);
  {
    // Ideal sensing: the camera's noise at 0.45 m (about 1 deg) would hide how far the loop converges.
    gaze::SimParams ideal = c.sim;
    ideal.sensing = gaze::Sensing::kIdeal;
    const auto traj = gaze::make_trajectory("point:0.45,0.1,0.25", c);
    gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, ideal);
    sim.run("full");
    double worst_l = 0.0, worst_r = 0.0, worst_v = 0.0;
    for (const gaze::CycleRecord& r : sim.records()) {
      if (r.t_s < 4.0) continue;
      worst_l = std::max(worst_l, r.left_eye_error_rad);
      worst_r = std::max(worst_r, r.right_eye_error_rad);
      worst_v = std::max(worst_v, r.vergence_error_rad);
    }
    std::printf("near target at rest, 4-5 s: worst left %.3f right %.3f vergence %.3f deg\n", worst_l * 57.3, worst_r * 57.3,
                worst_v * 57.3);
    EXPECT_LT(worst_l * 57.3, 0.05);
    EXPECT_LT(worst_r * 57.3, 0.05);
    EXPECT_LT(worst_v * 57.3, 0.05);
  }
  {
    const auto traj = gaze::make_trajectory("static", c);  // far, at the paper's distance
    gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
    gaze::TimedGoal g;
    g.t_s = 2.0;
    g.goal.client_id = 1;
    g.goal.goal_seq = 1;
    g.goal.mode = gaze::GoalMode::kLookAtPoint;
    g.goal.point_m = near;
    sim.set_goals({g});
    const gaze::SimSummary s = sim.run("full");
    ASSERT_EQ(s.goals.size(), 1u);
    EXPECT_TRUE(s.goals[0].accepted);
    EXPECT_TRUE(s.goals[0].reached);
    gaze::KinematicsData d;
    const gaze::VecJ q = sim.records().back().q_rad;
    gaze::forward_kinematics(*c.head, q, d);
    const gaze::EyeErrors e = gaze::eye_errors(*c.head, d, q, near);
    std::printf("look-at (0.45, 0.1, 0.25) m after 3 s: left %.4f right %.4f vergence %.4f deg\n", e.main_rad * 57.3,
                e.second_rad * 57.3, e.vergence_rad * 57.3);
    EXPECT_LT(e.main_rad * 57.3, 0.1);
    EXPECT_LT(e.second_rad * 57.3, 0.1);
  }
}

// Goal validation on the two-eye head: a look-at point is accepted only if a
// posture in the joint limits puts BOTH optical axes through it. With the
// neck locked (where tracking a target at 1 m left it, turned 4.5 deg to the
// right), a point 0.22 m from the eyes and 32 deg to the left, at eye height,
// is seen by the left eye (pan about 25 deg) but the right eye would need
// about 45 deg of pan, beyond its 30 deg: out of reach. The same point
// with the neck free (it turns) and a far point (1.5 m, 20 deg) with the neck
// locked are accepted and reached by both eyes. Catches a validation of the
// left eye only (the earlier behaviour: the goal accepted, the right eye at
// its stop; shown by disabling the two-eye check: the first case accepted).
TEST(VergenceSim, ALookAtPointBothEyesCannotSeeIsRejected) {
  gaze::GazeConfig c = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml", "7dof");
  gaze::apply_variant(gaze::Variant::kFull, c.controller);
  c.sim.duration_s = 5.0;
  const double a = 32.0 / 57.29577951308232, b = 20.0 / 57.29577951308232;
  const Eigen::Vector3d eyes(0.12, 0.0, 0.1745);  // between the two pan axes at home (config/armar3_head_7dof.urdf)
  const Eigen::Vector3d near_left = eyes + 0.22 * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
  const Eigen::Vector3d far_left = eyes + 1.5 * Eigen::Vector3d(std::cos(b), std::sin(b), 0.0);
  constexpr uint32_t kNeck = 0b0001111;  // neck pitch, roll, yaw, head tilt
  struct Case {
    Eigen::Vector3d p;
    uint32_t lock;
    bool accept;
  } cases[] = {{near_left, kNeck, false}, {near_left, 0U, true}, {far_left, kNeck, true}};
  for (const Case& k : cases) {
    SCOPED_TRACE("point (" + std::to_string(k.p.x()) + ", " + std::to_string(k.p.y()) + ") lock " + std::to_string(k.lock));
    const auto traj = gaze::make_trajectory("static", c);
    gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
    gaze::TimedGoal g;
    g.t_s = 1.0;
    g.goal.client_id = 1;
    g.goal.goal_seq = 1;
    g.goal.mode = gaze::GoalMode::kLookAtPoint;
    g.goal.point_m = k.p;
    g.goal.lock_mask = k.lock;
    sim.set_goals({g});
    const gaze::SimSummary s = sim.run("full");
    ASSERT_EQ(s.goals.size(), 1u);
    EXPECT_EQ(s.goals[0].accepted, k.accept) << gaze::to_string(s.goals[0].reason);
    if (!k.accept) {
      EXPECT_EQ(s.goals[0].reason, gaze::GoalRejectReason::kOutOfReach);
      continue;
    }
    EXPECT_TRUE(s.goals[0].reached);
    gaze::KinematicsData d;
    const gaze::VecJ q = sim.records().back().q_rad;
    gaze::forward_kinematics(*c.head, q, d);
    const gaze::EyeErrors e = gaze::eye_errors(*c.head, d, q, k.p);
    std::printf("look-at (%.2f, %.2f, %.2f) m, lock 0x%x: left %.3f right %.3f deg\n", k.p.x(), k.p.y(), k.p.z(), k.lock,
                e.main_rad * 57.3, e.second_rad * 57.3);
    EXPECT_LT(e.main_rad * 57.3, 0.5);
    EXPECT_LT(e.second_rad * 57.3, 0.5);
  }
}

// A vergence saccade: a look-at point on the same line of sight but nearer
// (1.5 m -> 0.3 m straight ahead of the eyes: 3.6 -> 17.6 deg of vergence,
// almost no pointing change) is a movement of the vergence. With saccades on,
// the vergence follows the saccade's minimum-jerk profile (it fires on the
// vergence error), so both eyes are on the point much sooner than with the
// slow law (saccades off), without overshoot; MOTION_DONE comes only when
// the right eye is there too. Judged on the simulated head's joints against
// the goal point. Catches: the vergence left on the slow law during a
// saccade, a saccade that only looks at the pointing error (none fires), a
// MOTION_DONE on the left eye alone.
TEST(VergenceSim, ANearerPointOnTheSameLineIsAVergenceSaccade) {
  gaze::GazeConfig c = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml", "7dof");
  gaze::apply_variant(gaze::Variant::kFull, c.controller);
  c.sim.duration_s = 4.0;
  const Eigen::Vector3d eyes(0.12, 0.0, 0.1745);
  const Eigen::Vector3d far = eyes + Eigen::Vector3d(1.5, 0, 0), near = eyes + Eigen::Vector3d(0.3, 0, 0);
  struct Result {
    double within_s = -1;   // both eyes within 0.5 deg of the near point from then on [s after the goal]
    double overshoot_deg = 0;  // vergence past the near point's
    double done_s = -1, right_at_done_deg = 0;
    int saccades = 0;
  };
  auto run = [&](gaze::SaccadeOption opt) {
    const auto traj = gaze::make_trajectory("static", c);
    gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
    std::vector<gaze::TimedGoal> goals(2);
    for (int k = 0; k < 2; ++k) {
      goals[k].t_s = k == 0 ? 0.2 : 2.0;
      goals[k].goal.client_id = 1;
      goals[k].goal.goal_seq = static_cast<uint64_t>(k + 1);
      goals[k].goal.mode = gaze::GoalMode::kLookAtPoint;
      goals[k].goal.point_m = k == 0 ? far : near;
      goals[k].goal.saccades = k == 0 ? gaze::SaccadeOption::kOff : opt;
    }
    sim.set_goals(goals);
    const gaze::SimSummary s = sim.run("full");
    Result r;
    EXPECT_EQ(s.goals.size(), 2u);
    if (s.goals.size() == 2) r.saccades = s.goals[1].saccades;
    gaze::KinematicsData d;
    const gaze::VecJ q_end = sim.records().back().q_rad;
    gaze::forward_kinematics(*c.head, q_end, d);
    const double gamma_goal = gaze::vergence_demand(*c.head, d, near);
    for (const gaze::CycleRecord& rec : sim.records()) {
      if (rec.t_s < 2.0) continue;
      gaze::forward_kinematics(*c.head, rec.q_rad, d);
      const gaze::EyeErrors e = gaze::eye_errors(*c.head, d, rec.q_rad, near);
      const bool in = std::max(e.main_rad, e.second_rad) * 57.29577951308232 < 0.5;
      if (in && r.within_s < 0) r.within_s = rec.t_s - 2.0;
      if (!in) r.within_s = -1;
      r.overshoot_deg = std::max(r.overshoot_deg, (gaze::vergence_angle(*c.head, rec.q_rad) - gamma_goal) * 57.29577951308232);
    }
    for (const gaze::GazeEvent& ev : s.events) {
      if (ev.type != gaze::GazeEventType::kMotionDone || ev.goal_seq != 2 || r.done_s >= 0) continue;
      r.done_s = ev.t_s - 2.0;
      for (const gaze::CycleRecord& rec : sim.records()) {
        if (rec.t_s < ev.t_s - 1e-9) continue;
        gaze::forward_kinematics(*c.head, rec.q_rad, d);
        r.right_at_done_deg = gaze::eye_errors(*c.head, d, rec.q_rad, near).second_rad * 57.29577951308232;
        break;
      }
    }
    return r;
  };
  const Result on = run(gaze::SaccadeOption::kOn), off = run(gaze::SaccadeOption::kOff);
  std::printf("1.5 -> 0.3 m straight ahead: saccades on: both eyes within 0.5 deg after %.3f s, vergence overshoot %.3f deg, "
              "MOTION_DONE %.3f s (right eye %.3f deg), saccades %d; off: %.3f s, overshoot %.3f, MOTION_DONE %.3f s (right %.3f)\n",
              on.within_s, on.overshoot_deg, on.done_s, on.right_at_done_deg, on.saccades, off.within_s, off.overshoot_deg, off.done_s,
              off.right_at_done_deg);
  EXPECT_EQ(on.saccades, 1);
  EXPECT_EQ(off.saccades, 0);
  ASSERT_GT(on.within_s, 0.0);
  ASSERT_GT(off.within_s, 0.0);
  EXPECT_LT(on.within_s, 0.7 * off.within_s);
  EXPECT_LT(on.overshoot_deg, 0.5);
  for (const Result* r : {&on, &off}) {
    EXPECT_GE(r->done_s, 0.0) << "no MOTION_DONE";
    const double tol_deg = c.controller.goals.tolerance_rad * 57.29577951308232;
    EXPECT_LT(r->right_at_done_deg, 2.0 * tol_deg) << "MOTION_DONE before the right eye was on the point";
  }
}

// --model 6dof is the shipped sections as written: the paper's head.
TEST(VergenceSim, SixDofVariantIsTheShippedModel) {
  const gaze::SimSummary a = run("paper", 1, "6dof"), b = run("paper", 1, "");
  EXPECT_FALSE(a.two_eyes);
  EXPECT_EQ(a.joint_range_used.size(), 6u);
  EXPECT_EQ(a.pointing_error_deg.rms, b.pointing_error_deg.rms);
  EXPECT_EQ(a.pointing_error_deg.max, b.pointing_error_deg.max);
}

}  // namespace
