// The goal's lifecycle (goal_manager.hpp, docs/GOALS.md "Goal lifecycle"):
// every transition of GoalPhase, the MOTION_DONE latch and the joint-state
// link, one by one, with the events each sends. No head model, no simulator.
#include "gaze/goal_manager.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

namespace {

using namespace gaze;

GazeGoal goal(GoalMode m, uint64_t seq, uint32_t client = 7) {
  GazeGoal g;
  g.client_id = client;
  g.goal_seq = seq;
  g.mode = m;
  return g;
}

std::vector<GazeEvent> drain(EventQueue& q) {
  std::vector<GazeEvent> v;
  GazeEvent e;
  while (q.pop(e)) v.push_back(e);
  return v;
}

std::vector<GazeEventType> types(EventQueue& q) {
  std::vector<GazeEventType> v;
  for (const GazeEvent& e : drain(q)) v.push_back(e.type);
  return v;
}

class GoalManagerTest : public ::testing::Test {
 protected:
  GoalManagerTest() : gm(params(), 6) {}
  static GoalParams params() {
    GoalParams p;
    p.tolerance_rad = 0.01;
    p.dwell_s = 0.1;
    return p;
  }
  void accept(const GazeGoal& g, double t = 0.0, const VecJ* route = nullptr) {
    gm.accept(g, Eigen::Vector3d(1.0, 0.0, 0.0), Eigen::Vector2d::Zero(), route, t, q, 0.0);
  }
  GoalManager gm;
  EventQueue q;
};

// Catches: a default goal that is not the paper's (track target 0, no
// saccades), or one that would send MOTION_ONSET.
TEST_F(GoalManagerTest, TheDefaultGoalSeeksTargetZero) {
  EXPECT_TRUE(gm.goal().is_default());
  EXPECT_TRUE(gm.tracking());
  EXPECT_EQ(gm.goal().target_id, 0U);
  EXPECT_EQ(gm.phase(), GoalPhase::kSeeking);
  EXPECT_FALSE(gm.saccades_enabled());
  EXPECT_FALSE(gm.begin());  // nothing to judge: no onset for a target
  EXPECT_EQ(gm.joint_link(), JointLink::kNone);
  EXPECT_FALSE(gm.have_joint_state());
}

// Catches: a static goal whose first cycle is not marked (no onset judged,
// or judged twice), an accept without GOAL_ACCEPTED, the aim not kept.
TEST_F(GoalManagerTest, AcceptThenTheFirstCycleBeginsTheApproach) {
  accept(goal(GoalMode::kLookAtPoint, 1), 2.0);
  const std::vector<GazeEvent> ev = drain(q);
  ASSERT_EQ(ev.size(), 1U);  // no GOAL_PREEMPTED for the default goal
  EXPECT_EQ(ev[0].type, GazeEventType::kGoalAccepted);
  EXPECT_EQ(ev[0].t_s, 2.0);
  EXPECT_EQ(ev[0].goal_seq, 1U);
  EXPECT_EQ(gm.phase(), GoalPhase::kPending);
  EXPECT_EQ(gm.aim_point_m(), Eigen::Vector3d(1.0, 0.0, 0.0));
  EXPECT_EQ(gm.accepted(), 1U);
  EXPECT_TRUE(gm.begin());
  EXPECT_EQ(gm.phase(), GoalPhase::kApproach);
  EXPECT_FALSE(gm.begin());
  EXPECT_TRUE(gm.saccades_enabled());  // goals.saccades by default
}

// Catches: a route planned at validation and not driven, or never handed
// over to the gaze law.
TEST_F(GoalManagerTest, ARoutedGoalRoutesThenApproaches) {
  VecJ q_route = VecJ::Constant(6, 0.3);
  accept(goal(GoalMode::kLookAtAngles, 1), 0.0, &q_route);
  EXPECT_EQ(gm.phase(), GoalPhase::kPendingRoute);
  EXPECT_EQ(gm.route_posture(), q_route);
  EXPECT_TRUE(gm.begin());
  EXPECT_EQ(gm.phase(), GoalPhase::kRouting);
  gm.route_done();
  EXPECT_EQ(gm.phase(), GoalPhase::kApproach);
  // A later goal without a route does not route.
  accept(goal(GoalMode::kLookAtAngles, 2));
  EXPECT_EQ(gm.phase(), GoalPhase::kPending);
}

// Catches: GOAL_PREEMPTED missing, sent for the new goal instead of the old,
// or the old goal's progress carried over to the new one.
TEST_F(GoalManagerTest, TheNewestGoalPreemptsTheOneInForce) {
  accept(goal(GoalMode::kLookAtPoint, 1));
  gm.begin();
  gm.update_progress(0.0, 0.0, false, q, 0.0);
  gm.update_progress(0.2, 0.0, false, q, 0.0);
  ASSERT_TRUE(gm.motion_done());
  drain(q);
  accept(goal(GoalMode::kHold, 5, 9), 1.0);
  const std::vector<GazeEvent> ev = drain(q);
  ASSERT_EQ(ev.size(), 2U);
  EXPECT_EQ(ev[0].type, GazeEventType::kGoalPreempted);
  EXPECT_EQ(ev[0].client_id, 7U);
  EXPECT_EQ(ev[0].goal_seq, 1U);
  EXPECT_STREQ(ev[0].text.data(), "preempted by goal 5 of client 9");
  EXPECT_EQ(ev[1].type, GazeEventType::kGoalAccepted);
  EXPECT_EQ(ev[1].client_id, 9U);
  EXPECT_FALSE(gm.motion_done());
  EXPECT_EQ(gm.phase(), GoalPhase::kPending);
  EXPECT_EQ(gm.goal().mode, GoalMode::kHold);
}

// Catches: a rejected goal that changes the goal in force, or whose event
// lacks the reason and its words.
TEST_F(GoalManagerTest, ARejectedGoalChangesNothing) {
  accept(goal(GoalMode::kLookAtPoint, 1));
  drain(q);
  gm.reject(goal(GoalMode::kLookAtPoint, 2), GoalRejectReason::kBehindHead, "x = -1.000 m", 3.0, q, 0.25);
  const std::vector<GazeEvent> ev = drain(q);
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_EQ(ev[0].type, GazeEventType::kGoalRejected);
  EXPECT_EQ(ev[0].reason, GoalRejectReason::kBehindHead);
  EXPECT_EQ(ev[0].goal_seq, 2U);
  EXPECT_EQ(ev[0].error_rad, 0.25);
  EXPECT_EQ(std::string(ev[0].text.data()), std::string(to_string(GoalRejectReason::kBehindHead)) + ": x = -1.000 m");
  EXPECT_EQ(gm.goal().goal_seq, 1U);
  EXPECT_EQ(gm.rejected(), 1U);
  EXPECT_EQ(gm.accepted(), 1U);
}

// Catches: MOTION_DONE before the dwell, while a planned profile still runs,
// more than once, or a reached goal that a small error (within twice the
// tolerance) would restart.
TEST_F(GoalManagerTest, ReachedAfterTheDwellAndPushedOffBeyondTwiceTheTolerance) {
  accept(goal(GoalMode::kLookAtPoint, 1));
  gm.begin();
  drain(q);
  EXPECT_EQ(gm.update_progress(0.00, 0.5, false, q, 0.5), GoalState::kMoving);
  EXPECT_EQ(gm.update_progress(0.03, 0.005, false, q, 0.005), GoalState::kMoving);
  EXPECT_EQ(gm.update_progress(0.12, 0.005, true, q, 0.005), GoalState::kMoving);  // a profile runs
  EXPECT_TRUE(types(q).empty());
  EXPECT_EQ(gm.update_progress(0.13, 0.005, false, q, 0.005), GoalState::kReached);  // 0.1 s within
  const std::vector<GazeEvent> ev = drain(q);
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_EQ(ev[0].type, GazeEventType::kMotionDone);
  EXPECT_EQ(ev[0].error_rad, 0.005);
  EXPECT_EQ(gm.update_progress(0.16, 0.005, false, q, 0.005), GoalState::kReached);
  EXPECT_EQ(gm.update_progress(0.19, 0.015, false, q, 0.015), GoalState::kReached);  // within 2 tol
  EXPECT_TRUE(types(q).empty());
  EXPECT_EQ(gm.update_progress(0.22, 0.03, false, q, 0.03), GoalState::kMoving);  // pushed off
  EXPECT_EQ(types(q), std::vector<GazeEventType>{GazeEventType::kMotionOnset});
  // The dwell starts again from the return within tolerance.
  EXPECT_EQ(gm.update_progress(0.25, 0.0, false, q, 0.0), GoalState::kMoving);
  EXPECT_EQ(gm.update_progress(0.34, 0.0, false, q, 0.0), GoalState::kMoving);
  EXPECT_EQ(gm.update_progress(0.35, 0.0, false, q, 0.0), GoalState::kReached);
  EXPECT_EQ(types(q), std::vector<GazeEventType>{GazeEventType::kMotionDone});
}

// Catches: the goal's own tolerance and dwell ignored.
TEST_F(GoalManagerTest, AGoalsToleranceAndDwellOverrideTheDefaults) {
  EXPECT_EQ(gm.tolerance_rad(), 0.01);
  EXPECT_EQ(gm.dwell_s(), 0.1);
  GazeGoal g = goal(GoalMode::kLookAtPoint, 1);
  g.tolerance_rad = 0.05;
  g.dwell_s = 0.5;
  accept(g);
  EXPECT_EQ(gm.tolerance_rad(), 0.05);
  EXPECT_EQ(gm.dwell_s(), 0.5);
  g.goal_seq = 2;
  g.saccades = SaccadeOption::kOff;
  accept(g);
  EXPECT_FALSE(gm.saccades_enabled());
}

// Catches: TARGET_ACQUIRED sent every cycle or never, TARGET_LOST without a
// prior acquisition, MOTION_DONE repeated after a loss (it is sent once per
// goal), a tracked goal reported as REACHED or pushed off.
TEST_F(GoalManagerTest, TrackingAcquiresLosesAndReacquires) {
  GazeGoal g = goal(GoalMode::kTrackTarget, 1);
  g.target_id = 3;
  accept(g);
  drain(q);
  EXPECT_EQ(gm.phase(), GoalPhase::kSeeking);
  gm.lose_target(0.0, q, 0.0);  // not acquired: nothing to lose
  EXPECT_TRUE(types(q).empty());
  EXPECT_TRUE(gm.acquire(0.03, q, 0.2));
  EXPECT_FALSE(gm.acquire(0.06, q, 0.2));
  EXPECT_EQ(gm.phase(), GoalPhase::kTracking);
  const std::vector<GazeEvent> ev = drain(q);
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_EQ(ev[0].type, GazeEventType::kTargetAcquired);
  EXPECT_EQ(ev[0].target_id, 3U);
  EXPECT_EQ(gm.update_progress(0.06, 0.001, false, q, 0.001), GoalState::kTracking);
  EXPECT_EQ(gm.update_progress(0.16, 0.001, false, q, 0.001), GoalState::kTracking);
  EXPECT_EQ(types(q), std::vector<GazeEventType>{GazeEventType::kMotionDone});
  EXPECT_EQ(gm.update_progress(0.19, 1.0, false, q, 1.0), GoalState::kTracking);  // no push-off for targets
  EXPECT_TRUE(types(q).empty());
  gm.lose_target(0.5, q, 1.0);
  EXPECT_EQ(gm.phase(), GoalPhase::kSeeking);
  EXPECT_EQ(types(q), std::vector<GazeEventType>{GazeEventType::kTargetLost});
  EXPECT_TRUE(gm.acquire(1.0, q, 0.3));
  EXPECT_EQ(types(q), std::vector<GazeEventType>{GazeEventType::kTargetAcquired});
  gm.update_progress(1.0, 0.0, false, q, 0.0);
  gm.update_progress(1.2, 0.0, false, q, 0.0);
  EXPECT_TRUE(types(q).empty());  // MOTION_DONE once per goal
}

// Catches: SUSPENDED before any joint state was seen, sent every cycle of
// the outage, RESUMED without a suspension, a suspension lost across a new
// goal.
TEST_F(GoalManagerTest, SuspendedOnJointStateLossAndResumedOnItsReturn) {
  gm.joint_state_lost(0.0, q, 0.0);
  EXPECT_EQ(gm.joint_link(), JointLink::kNone);
  EXPECT_TRUE(types(q).empty());
  gm.joint_state_valid(0.03, q, 0.0);
  EXPECT_EQ(gm.joint_link(), JointLink::kValid);
  EXPECT_TRUE(gm.have_joint_state());
  EXPECT_TRUE(types(q).empty());
  gm.joint_state_lost(0.06, q, 0.1);
  gm.joint_state_lost(0.09, q, 0.1);
  EXPECT_EQ(gm.joint_link(), JointLink::kLost);
  std::vector<GazeEvent> ev = drain(q);
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_EQ(ev[0].type, GazeEventType::kSuspended);
  EXPECT_STREQ(ev[0].text.data(), "joint state missing or invalid: head stopped");
  accept(goal(GoalMode::kHome, 1), 0.1);
  drain(q);
  gm.joint_state_valid(0.12, q, 0.0);
  ev = drain(q);
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_EQ(ev[0].type, GazeEventType::kResumed);
  EXPECT_EQ(ev[0].mode, GoalMode::kHome);  // the goal in force now
  gm.joint_state_valid(0.15, q, 0.0);
  EXPECT_TRUE(types(q).empty());
}

// Catches: RELAX waiting for a first cycle (an onset), or progress judged.
TEST_F(GoalManagerTest, RelaxIsRelaxedAtOnce) {
  accept(goal(GoalMode::kRelax, 1));
  EXPECT_EQ(gm.phase(), GoalPhase::kRelaxed);
  EXPECT_FALSE(gm.begin());
  EXPECT_FALSE(gm.acquire(0.0, q, 0.0));
  EXPECT_EQ(gm.phase(), GoalPhase::kRelaxed);
}

// Catches: HOME judged without its first cycle, reached before the dwell,
// not restarted when pushed off its posture.
TEST_F(GoalManagerTest, HomeBeginsThenReachesOnItsJoints) {
  accept(goal(GoalMode::kHome, 1));
  EXPECT_EQ(gm.phase(), GoalPhase::kPending);
  EXPECT_TRUE(gm.begin());
  EXPECT_EQ(gm.phase(), GoalPhase::kApproach);
  drain(q);
  // The controller passes 0 when every joint is within home_joint_tolerance_rad, else 1e9.
  EXPECT_EQ(gm.update_progress(0.0, 1e9, false, q, 0.3), GoalState::kMoving);
  EXPECT_EQ(gm.update_progress(0.5, 0.0, false, q, 0.0), GoalState::kMoving);
  EXPECT_EQ(gm.update_progress(0.6, 0.0, false, q, 0.0), GoalState::kReached);
  EXPECT_EQ(types(q), std::vector<GazeEventType>{GazeEventType::kMotionDone});
  EXPECT_EQ(gm.update_progress(0.7, 1e9, false, q, 0.1), GoalState::kMoving);
  EXPECT_EQ(types(q), std::vector<GazeEventType>{GazeEventType::kMotionOnset});
}

// Catches: an event without the goal's identity, the error of the moment, or
// with a target id for a goal that tracks none.
TEST(GoalEvents, PushEventFillsTheGoalsIdentityAndWords) {
  EventQueue q;
  GazeGoal g = goal(GoalMode::kLookAtPoint, 4, 11);
  g.target_id = 5;
  push_event(q, GazeEventType::kMotionOnset, 1.5, g, 0.2);
  push_event(q, GazeEventType::kMotionOnset, 1.6, g, 0.2, GoalRejectReason::kNone, "");
  g.mode = GoalMode::kTrackTarget;
  push_event(q, GazeEventType::kTargetLost, 1.7, g, 0.3, GoalRejectReason::kNone, "gone");
  const std::vector<GazeEvent> ev = drain(q);
  ASSERT_EQ(ev.size(), 3U);
  EXPECT_EQ(ev[0].client_id, 11U);
  EXPECT_EQ(ev[0].goal_seq, 4U);
  EXPECT_EQ(ev[0].target_id, 0U);
  EXPECT_EQ(ev[0].error_rad, 0.2);
  EXPECT_STREQ(ev[0].text.data(), "MOTION_ONSET");
  EXPECT_STREQ(ev[1].text.data(), "MOTION_ONSET");
  EXPECT_EQ(ev[2].target_id, 5U);
  EXPECT_STREQ(ev[2].text.data(), "gone");
  EXPECT_STREQ(to_string(GoalPhase::kRouting), "ROUTING");
}

}  // namespace
