#include "gaze/goal_checker.hpp"

#include "gaze/inverse_kinematics.hpp"
#include "gaze/stereo_camera.hpp"
#include "gaze/vergence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace gaze {

namespace {

Eigen::Vector2d wrapped(const Eigen::Vector2d& a) { return {wrap_angle(a[0]), wrap_angle(a[1])}; }

bool finite_goal(const GazeGoal& g) {
  return g.point_m.allFinite() && g.angles_rad.allFinite() && std::isfinite(g.depth_m) && std::isfinite(g.max_speed_radps) &&
         std::isfinite(g.movement_time_s) && std::isfinite(g.tolerance_rad) && std::isfinite(g.dwell_s) &&
         std::all_of(g.pixel_px.begin(), g.pixel_px.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

GoalChecker::GoalChecker(const HeadModel& model, const GoalParams& params, double limit_margin_rad)
    : model_(model), params_(params), limit_margin_rad_(limit_margin_rad) {
  kin_scratch_.J.resize(2, model.dof());
  route_candidate_ = VecJ::Zero(model.dof());
}

void GoalChecker::remember(const GazeGoal& g, double now_s) {
  // The client's newest sequence (also of a rejected goal: no replays).
  ClientBook* b = nullptr;
  for (ClientBook& x : clients_) {
    if (x.client_id == g.client_id) b = &x;
  }
  if (b == nullptr) {
    b = &clients_[0];
    for (ClientBook& x : clients_) {
      if (x.last_s < b->last_s) b = &x;
    }
  }
  *b = ClientBook{g.client_id, g.goal_seq, now_s};
}

bool GoalChecker::reachable(bool use_point, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad,
                            uint32_t lock_mask, double tolerance_rad, const GoalCheckContext& ctx, bool& route) {
  // A local search: from the current posture and, if that fails, from HOME
  // with the locked joints where they are now. In the second case the
  // differential control from here would get stuck at a joint limit too: the
  // goal is approached in joint space to the posture found (route_candidate_).
  route = false;
  if (reachable_from(ctx.have_joint_state ? ctx.q_last_rad : ctx.q_home_rad, use_point, point_m, angles_rad, lock_mask,
                     tolerance_rad, route_candidate_)) {
    return true;
  }
  if (!ctx.have_joint_state) return false;
  VecJ q = ctx.q_home_rad;
  for (int i = 0; i < model_.dof(); ++i) {
    if ((lock_mask >> i) & 1U) q[i] = ctx.q_last_rad[i];
  }
  route = reachable_from(q, use_point, point_m, angles_rad, lock_mask, tolerance_rad, route_candidate_);
  return route;
}

bool GoalChecker::reachable_from(const VecJ& q_start, bool use_point, const Eigen::Vector3d& point_m,
                                 const Eigen::Vector2d& angles_rad, uint32_t lock_mask, double tolerance_rad, VecJ& q) {
  // Gauss-Newton on the pointing angles with the unlocked joints, clamped to
  // their limits (a joint that reaches a limit is held there from then on).
  // Fixed-size workspaces: no allocation.
  // A two-eye head and a point: both eyes must see it (the 3-row fixation
  // task: the main eye's pan and tilt plus the vergence), so a point that
  // only the left eye can reach (the right pan at its limit) is out of reach.
  const int n = model_.dof();
  const bool both_eyes = use_point && model_.two_eyes();
  q = q_start;
  uint32_t blocked = lock_mask;
  const double margin = limit_margin_rad_;
  auto seen = [&](const Eigen::Vector3d& dir) {
    if (angle_between(kin_scratch_.n, dir) > tolerance_rad) return false;
    return !both_eyes || angle_between(kin_scratch_.n2, point_m - kin_scratch_.p2_m) <= tolerance_rad;
  };
  for (int it = 0; it < 100; ++it) {
    kinematics(model_, q, kin_scratch_);
    const Eigen::Vector3d dir = use_point ? Eigen::Vector3d(point_m - kin_scratch_.p_m) : direction_from_angles(angles_rad);
    if (seen(dir)) return true;
    const Eigen::Vector2d e = wrapped(pointing_angles(dir) - kin_scratch_.theta_rad);
    VecJ dq;
    if (both_eyes) {
      fixation_jacobian(model_, kin_scratch_, J3_scratch_);
      for (int i = 0; i < n; ++i) {
        if ((blocked >> i) & 1U) J3_scratch_.col(i).setZero();
      }
      damped_pinv(J3_scratch_, 0.02, 0.05, pinv3_scratch_);
      const Eigen::Vector3d e3(e[0], e[1], wrap_angle(vergence_demand(model_, kin_scratch_, point_m) - vergence_angle(model_, q)));
      dq = pinv3_scratch_ * e3;
    } else {
      J_scratch_ = kin_scratch_.J;
      for (int i = 0; i < n; ++i) {
        if ((blocked >> i) & 1U) J_scratch_.col(i).setZero();
      }
      damped_pinv(J_scratch_, 0.02, 0.05, pinv_scratch_);
      dq = pinv_scratch_ * e;
    }
    const double step = dq.norm();
    if (step < 1e-10) break;
    if (step > 0.3) dq *= 0.3 / step;
    for (int i = 0; i < n; ++i) {
      if ((blocked >> i) & 1U) continue;
      const Joint& j = model_.joint(i);
      const double lo = j.q_min_rad + margin, hi = j.q_max_rad - margin;
      q[i] += dq[i];
      if (q[i] <= lo || q[i] >= hi) {
        q[i] = std::clamp(q[i], lo, hi);
        blocked |= 1U << i;
      }
    }
  }
  kinematics(model_, q, kin_scratch_);
  const Eigen::Vector3d dir = use_point ? Eigen::Vector3d(point_m - kin_scratch_.p_m) : direction_from_angles(angles_rad);
  return seen(dir);
}

GoalRejectReason GoalChecker::check_form(const GazeGoal& g, char* detail, size_t size) const {
  const GoalParams& p = params_;
  const int n = model_.dof();
  if (g.client_id == 0 || g.goal_seq == 0) {
    std::snprintf(detail, size, "client id and goal seq must be nonzero, got client %u seq %llu", g.client_id,
                  static_cast<unsigned long long>(g.goal_seq));
    return GoalRejectReason::kBadIdentity;
  }
  for (const ClientBook& b : clients_) {
    if (b.client_id == g.client_id && g.goal_seq <= b.last_seq) {
      std::snprintf(detail, size, "goal seq %llu of client %u not above its last %llu",
                    static_cast<unsigned long long>(g.goal_seq), g.client_id, static_cast<unsigned long long>(b.last_seq));
      return GoalRejectReason::kStaleSequence;
    }
  }
  if (static_cast<int>(g.mode) >= kGoalModeCount) {
    std::snprintf(detail, size, "mode %d, expected 0..%d", static_cast<int>(g.mode), kGoalModeCount - 1);
    return GoalRejectReason::kUnknownMode;
  }
  if (!finite_goal(g)) {
    std::snprintf(detail, size, "a number of the goal is NaN or infinite");
    return GoalRejectReason::kNotFinite;
  }
  if (g.tolerance_rad < 0.0 || g.tolerance_rad > p.max_tolerance_rad || g.dwell_s < 0.0 || g.dwell_s > p.max_dwell_s ||
      g.max_speed_radps < 0.0 || g.movement_time_s < 0.0 || g.movement_time_s > p.max_movement_time_s ||
      static_cast<int>(g.saccades) > 2) {
    std::snprintf(detail, size, "tolerance [0, %g] rad, dwell [0, %g] s, speed >= 0, movement time [0, %g] s expected",
                  p.max_tolerance_rad, p.max_dwell_s, p.max_movement_time_s);
    return GoalRejectReason::kBadOption;
  }
  const uint32_t all = n >= 32 ? 0xFFFFFFFFU : ((1U << n) - 1U);
  if ((g.lock_mask & ~all) != 0U) {
    std::snprintf(detail, size, "lock mask 0x%x has bits beyond the %d joints", g.lock_mask, n);
    return GoalRejectReason::kBadLockMask;
  }
  if (g.lock_mask == all && g.mode != GoalMode::kRelax) {
    std::snprintf(detail, size, "all %d joints locked: nothing could move", n);
    return GoalRejectReason::kAllJointsLocked;
  }
  return GoalRejectReason::kNone;
}

GoalRejectReason GoalChecker::check_point(const GazeGoal& g, const Eigen::Vector3d& pt, double tol,
                                          const GoalCheckContext& ctx, CheckedGoal& out, char* detail, size_t size) {
  const GoalParams& p = params_;
  if (pt.x() <= 0.0) {
    // Where the point is, in words: a point straight above (0 0 1) is not "behind".
    const double ax = std::abs(pt.x()), ay = std::abs(pt.y()), az = std::abs(pt.z());
    const char* where = ax >= ay && ax >= az ? "behind the head"
                        : az >= ay           ? (pt.z() > 0.0 ? "above the head" : "below the head")
                                             : (pt.y() > 0.0 ? "left of the head" : "right of the head");
    std::snprintf(detail, size, "%s at (%.3f, %.3f, %.3f) m, expected x > 0", where, pt.x(), pt.y(), pt.z());
    return GoalRejectReason::kBehindHead;
  }
  const Eigen::Vector3d from = ctx.have_joint_state ? ctx.kin.p_m : Eigen::Vector3d::Zero();
  const double d = (pt - from).norm();
  if (d < p.min_distance_m || d > p.max_distance_m) {
    std::snprintf(detail, size, "distance %.3f m, expected [%g, %g] m", d, p.min_distance_m, p.max_distance_m);
    return GoalRejectReason::kOutOfRange;
  }
  if (!reachable(true, pt, Eigen::Vector2d::Zero(), g.lock_mask, tol, ctx, out.route)) {
    std::snprintf(detail, size, "no posture%s in the joint limits sees (%.2f, %.2f, %.2f) m%s",
                  g.lock_mask != 0U ? " of the free joints" : "", pt.x(), pt.y(), pt.z(),
                  model_.two_eyes() ? " with both eyes" : "");
    return GoalRejectReason::kOutOfReach;
  }
  out.point_m = pt;
  return GoalRejectReason::kNone;
}

GoalRejectReason GoalChecker::check_pixel(const GazeGoal& g, double tol, const GoalCheckContext& ctx, CheckedGoal& out,
                                          char* detail, size_t size) {
  const GoalParams& p = params_;
  if (g.camera != 0) {
    std::snprintf(detail, size, "camera %u: the model has camera 0 only", g.camera);
    return GoalRejectReason::kBadCamera;
  }
  if (!ctx.have_joint_state) {
    std::snprintf(detail, size, "a pixel needs the current camera pose: no joint state yet");
    return GoalRejectReason::kNoJointState;
  }
  const int n_px = g.stereo ? 2 : 1;
  for (int c = 0; c < n_px; ++c) {
    const double u = g.pixel_px[2 * c], v = g.pixel_px[2 * c + 1];
    if (u < 0.0 || u >= p.image_width_px || v < 0.0 || v >= p.image_height_px) {
      std::snprintf(detail, size, "pixel (%.1f, %.1f) outside the %gx%g image", u, v, p.image_width_px, p.image_height_px);
      return GoalRejectReason::kPixelOutsideImage;
    }
  }
  double u = g.pixel_px[0], v = g.pixel_px[1], depth = g.depth_m;
  if (g.stereo) {
    const double disparity = g.pixel_px[0] - g.pixel_px[2];
    depth = disparity > 0.0 ? p.focal_length_px * p.stereo_baseline_m / disparity : -1.0;
    if (depth < p.min_distance_m || depth > p.max_distance_m) {
      std::snprintf(detail, size, "disparity %.2f px gives no depth in [%g, %g] m", disparity, p.min_distance_m,
                    p.max_distance_m);
      return GoalRejectReason::kBadDisparity;
    }
    u = 0.5 * (g.pixel_px[0] + g.pixel_px[2]);
    v = 0.5 * (g.pixel_px[1] + g.pixel_px[3]);
  } else if (depth < p.min_distance_m || depth > p.max_distance_m) {
    std::snprintf(detail, size, "depth %.3f m, expected [%g, %g] m", depth, p.min_distance_m, p.max_distance_m);
    return GoalRejectReason::kOutOfRange;
  }
  // Camera frame E: x along the optical axis, y left, z up; image u to the right, v down.
  // A mono pixel of the distorted image is undistorted first (the calibration's lens model).
  CameraIntrinsics cam;
  cam.fx_px = p.focal_length_px;
  cam.fy_px = p.focal_length_v_px > 0.0 ? p.focal_length_v_px : p.focal_length_px;
  cam.cx_px = p.principal_u_px;
  cam.cy_px = p.principal_v_px;
  if (!g.stereo) cam.dist = p.lens_distortion;
  const Eigen::Vector2d xy = cam.undistort(Eigen::Vector2d(u, v));
  const Eigen::Vector3d in_cam(depth, -xy.x() * depth, -xy.y() * depth);
  return check_point(g, ctx.kin.T_base_cam * in_cam, tol, ctx, out, detail, size);
}

GoalRejectReason GoalChecker::check(const GazeGoal& g, const GoalCheckContext& ctx, CheckedGoal& out, char* detail,
                                    size_t size) {
  const GoalParams& p = params_;
  out.route = false;
  const GoalRejectReason form = check_form(g, detail, size);
  if (form != GoalRejectReason::kNone) return form;
  const double tol = g.tolerance_rad > 0.0 ? g.tolerance_rad : p.tolerance_rad;
  const KinematicsData& k = ctx.kin;  // the last step's posture (valid when have_joint_state)
  switch (g.mode) {
    case GoalMode::kTrackTarget:
      if (!ctx.target_known) {
        std::snprintf(detail, size, "target %u not seen in the last %g s", g.target_id, p.target_memory_s);
        return GoalRejectReason::kUnknownTarget;
      }
      return GoalRejectReason::kNone;
    case GoalMode::kLookAtPoint:
      if (g.frame == GoalFrame::kWorld) {
        // The world (odometry) frame of the egomotion stream: checked where
        // the point is in B now; the controller maps it every cycle.
        if (ctx.base_now == nullptr) {
          std::snprintf(detail, size, "frame world needs a fresh base-motion stream (gaze/base_motion): none");
          return GoalRejectReason::kUnknownFrame;
        }
        return check_point(g, to_base(*ctx.base_now, g.point_m), tol, ctx, out, detail, size);
      }
      if (g.frame != GoalFrame::kHeadBase) {
        std::snprintf(detail, size, "frame %d: expected 0 (head base) or 1 (world)", static_cast<int>(g.frame));
        return GoalRejectReason::kUnknownFrame;
      }
      return check_point(g, g.point_m, tol, ctx, out, detail, size);
    case GoalMode::kLookAtPixel: return check_pixel(g, tol, ctx, out, detail, size);
    case GoalMode::kLookAtAngles: {
      if (g.relative && !ctx.have_joint_state) {
        std::snprintf(detail, size, "relative angles need the current posture: no joint state yet");
        return GoalRejectReason::kNoJointState;
      }
      Eigen::Vector2d& angles_rad = out.angles_rad;
      angles_rad = g.relative ? Eigen::Vector2d(k.theta_rad + g.angles_rad) : g.angles_rad;
      angles_rad[0] = wrap_angle(angles_rad[0]);
      if (std::abs(angles_rad[1]) >= 1.5 ||
          !reachable(false, Eigen::Vector3d::Zero(), angles_rad, g.lock_mask, tol, ctx, out.route)) {
        std::snprintf(detail, size, "pan %.1f, tilt %.1f deg: no posture%s in the joint limits",
                      angles_rad[0] * 57.29577951308232, angles_rad[1] * 57.29577951308232,
                      g.lock_mask != 0U ? " of the free joints" : "");
        return GoalRejectReason::kOutOfReach;
      }
      return GoalRejectReason::kNone;
    }
    case GoalMode::kHold:
      if (!ctx.have_joint_state) {
        std::snprintf(detail, size, "hold needs the current posture: no joint state yet");
        return GoalRejectReason::kNoJointState;
      }
      out.point_m = ctx.fixation_point_m;
      return GoalRejectReason::kNone;
    case GoalMode::kHome:
    case GoalMode::kRelax: return GoalRejectReason::kNone;
  }
  return GoalRejectReason::kUnknownMode;
}

}  // namespace gaze
