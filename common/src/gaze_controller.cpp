#include "gaze/gaze_controller.hpp"

#include "gaze/posture.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace gaze {

const char* to_string(GazeStatus s) {
  switch (s) {
    case GazeStatus::kWaitingForTarget: return "WAITING_FOR_TARGET";
    case GazeStatus::kTracking: return "TRACKING";
    case GazeStatus::kCoasting: return "COASTING";
    case GazeStatus::kTargetLost: return "TARGET_LOST";
    case GazeStatus::kNoJointState: return "NO_JOINT_STATE";
    case GazeStatus::kFixating: return "FIXATING";
    case GazeStatus::kRelaxed: return "RELAXED";
  }
  return "UNKNOWN";
}

const char* describe(GazeStatus s) {
  switch (s) {
    case GazeStatus::kWaitingForTarget: return "no target observation received yet; head held still";
    case GazeStatus::kTracking: return "tracking the target with fresh observations";
    case GazeStatus::kCoasting: return "observations missing; following the predicted target motion";
    case GazeStatus::kTargetLost: return "observations missing for longer than the coast time; gaze held still";
    case GazeStatus::kNoJointState: return "joint state missing or invalid; no motion commanded";
    case GazeStatus::kFixating: return "moving to or holding an application's gaze goal";
    case GazeStatus::kRelaxed: return "relaxed by an application; zero command";
  }
  return "unknown status";
}

namespace {

Eigen::Vector2d wrapped(const Eigen::Vector2d& a) { return {wrap_angle(a[0]), wrap_angle(a[1])}; }

bool finite_goal(const GazeGoal& g) {
  return g.point_m.allFinite() && g.angles_rad.allFinite() && std::isfinite(g.depth_m) && std::isfinite(g.max_speed_radps) &&
         std::isfinite(g.movement_time_s) && std::isfinite(g.tolerance_rad) && std::isfinite(g.dwell_s) &&
         std::all_of(g.pixel_px.begin(), g.pixel_px.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

GazeControllerParams effective_params(const GazeControllerParams& params) {
  GazeControllerParams p = params;
  if (p.full.enabled) {
    p.estimator.extrapolation_fraction = p.full.extrapolation_fraction;
    p.estimator.jump_reset_nis = p.full.jump_reset_nis;
    p.estimator.imm_smooth_sigma_q = p.full.imm_smooth_sigma_q;
    p.estimator.imm_stay_smooth = p.full.imm_stay_smooth;
    p.estimator.imm_enter_smooth = p.full.imm_enter_smooth;
    if (p.control.gain_mode == GainMode::kAdaptive) {
      p.control.a_kp = p.full.a_kp;
      p.control.b_kp = p.full.b_kp;
      p.control.c_kp = p.full.c_kp;
      p.control.kp_max = p.full.kp_max;
      p.control.kp_delay_margin_rad = p.full.kp_delay_margin_rad;
    }
    if (p.full.feedforward_at_low_speed && p.control.ff_mode == FeedforwardMode::kAdaptive) {
      p.control.ff_slow_speed_lo_radps = p.control.ff_slow_speed_hi_radps = 0.0;
    }
  }
  return p;
}

GazeController::GazeController(const HeadModel& model, const GazeControllerParams& params)
    : model_(model),
      params_(effective_params(params)),
      control_(params_.control),
      control_goal_(params.control),
      ik_(model, params_.ik),
      base_gate_(params_.egomotion) {
  const int n = model.dof();
  const GoalParams& g = params.goals;
  if (g.max_targets < 1 || g.max_targets > 8) {
    throw std::invalid_argument("goals.max_targets: expected an integer in [1, 8], got " + std::to_string(g.max_targets));
  }
  if (g.saccade_priority.size() != 0 && g.saccade_priority.size() != n) {
    throw std::invalid_argument("goals.saccade_priority: expected " + std::to_string(n) + " values, got " +
                                std::to_string(g.saccade_priority.size()));
  }
  slots_.reserve(static_cast<size_t>(g.max_targets));
  for (int i = 0; i < g.max_targets; ++i) slots_.emplace_back(params_.estimator);
  out_.qd_cmd_radps = VecJ::Zero(n);
  out_.ik = ik_.last();
  kin_.J.resize(2, n);
  kin_scratch_.J.resize(2, n);
  J3_.setZero(3, n);
  q_last_ = VecJ::Zero(n);
  q_route_ = route_candidate_ = VecJ::Zero(n);
  // HOME: the lowest posture cost with the camera looking straight ahead (along
  // x_B, at the camera's height in the centre posture) at home_distance_m.
  KinematicsData k;
  kinematics(model, model.centre(), k);
  const Eigen::Vector3d p_home = k.p_m + Eigen::Vector3d(g.home_distance_m, 0.0, 0.0);
  q_home_ = posture_on_target(model, p_home, model.centre(), model.centre()).q_rad;
  kinematics(model, q_home_, k);
  n_home_ = k.n;
  goal_ = GazeGoal{};  // the default goal: track target 0
}

GazeController::TargetSlot* GazeController::slot_of(uint32_t id) {
  for (TargetSlot& s : slots_) {
    if (s.used && s.id == id) return &s;
  }
  return nullptr;
}

const GazeController::TargetSlot* GazeController::slot_of(uint32_t id) const {
  for (const TargetSlot& s : slots_) {
    if (s.used && s.id == id) return &s;
  }
  return nullptr;
}

const TargetEstimator& GazeController::estimator() const {
  const uint32_t id = goal_.mode == GoalMode::kTrackTarget ? goal_.target_id : 0U;
  if (const TargetSlot* s = slot_of(id)) return s->estimator;
  return slots_.front().estimator;
}

EstimatorCounters GazeController::counters() const {
  EstimatorCounters c = evicted_counts_;
  for (const TargetSlot& s : slots_) c += s.estimator.counters();
  c.rejected_no_target_slot += rejected_no_slot_;
  return c;
}

bool GazeController::target_known(uint32_t target_id, double now_s) const {
  const TargetSlot* s = slot_of(target_id);
  return s != nullptr && s->last_arrival_s >= now_s - params_.goals.target_memory_s;
}

GazeController::TargetSlot* GazeController::claim_slot(uint32_t id, double now_s) {
  TargetSlot* s = slot_of(id);
  if (s == nullptr) {
    // A new target: a free estimator, else the one whose target was seen
    // longest ago, if that is longer than target_memory_s and it is not the
    // one being tracked. Never a recently seen target's.
    for (TargetSlot& x : slots_) {
      if (!x.used) {
        s = &x;
        break;
      }
    }
    if (s == nullptr) {
      const uint32_t tracked = goal_.mode == GoalMode::kTrackTarget ? goal_.target_id : UINT32_MAX;
      for (TargetSlot& x : slots_) {
        if (x.id == tracked || x.last_arrival_s >= now_s - params_.goals.target_memory_s) continue;
        if (s == nullptr || x.last_arrival_s < s->last_arrival_s) s = &x;
      }
    }
    if (s == nullptr) {
      ++rejected_no_slot_;
      return nullptr;
    }
    if (s->used) {
      evicted_counts_ += s->estimator.counters();
      s->estimator = TargetEstimator(params_.estimator);
    }
    s->used = true;
    s->id = id;
    s->last_capture_s = -1e300;
    s->last_arrival_s = -1e300;
    s->lost = false;
  }
  return s;
}

MeasurementVerdict GazeController::set_target_truth(uint32_t target_id, double t_s, const Eigen::Vector3d& p_m,
                                                    const Eigen::Vector3d& v_mps, const Eigen::Vector3d& a_mps2) {
  TargetSlot* s = claim_slot(target_id, t_s);
  if (s == nullptr) return MeasurementVerdict::kRejectedNoTargetSlot;
  if (!(p_m.allFinite() && v_mps.allFinite() && a_mps2.allFinite() && std::isfinite(t_s))) {
    return MeasurementVerdict::kRejectedNotFinite;
  }
  update_egomotion(t_s);
  if (ego_state_ != EgomotionState::kOff) {
    // The filter runs in W (docs/CORE.md "Egomotion compensation"); the
    // acceleration is only rotated (the base's own acceleration is not known).
    const BaseMotion& b = base_at(t_s);
    s->estimator.set_truth(t_s, to_world(b, p_m), world_velocity(b, p_m, v_mps), b.R_wb * a_mps2);
  } else {
    s->estimator.set_truth(t_s, p_m, v_mps, a_mps2);
  }
  s->last_capture_s = t_s;
  s->last_arrival_s = t_s;
  s->lost = false;
  return MeasurementVerdict::kFused;
}

MeasurementVerdict GazeController::add_measurement(const Measurement& m, double now_s) {
  TargetSlot* s = claim_slot(m.target_id, now_s);
  if (s == nullptr) return MeasurementVerdict::kRejectedNoTargetSlot;
  update_egomotion(now_s);
  MeasurementVerdict v;
  if (ego_state_ != EgomotionState::kOff && std::isfinite(m.capture_time_s)) {
    // Into W with the base where it was when the frame was captured.
    Measurement mw = m;
    mw.p_m = to_world(base_at(m.capture_time_s), m.p_m);
    v = s->estimator.add_measurement(mw, now_s);
  } else {
    v = s->estimator.add_measurement(m, now_s);
  }
  if (v == MeasurementVerdict::kFused) {
    s->last_capture_s = m.capture_time_s;
    s->last_arrival_s = now_s;
    s->lost = false;
  }
  return v;
}

void GazeController::event(GazeEventType type, double t_s, const GazeGoal& g, GoalRejectReason reason, const char* detail) {
  GazeEvent e;
  e.t_s = t_s;
  e.type = type;
  e.client_id = g.client_id;
  e.goal_seq = g.goal_seq;
  e.mode = g.mode;
  e.reason = reason;
  e.target_id = g.mode == GoalMode::kTrackTarget ? g.target_id : 0U;
  e.error_rad = out_.goal_error_rad;
  const char* words = detail != nullptr && detail[0] != '\0' ? detail : to_string(type);
  std::snprintf(e.text.data(), e.text.size(), "%s", words);
  events_.push(e);
}

double GazeController::goal_tolerance() const {
  return goal_.tolerance_rad > 0.0 ? goal_.tolerance_rad : params_.goals.tolerance_rad;
}

double GazeController::goal_dwell() const { return goal_.dwell_s > 0.0 ? goal_.dwell_s : params_.goals.dwell_s; }

bool GazeController::saccades_enabled() const {
  if (goal_.is_default()) return false;  // no goal sent: the paper's controller, unchanged
  switch (goal_.saccades) {
    case SaccadeOption::kOn: return true;
    case SaccadeOption::kOff: return false;
    case SaccadeOption::kDefault: break;
  }
  return params_.goals.saccades;
}

bool GazeController::reachable(bool use_point, const Eigen::Vector3d& point_m, const Eigen::Vector2d& angles_rad,
                               uint32_t lock_mask, double tolerance_rad) {
  // A local search: from the current posture and, if that fails, from HOME
  // with the locked joints where they are now. In the second case the
  // differential control from here would get stuck at a joint limit too: the
  // goal is approached in joint space to the posture found (route_candidate_).
  route_candidate_needed_ = false;
  if (reachable_from(have_q_ ? q_last_ : q_home_, use_point, point_m, angles_rad, lock_mask, tolerance_rad,
                     route_candidate_)) {
    return true;
  }
  if (!have_q_) return false;
  VecJ q = q_home_;
  for (int i = 0; i < model_.dof(); ++i) {
    if ((lock_mask >> i) & 1U) q[i] = q_last_[i];
  }
  route_candidate_needed_ = reachable_from(q, use_point, point_m, angles_rad, lock_mask, tolerance_rad, route_candidate_);
  return route_candidate_needed_;
}

bool GazeController::reachable_from(const VecJ& q_start, bool use_point, const Eigen::Vector3d& point_m,
                                    const Eigen::Vector2d& angles_rad, uint32_t lock_mask, double tolerance_rad,
                                    VecJ& q) {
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
  const double margin = params_.ik.limit_margin_rad;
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

GoalRejectReason GazeController::validate(const GazeGoal& g, double now_s, Eigen::Vector3d& point_m,
                                          Eigen::Vector2d& angles_rad, char* detail, size_t size) {
  const GoalParams& p = params_.goals;
  const int n = model_.dof();
  route_candidate_needed_ = false;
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
  const double tol = g.tolerance_rad > 0.0 ? g.tolerance_rad : p.tolerance_rad;
  const KinematicsData& k = kin_;  // the last step's posture (valid when have_q_)
  auto check_point = [&](const Eigen::Vector3d& pt) {
    if (pt.x() <= 0.0) {
      std::snprintf(detail, size, "x = %.3f m, expected x > 0 (in front of the head)", pt.x());
      return GoalRejectReason::kBehindHead;
    }
    const Eigen::Vector3d from = have_q_ ? k.p_m : Eigen::Vector3d::Zero();
    const double d = (pt - from).norm();
    if (d < p.min_distance_m || d > p.max_distance_m) {
      std::snprintf(detail, size, "distance %.3f m, expected [%g, %g] m", d, p.min_distance_m, p.max_distance_m);
      return GoalRejectReason::kOutOfRange;
    }
    if (!reachable(true, pt, Eigen::Vector2d::Zero(), g.lock_mask, tol)) {
      std::snprintf(detail, size, "no posture%s in the joint limits sees (%.2f, %.2f, %.2f) m%s",
                    g.lock_mask != 0U ? " of the free joints" : "", pt.x(), pt.y(), pt.z(),
                    model_.two_eyes() ? " with both eyes" : "");
      return GoalRejectReason::kOutOfReach;
    }
    point_m = pt;
    return GoalRejectReason::kNone;
  };
  switch (g.mode) {
    case GoalMode::kTrackTarget:
      if (!target_known(g.target_id, now_s)) {
        std::snprintf(detail, size, "target %u not seen in the last %g s", g.target_id, p.target_memory_s);
        return GoalRejectReason::kUnknownTarget;
      }
      return GoalRejectReason::kNone;
    case GoalMode::kLookAtPoint:
      if (g.frame != GoalFrame::kHeadBase) {
        std::snprintf(detail, size, "frame %d: only the head base frame (0) exists", static_cast<int>(g.frame));
        return GoalRejectReason::kUnknownFrame;
      }
      return check_point(g.point_m);
    case GoalMode::kLookAtPixel: {
      if (g.camera != 0) {
        std::snprintf(detail, size, "camera %u: the model has camera 0 only", g.camera);
        return GoalRejectReason::kBadCamera;
      }
      if (!have_q_) {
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
      const Eigen::Vector3d in_cam(depth, -(u - p.principal_u_px) / p.focal_length_px * depth,
                                   -(v - p.principal_v_px) / p.focal_length_px * depth);
      return check_point(k.T_base_cam * in_cam);
    }
    case GoalMode::kLookAtAngles: {
      if (g.relative && !have_q_) {
        std::snprintf(detail, size, "relative angles need the current posture: no joint state yet");
        return GoalRejectReason::kNoJointState;
      }
      angles_rad = g.relative ? Eigen::Vector2d(k.theta_rad + g.angles_rad) : g.angles_rad;
      angles_rad[0] = wrap_angle(angles_rad[0]);
      if (std::abs(angles_rad[1]) >= 1.5 || !reachable(false, Eigen::Vector3d::Zero(), angles_rad, g.lock_mask, tol)) {
        std::snprintf(detail, size, "pan %.1f, tilt %.1f deg: no posture%s in the joint limits",
                      angles_rad[0] * 57.29577951308232, angles_rad[1] * 57.29577951308232,
                      g.lock_mask != 0U ? " of the free joints" : "");
        return GoalRejectReason::kOutOfReach;
      }
      return GoalRejectReason::kNone;
    }
    case GoalMode::kHold:
      if (!have_q_) {
        std::snprintf(detail, size, "hold needs the current posture: no joint state yet");
        return GoalRejectReason::kNoJointState;
      }
      point_m = out_.fixation_point_m;
      return GoalRejectReason::kNone;
    case GoalMode::kHome:
    case GoalMode::kRelax: return GoalRejectReason::kNone;
  }
  return GoalRejectReason::kUnknownMode;
}

GoalRejectReason GazeController::submit_goal(const GazeGoal& g, double now_s) {
  char detail[96] = {0};
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector2d angles = Eigen::Vector2d::Zero();
  const GoalRejectReason r = validate(g, now_s, point, angles, detail, sizeof detail);
  if (r != GoalRejectReason::kBadIdentity && r != GoalRejectReason::kStaleSequence) {
    // Remember the client's newest sequence (also of a rejected goal: no replays).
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
  if (r != GoalRejectReason::kNone) {
    ++goals_rejected_;
    char text[96];
    std::snprintf(text, sizeof text, "%s: %s", to_string(r), detail);
    event(GazeEventType::kGoalRejected, now_s, g, r, text);
    return r;
  }
  if (!goal_.is_default()) {
    char text[96];
    std::snprintf(text, sizeof text, "preempted by goal %llu of client %u", static_cast<unsigned long long>(g.goal_seq),
                  g.client_id);
    event(GazeEventType::kGoalPreempted, now_s, goal_, GoalRejectReason::kNone, text);
  }
  goal_ = g;
  aim_point_m_ = point;
  aim_angles_rad_ = angles;
  route_active_ = route_candidate_needed_;
  if (route_active_) q_route_ = route_candidate_;
  goal_started_ = false;
  within_since_s_ = -1.0;
  done_sent_ = false;
  tracking_seen_ = false;
  profile_active_ = false;
  ++goals_accepted_;
  event(GazeEventType::kGoalAccepted, now_s, goal_);
  return GoalRejectReason::kNone;
}

BaseMotionVerdict GazeController::add_base_motion(const BaseMotion& b, double now_s) {
  if (!params_.egomotion.compensation) return BaseMotionVerdict::kDisabled;
  return base_gate_.offer(b, now_s);
}

const BaseMotion& GazeController::base_at(double t_s) {
  if (ego_state_ != EgomotionState::kCompensating) return base_held_;
  base_gate_.pose_at(t_s, base_scratch_);
  return base_scratch_;
}

void GazeController::update_egomotion(double now_s) {
  if (!params_.egomotion.compensation || !base_gate_.have()) return;  // OFF: the paper's controller
  const bool fresh = base_gate_.fresh(now_s);
  if (fresh && ego_state_ != EgomotionState::kCompensating) {
    // The filters restart at the next observation: what they hold was seen
    // with the base's motion uncompensated (their velocity is the base's as
    // much as the target's, their position as old as their last fusion, and
    // the base's motion since then is unknown when the stream was out).
    // Measured against keeping them: docs/CORE.md "Egomotion compensation".
    for (TargetSlot& s : slots_) {
      if (s.used) s.estimator.reset();
    }
    const char* text = ego_state_ == EgomotionState::kOff ? "base motion received: compensating the base's motion"
                                                          : "base motion fresh again: compensating";
    ego_state_ = EgomotionState::kCompensating;
    event(GazeEventType::kEgomotionResumed, now_s, goal_, GoalRejectReason::kNone, text);
  } else if (!fresh && ego_state_ == EgomotionState::kCompensating) {
    // Stale: the base is held where it was last seen, at rest. The filter's
    // frame stays continuous, and the base's motion from now on is seen as
    // target motion: the paper's controller, never an extrapolated base.
    base_held_ = base_gate_.newest();
    // The filters' velocities in W become the target's velocity seen from
    // the held frame: the base's motion at its newest sample, from now on
    // seen as target motion, is handed over once (v - v_b - omega x (p -
    // p_b)) instead of found again by the filter over the next frames
    // (EgomotionClosedLoop.StreamOutageFallsBackSafely: the peak at the
    // fallback 6.78 -> 4.03 deg under torso yaw). The base itself is never
    // extrapolated: the frames in flight were captured near its newest sample.
    for (TargetSlot& s : slots_) {
      if (!s.used || !s.estimator.initialised()) continue;
      const Eigen::Vector3d p = s.estimator.estimate_m();
      s.estimator.add_velocity(-(base_held_.v_w_mps + base_held_.omega_w_radps.cross(p - base_held_.p_wb_m)));
    }
    base_held_.omega_w_radps.setZero();
    base_held_.v_w_mps.setZero();
    ego_state_ = EgomotionState::kStale;
    ++ego_fallbacks_;
    char text[96];
    std::snprintf(text, sizeof text, "base motion stale (none accepted for %.0f ms): compensation off",
                  1e3 * base_gate_.age_s(now_s));
    event(GazeEventType::kEgomotionLost, now_s, goal_, GoalRejectReason::kNone, text);
  }
}

void GazeController::no_motion(GazeStatus s) {
  out_.status = s;
  out_.qd_cmd_radps.setZero(model_.dof());
  out_.saccade_active = false;
  ik_.reset();  // the next motion starts from rest: no stale velocity weights
}

void GazeController::update_progress(double t_s, double error_rad, bool tracking) {
  const double tol = goal_tolerance();
  if (error_rad <= tol) {
    if (within_since_s_ < 0.0) within_since_s_ = t_s;
    if (!done_sent_ && !profile_active_ && t_s - within_since_s_ >= goal_dwell() - 1e-9) {
      done_sent_ = true;
      event(GazeEventType::kMotionDone, t_s, goal_);
    }
  } else {
    within_since_s_ = -1.0;
    if (done_sent_ && !tracking && error_rad > 2.0 * tol) {
      // A reached goal pushed off (the body moved, a joint was forced): a new motion.
      done_sent_ = false;
      event(GazeEventType::kMotionOnset, t_s, goal_);
    }
  }
  out_.goal_state = tracking ? GoalState::kTracking : (done_sent_ ? GoalState::kReached : GoalState::kMoving);
}

double GazeController::joint_move(const VecJ& q_rad, const VecJ& q_target_rad) {
  const GoalParams& g = params_.goals;
  double worst = 0.0;
  for (int i = 0; i < model_.dof(); ++i) {
    if ((goal_.lock_mask >> i) & 1U) {
      out_.qd_cmd_radps[i] = 0.0;
      continue;
    }
    const double e = q_target_rad[i] - q_rad[i];
    worst = std::max(worst, std::abs(e));
    const double vmax = g.home_speed_fraction * model_.joint(i).qd_max_radps;
    out_.qd_cmd_radps[i] = std::clamp(g.home_gain_per_s * e, -vmax, vmax);
  }
  out_.ik.qd_radps = out_.qd_cmd_radps;
  out_.saccade_active = false;
  out_.status = GazeStatus::kFixating;
  return worst;
}

const CycleOutput& GazeController::step_home(const CycleInput& in) {
  const GoalParams& g = params_.goals;
  const double worst = joint_move(in.q_rad, q_home_);
  out_.goal_error_rad = angle_between(kin_.n, n_home_);
  out_.fixation_point_m = kin_.p_m + kin_.n * g.home_distance_m;
  if (!goal_started_) {
    goal_started_ = true;
    ik_.reset();
    if (worst > g.home_joint_tolerance_rad) event(GazeEventType::kMotionOnset, in.t_s, goal_);
  }
  // Done on the joints (HOME is a posture), not on the gaze angle alone.
  update_progress(in.t_s, worst <= g.home_joint_tolerance_rad ? 0.0 : 1e9, false);
  return out_;
}

const CycleOutput& GazeController::step(const CycleInput& in) {
  const int n = model_.dof();
  const GoalParams& gp = params_.goals;
  const double T = params_.control.period_s;
  // The loop beyond the period: the servos' velocity lag and the network's measured delay.
  control_.set_loop_delay(params_.ik.stop_lag_s + (std::isfinite(in.loop_delay_s) ? in.loop_delay_s : 0.0));
  out_.goal_client_id = goal_.client_id;
  out_.goal_seq = goal_.goal_seq;
  out_.goal_mode = goal_.mode;
  out_.tracked_target_id = goal_.mode == GoalMode::kTrackTarget ? goal_.target_id : 0U;
  TargetSlot* slot = goal_.mode == GoalMode::kTrackTarget ? slot_of(goal_.target_id) : nullptr;
  out_.observation_age_s = in.t_s - (slot != nullptr ? slot->last_capture_s : -1e300);  // reported in every status
  update_egomotion(in.t_s);
  out_.egomotion = ego_state_;
  out_.base_motion_age_s = base_gate_.age_s(in.t_s);
  if (!in.joint_state_valid || in.q_rad.size() != n || !in.q_rad.allFinite()) {
    if (have_q_ && !suspended_) {
      suspended_ = true;
      event(GazeEventType::kSuspended, in.t_s, goal_, GoalRejectReason::kNone, "joint state missing or invalid: head stopped");
    }
    out_.goal_state = GoalState::kSuspended;
    profile_active_ = false;
    no_motion(GazeStatus::kNoJointState);
    return out_;
  }
  if (suspended_) {
    suspended_ = false;
    event(GazeEventType::kResumed, in.t_s, goal_, GoalRejectReason::kNone, "joint state back: goal resumed");
  }
  have_q_ = true;
  q_last_ = in.q_rad;
  kinematics(model_, in.q_rad, kin_);
  out_.control.theta_rad = kin_.theta_rad;
  ik_.set_lock_mask(goal_.lock_mask);

  if (goal_.mode == GoalMode::kRelax) {
    out_.goal_error_rad = 0.0;
    out_.fixation_point_m = kin_.p_m + kin_.n * gp.default_depth_m;
    out_.goal_state = GoalState::kRelaxed;
    goal_started_ = true;
    no_motion(GazeStatus::kRelaxed);
    return out_;
  }
  if (goal_.mode == GoalMode::kHome) return step_home(in);

  // The goal's direction now and one period ahead, and its depth.
  const bool tracking = goal_.mode == GoalMode::kTrackTarget;
  Eigen::Vector2d th_goal, th_goal_next;
  Eigen::Vector3d dir;
  double depth_m = gp.default_depth_m;
  if (tracking) {
    if (slot == nullptr || !slot->estimator.initialised()) {
      out_.goal_state = GoalState::kWaiting;
      out_.goal_error_rad = 0.0;
      out_.fixation_point_m = kin_.p_m + kin_.n * gp.default_depth_m;
      no_motion(slot != nullptr && slot->lost ? GazeStatus::kTargetLost : GazeStatus::kWaitingForTarget);
      return out_;
    }
    if (out_.observation_age_s > params_.supervisor.coast_s) {
      // Lost: hold the gaze, and start a fresh track when the target returns so
      // that a stale velocity estimate cannot make the head jump.
      slot->estimator.reset();
      slot->lost = true;
      if (tracking_seen_) {
        tracking_seen_ = false;
        event(GazeEventType::kTargetLost, in.t_s, goal_, GoalRejectReason::kNone, "target not seen for the coast time");
      }
      out_.goal_state = GoalState::kWaiting;
      profile_active_ = false;
      no_motion(GazeStatus::kTargetLost);
      return out_;
    }
    slot->estimator.predict_to(in.t_s);
    out_.estimate_m = slot->estimator.estimate_m();
    out_.prediction_m = slot->estimator.prediction_m();
    if (ego_state_ != EgomotionState::kOff) {
      // The filter tracks the target in W. Into B with the base now; the
      // prediction one period ahead moves by the target's velocity relative
      // to the moving base (the vestibulo-ocular reflex in the feedforward):
      // v_rel_B = R^T (v_W - v_base - omega x (p_W - p_base)).
      const BaseMotion& b = base_at(in.t_s);
      const double T_e = params_.estimator.period_s;
      const Eigen::Vector3d p_w = out_.estimate_m;
      const Eigen::Vector3d v_w = (out_.prediction_m - p_w) / T_e;
      out_.estimate_m = to_base(b, p_w);
      // The base's part at t + lead (EgomotionParams::lead_loop_delay).
      base_lead_ = b;
      if (ego_state_ == EgomotionState::kCompensating && params_.egomotion.lead_loop_delay) {
        const double lead_s = 0.5 * T_e + params_.ik.stop_lag_s + (std::isfinite(in.loop_delay_s) ? in.loop_delay_s : 0.0);
        base_gate_.predict(in.t_s + lead_s, base_lead_);
      }
#ifdef GAZE_MUTATION_EGOMOTION_SIGN
      out_.prediction_m = out_.estimate_m - T_e * relative_velocity_b(base_lead_, p_w, v_w);  // docs/MUTATIONS.md: sign flipped
#else
      out_.prediction_m = out_.estimate_m + T_e * relative_velocity_b(base_lead_, p_w, v_w);
#endif
    }
    dir = out_.estimate_m - kin_.p_m;
    th_goal = pointing_angles(dir);
    th_goal_next = pointing_angles(out_.prediction_m - kin_.p_m);
    depth_m = dir.norm();
  } else if (goal_.mode == GoalMode::kLookAtAngles) {
    th_goal = th_goal_next = aim_angles_rad_;
    dir = direction_from_angles(aim_angles_rad_);
  } else {
    dir = aim_point_m_ - kin_.p_m;
    th_goal = th_goal_next = pointing_angles(dir);
    depth_m = dir.norm();
  }
  const double error = angle_between(kin_.n, dir);
  out_.goal_error_rad = error;
  out_.fixation_point_m = kin_.p_m + kin_.n * depth_m;
  // Two-eye heads: the point the vergence row fixates (the estimate and its
  // prediction, the goal point, or the goal direction at its depth), the
  // vergence it needs now and one period ahead, and the vergence error.
  const bool eyes = model_.two_eyes();
  double gamma_rad = 0.0, gamma_goal_rad = 0.0, gamma_goal_next_rad = 0.0;
  if (eyes) {
    Eigen::Vector3d v_now = aim_point_m_, v_next = aim_point_m_;
    if (tracking) {
      v_now = out_.estimate_m;
      v_next = out_.prediction_m;
    } else if (goal_.mode == GoalMode::kLookAtAngles) {
      v_now = v_next = kin_.p_m + dir.normalized() * depth_m;
    }
    gamma_rad = vergence_angle(model_, in.q_rad);
    gamma_goal_rad = vergence_demand(model_, kin_, v_now);
    gamma_goal_next_rad = vergence_demand(model_, kin_, v_next);
  }
  // What a movement must cover: the larger of the pointing error and the
  // vergence error (a look-at point nearer on the same line is all vergence).
  const double move_rad = eyes ? std::max(error, std::abs(wrap_angle(gamma_goal_rad - gamma_rad))) : error;

  // Onset of a goal, and the planned movements: a movement time asked for, or
  // a saccade when the error is large (for targets: when one is acquired).
  bool saccade_candidate = !tracking;
  if (!goal_started_) {
    goal_started_ = true;
    if (!tracking && move_rad > gp.onset_error_rad) {
      event(GazeEventType::kMotionOnset, in.t_s, goal_);
      if (goal_.movement_time_s > 0.0) {
        profile_active_ = true;
        profile_is_saccade_ = false;
        profile_t0_s_ = in.t_s;
        profile_duration_s_ = goal_.movement_time_s;
        profile_theta0_rad_ = kin_.theta_rad;
        profile_gamma0_rad_ = gamma_rad;
      }
    }
  }
  if (route_active_) {
    // Joint space to the posture found at validation, then the gaze law.
    if (joint_move(in.q_rad, q_route_) > gp.route_handover_rad) {
      ik_.reset();
      profile_active_ = false;  // a movement time applies to the gaze law's part
      update_progress(in.t_s, error, false);
      return out_;
    }
    route_active_ = false;
  }
  if (tracking && !tracking_seen_) {
    tracking_seen_ = true;
    saccade_candidate = true;  // acquisition (or a switch to this target): a saccade may catch it
    event(GazeEventType::kTargetAcquired, in.t_s, goal_);
  }
  if (!profile_active_ && saccade_candidate && saccades_enabled() && goal_.movement_time_s <= 0.0 &&
      move_rad > gp.saccade_threshold_rad && in.t_s >= saccade_end_s_ + gp.saccade_inhibition_s) {
    double v = gp.saccade_peak_speed_radps;
    if (goal_.max_speed_radps > 0.0) v = std::min(v, goal_.max_speed_radps);
    profile_active_ = true;
    profile_is_saccade_ = true;
    profile_t0_s_ = in.t_s;
    profile_duration_s_ = std::max(2.0 * T, min_jerk_duration(move_rad, v, gp.saccade_peak_accel_radps2));
    profile_theta0_rad_ = kin_.theta_rad;
    profile_gamma0_rad_ = gamma_rad;
    event(GazeEventType::kSaccadeOnset, in.t_s, goal_);
  }
  // The profile runs on past its end by the settle time (the reference then
  // stays on the goal, with the profile's stiff feedback), so that the servos'
  // lag is caught up at the profile's gain, not at the slow K_p of small errors.
  const double settle_s = profile_is_saccade_ ? gp.saccade_settle_s : 0.0;
  if (profile_active_ && in.t_s - profile_t0_s_ >= profile_duration_s_ + settle_s) {
    profile_active_ = false;
    if (profile_is_saccade_) {
      saccade_end_s_ = in.t_s;
      event(GazeEventType::kSaccadeDone, in.t_s, goal_);
    }
  }

  if (profile_active_) {
    // theta_ref(t) = theta0 + (theta_goal(t) - theta0) s(tau): the goal may
    // move (a target, the parallax of a point) and the profile follows it.
    // The command holds for one period and the servos answer it lag_s late:
    // the feed-forward is the profile's mean speed over [t + lag, t + T + lag].
    const double lag_s = params_.ik.stop_lag_s;
    const double tau = (in.t_s + lag_s - profile_t0_s_) / profile_duration_s_;
    const double tau_next = (in.t_s + T + lag_s - profile_t0_s_) / profile_duration_s_;
    const Eigen::Vector2d ref = profile_theta0_rad_ + wrapped(th_goal - profile_theta0_rad_) * min_jerk(tau);
    const Eigen::Vector2d ref_next = profile_theta0_rad_ + wrapped(th_goal_next - profile_theta0_rad_) * min_jerk(tau_next);
    ControlOutput& c = out_.control;
    c.theta_rad = kin_.theta_rad;
    c.theta_f_rad = ref;
    c.theta_f_next_rad = ref_next;
    c.dtheta_rad = wrapped(ref - kin_.theta_rad);
    c.kp = Eigen::Vector2d::Constant(gp.saccade_gain_per_s);
    c.kff = Eigen::Vector2d::Ones();
    c.theta_dot_fb_radps = gp.saccade_gain_per_s * c.dtheta_rad;
    // The servos reach a commanded speed only at their acceleration limit,
    // within the period: the feed-forward asks for the profile's speed at
    // t + lead, so that the mean speed over the period is the profile's.
    const double tau_lead = (in.t_s + gp.saccade_lead_s - profile_t0_s_) / profile_duration_s_;
    c.theta_dot_ff_radps = gp.saccade_lead_s > 0.0
                               ? Eigen::Vector2d(wrapped(th_goal - profile_theta0_rad_) * min_jerk_rate(tau_lead) / profile_duration_s_)
                               : Eigen::Vector2d(wrapped(ref_next - ref) / T);
    c.theta_dot_radps = c.theta_dot_fb_radps + c.theta_dot_ff_radps;
    if (eyes) {
      // The vergence on the same profile (iCub's gaze controller moves the
      // vergence with the saccade too): both eyes arrive together.
      RowControl& vr = out_.vergence;
      const double dg = wrap_angle(gamma_goal_rad - profile_gamma0_rad_);
      vr.theta_rad = gamma_rad;
      vr.theta_f_rad = profile_gamma0_rad_ + dg * min_jerk(tau);
      vr.theta_f_next_rad = profile_gamma0_rad_ + wrap_angle(gamma_goal_next_rad - profile_gamma0_rad_) * min_jerk(tau_next);
      vr.dtheta_rad = wrap_angle(vr.theta_f_rad - gamma_rad);
      vr.kp = gp.saccade_gain_per_s;
      vr.kff = 1.0;
      vr.theta_dot_fb_radps = gp.saccade_gain_per_s * vr.dtheta_rad;
      vr.theta_dot_ff_radps = gp.saccade_lead_s > 0.0 ? dg * min_jerk_rate(tau_lead) / profile_duration_s_
                                                      : (vr.theta_f_next_rad - vr.theta_f_rad) / T;
      vr.theta_dot_radps = vr.theta_dot_fb_radps + vr.theta_dot_ff_radps;
    }
  } else if (tracking) {
    out_.control = control_.step(kin_.theta_rad, kin_.p_m, out_.estimate_m, out_.prediction_m);
  } else {
    out_.control = control_goal_.step_angles(kin_.theta_rad, th_goal, th_goal_next);
  }
  if (goal_.max_speed_radps > 0.0) {
    const double speed = out_.control.theta_dot_radps.norm();
    if (speed > goal_.max_speed_radps) out_.control.theta_dot_radps *= goal_.max_speed_radps / speed;
  }
  const bool saccade = profile_active_ && profile_is_saccade_;
  ik_.set_priority_override(saccade && gp.saccade_priority.size() == n ? &gp.saccade_priority : nullptr);
  if (eyes) {
    // Third row: the vergence toward the point the main axis aims at, on the
    // movement's profile (above), else with the same law as the pointing rows.
    if (!profile_active_) {
      const ControlLaw& law = tracking ? control_ : control_goal_;
      out_.vergence = law.step_row(gamma_rad, gamma_goal_rad, gamma_goal_next_rad);
    }
    fixation_jacobian(model_, kin_, J3_);
    const Eigen::Vector3d task_dot(out_.control.theta_dot_radps[0], out_.control.theta_dot_radps[1],
                                   out_.vergence.theta_dot_radps);
    out_.ik = ik_.step(in.q_rad, J3_, task_dot);
#ifdef GAZE_MUTATION_RIGHT_PAN_HELD
    out_.ik.qd_radps[model_.second_pan_index()] = 0.0;  // docs/MUTATIONS.md: no vergence
#endif
  } else {
    out_.ik = ik_.step(in.q_rad, kin_.J, out_.control.theta_dot_radps);
  }
  ik_.set_priority_override(nullptr);
  out_.qd_cmd_radps = out_.ik.qd_radps;
  out_.saccade_active = saccade;
  // Reached when both eyes are (the vergence error stands for the second eye's).
  update_progress(in.t_s, move_rad, tracking);
  if (tracking) {
    // Coasting: measurements are older than one camera period plus latency.
    out_.status =
        out_.observation_age_s > params_.supervisor.stale_after_s ? GazeStatus::kCoasting : GazeStatus::kTracking;
  } else {
    out_.status = GazeStatus::kFixating;
  }
  return out_;
}

}  // namespace gaze
