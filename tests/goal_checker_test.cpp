// The validation of goals (goal_checker.hpp, docs/GOALS.md "Rejection
// reasons"): the sequence books, the checks that need the last cycle's
// posture, and the route found from HOME. The full table of reasons is
// exercised through the controller in gaze_goals_test.
#include "gaze/config.hpp"
#include "gaze/goal_checker.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/posture.hpp"

#include <gtest/gtest.h>

#include <string>

namespace {

using namespace gaze;

const GazeConfig& config() {
  static const GazeConfig c = load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
  return c;
}

GazeGoal goal(GoalMode m, uint64_t seq, uint32_t client = 7) {
  GazeGoal g;
  g.client_id = client;
  g.goal_seq = seq;
  g.mode = m;
  return g;
}

struct Rig {
  const HeadModel& model = *config().head;
  GoalChecker checker{model, config().controller.goals, config().controller.ik.limit_margin_rad};
  KinematicsData kin;
  VecJ q = model.centre();
  VecJ q_home = model.centre();
  Eigen::Vector3d fixation = Eigen::Vector3d(1.0, 0.0, 0.3);
  Rig() { kinematics(model, q, kin); }
  GoalRejectReason check(const GazeGoal& g, bool have_q, CheckedGoal& out, bool known = false) {
    const GoalCheckContext ctx{kin, have_q, q, q_home, fixation, known};
    char detail[96] = {0};
    return checker.check(g, ctx, out, detail, sizeof detail);
  }
};

// Catches: a replayed or duplicated goal accepted, a rejected goal's seq not
// booked, the books of two clients mixed, the oldest book not the one reused.
TEST(GoalChecker, SequenceBooksRefuseReplays) {
  Rig r;
  CheckedGoal out;
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 0), true, out), GoalRejectReason::kBadIdentity);
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 5, 0), true, out), GoalRejectReason::kBadIdentity);
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 5), true, out), GoalRejectReason::kNone);
  r.checker.remember(goal(GoalMode::kHome, 5), 1.0);
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 5), true, out), GoalRejectReason::kStaleSequence);
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 4), true, out), GoalRejectReason::kStaleSequence);
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 1, 8), true, out), GoalRejectReason::kNone);  // another client
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 6), true, out), GoalRejectReason::kNone);
  // 32 more clients: client 7's book, the oldest, makes room.
  for (uint32_t c = 100; c < 132; ++c) r.checker.remember(goal(GoalMode::kHome, 1, c), 2.0 + c);
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 5), true, out), GoalRejectReason::kNone);
  EXPECT_EQ(r.check(goal(GoalMode::kHome, 1, 131), true, out), GoalRejectReason::kStaleSequence);
}

// Catches: goals that need the current posture accepted without a joint
// state, HOLD not keeping the fixation point, an unknown target accepted.
TEST(GoalChecker, GoalsThatNeedThePostureWaitForAJointState) {
  Rig r;
  CheckedGoal out;
  EXPECT_EQ(r.check(goal(GoalMode::kHold, 1), false, out), GoalRejectReason::kNoJointState);
  GazeGoal rel = goal(GoalMode::kLookAtAngles, 1);
  rel.relative = true;
  EXPECT_EQ(r.check(rel, false, out), GoalRejectReason::kNoJointState);
  GazeGoal px = goal(GoalMode::kLookAtPixel, 1);
  px.pixel_px = {320.0, 240.0, 0.0, 0.0};
  px.depth_m = 1.0;
  EXPECT_EQ(r.check(px, false, out), GoalRejectReason::kNoJointState);
  ASSERT_EQ(r.check(goal(GoalMode::kHold, 1), true, out), GoalRejectReason::kNone);
  EXPECT_EQ(out.point_m, r.fixation);
  EXPECT_FALSE(out.route);
  EXPECT_EQ(r.check(goal(GoalMode::kTrackTarget, 1), true, out, false), GoalRejectReason::kUnknownTarget);
  EXPECT_EQ(r.check(goal(GoalMode::kTrackTarget, 1), true, out, true), GoalRejectReason::kNone);
  // The pixel at the principal point lies on the optical axis at its depth.
  ASSERT_EQ(r.check(px, true, out), GoalRejectReason::kNone);
  EXPECT_LT((out.point_m - (r.kin.T_base_cam * Eigen::Vector3d(1.0, 0.0, 0.0))).norm(), 1e-12);
}

// Catches: a point in reach reported as needing a route, relative angles
// not taken from the current ones, a point behind the head accepted.
TEST(GoalChecker, PointsAndAnglesInReachNeedNoRoute) {
  Rig r;
  CheckedGoal out;
  GazeGoal g = goal(GoalMode::kLookAtPoint, 1);
  g.point_m = Eigen::Vector3d(1.0, 0.2, 0.3);
  ASSERT_EQ(r.check(g, true, out), GoalRejectReason::kNone);
  EXPECT_EQ(out.point_m, g.point_m);
  EXPECT_FALSE(out.route);
  g.point_m.x() = -1.0;
  EXPECT_EQ(r.check(g, true, out), GoalRejectReason::kBehindHead);
  GazeGoal a = goal(GoalMode::kLookAtAngles, 1);
  a.relative = true;
  a.angles_rad = Eigen::Vector2d(0.1, 0.05);
  ASSERT_EQ(r.check(a, true, out), GoalRejectReason::kNone);
  EXPECT_LT((out.angles_rad - (r.kin.theta_rad + a.angles_rad)).norm(), 1e-12);
}

// Catches: a goal the gaze law cannot reach from the current posture (a
// joint limit in the way) refused although HOME's side reaches it, or
// accepted without the route and its posture.
TEST(GoalChecker, AGoalReachableOnlyFromHomeNeedsARoute) {
  // As GazeGoals.AGoalReachableOnlyFromAnotherPostureIsReachedThroughJointSpace:
  // looking far down right, a point far up left.
  Rig r;
  const HeadModel& m = r.model;
  const Eigen::Vector3d down_right(0.01, -1.0, -1.0), up_left(0.05, 1.0, 1.0);
  r.q = posture_on_target(m, down_right, m.centre(), m.centre()).q_rad;
  kinematics(m, r.q, r.kin);
  CheckedGoal out;
  GazeGoal g = goal(GoalMode::kLookAtPoint, 1);
  g.point_m = up_left;
  ASSERT_EQ(r.check(g, true, out), GoalRejectReason::kNone);
  EXPECT_TRUE(out.route);
  // The route's posture sees the point within the tolerance, in the limits.
  KinematicsData k;
  kinematics(m, r.checker.route_posture(), k);
  EXPECT_LE(angle_between(k.n, up_left - k.p_m), config().controller.goals.tolerance_rad);
  for (int i = 0; i < m.dof(); ++i) {
    EXPECT_GE(r.checker.route_posture()[i], m.joint(i).q_min_rad);
    EXPECT_LE(r.checker.route_posture()[i], m.joint(i).q_max_rad);
  }
  // Without a joint state the search starts at HOME: no route needed.
  ASSERT_EQ(r.check(g, false, out), GoalRejectReason::kNone);
  EXPECT_FALSE(out.route);
}

}  // namespace
