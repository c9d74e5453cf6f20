#pragma once
/// The validation of an application goal (docs/GOALS.md "Rejection
/// reasons"): its identity against the clients' sequence books (no replays),
/// its options, its frame, camera, pixel, distance and reach, against the
/// head model and the last joint state. The reach is a bounded local search
/// (Gauss-Newton on the pointing angles with the free joints, clamped to
/// their limits) from the current posture and, if that fails, from HOME with
/// the locked joints where they are: a goal only the second finds is to be
/// approached through joint space to the posture found (CheckedGoal::route,
/// route_posture()). Pure, no allocation after construction, never throws.
#include "gaze/egomotion.hpp"
#include "gaze/goals.hpp"
#include "gaze/head_model.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/types.hpp"

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <cstdint>

namespace gaze {

/// What a goal is checked against: the controller's last cycle.
struct GoalCheckContext {
  const KinematicsData& kin;  ///< the last step's kinematics (valid when have_joint_state)
  bool have_joint_state;      ///< a valid joint state was seen
  const VecJ& q_last_rad;     ///< the last valid joint state
  const VecJ& q_home_rad;     ///< the HOME posture
  const Eigen::Vector3d& fixation_point_m;  ///< HOLD keeps this point [m, B]
  bool target_known;          ///< the goal's target_id was seen within goals.target_memory_s
  /// The head base's pose in the world (odometry) frame of the egomotion
  /// stream now, when it is fresh (EgomotionState::kCompensating); nullptr
  /// otherwise: a goal in FRAME_WORLD is then refused (kUnknownFrame).
  const BaseMotion* base_now = nullptr;
};

/// A goal's resolved aim, filled by GoalChecker::check when it accepts.
struct CheckedGoal {
  /// point, pixel, hold [m, B]; a FRAME_WORLD point: where it was in B when checked
  Eigen::Vector3d point_m = Eigen::Vector3d::Zero();
  Eigen::Vector2d angles_rad = Eigen::Vector2d::Zero();  ///< angles [rad]
  bool route = false;  ///< reachable only from another posture: joint space to route_posture() first
};

class GoalChecker {
 public:
  /// limit_margin_rad: the IK's margin to the joint limits (ik.limit_margin_rad). Allocates.
  GoalChecker(const HeadModel& model, const GoalParams& params, double limit_margin_rad);
  /// kNone with out filled, or why g is refused with words in detail.
  GoalRejectReason check(const GazeGoal& g, const GoalCheckContext& ctx, CheckedGoal& out, char* detail, size_t size);
  /// Books g's (client, seq) at now_s: a later goal of the client must have
  /// a higher seq. The oldest book makes room when all 32 are taken.
  void remember(const GazeGoal& g, double now_s);
  /// The posture the last check's search found from HOME (CheckedGoal::route).
  const VecJ& route_posture() const { return route_candidate_; }

 private:
  GoalRejectReason check_form(const GazeGoal& g, char* detail, size_t size) const;
  GoalRejectReason check_point(const GazeGoal& g, const Eigen::Vector3d& pt, double tol, const GoalCheckContext& ctx,
                               CheckedGoal& out, char* detail, size_t size);
  GoalRejectReason check_pixel(const GazeGoal& g, double tol, const GoalCheckContext& ctx, CheckedGoal& out, char* detail,
                               size_t size);
  /// Can the unlocked joints point the camera at the point (use_point) or the angles, within their limits?
  bool reachable(bool use_point, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad, uint32_t lock_mask,
                 double tolerance_rad, const GoalCheckContext& ctx, bool& route);
  /// The search from q_start; q gets the posture it ended at.
  bool reachable_from(const VecJ& q_start, bool use_point, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad,
                      uint32_t lock_mask, double tolerance_rad, VecJ& q);

  struct ClientBook {
    uint32_t client_id = 0;
    uint64_t last_seq = 0;
    double last_s = -1e300;
  };
  const HeadModel& model_;
  GoalParams params_;
  double limit_margin_rad_;
  std::array<ClientBook, 32> clients_{};
  KinematicsData kin_scratch_;
  TaskJacobian J_scratch_;
  TaskJacobianPinv pinv_scratch_;
  FixationJacobian J3_scratch_;  ///< a two-eye head: both eyes must see the point
  FixationJacobianPinv pinv3_scratch_;
  VecJ route_candidate_;
};

}  // namespace gaze
