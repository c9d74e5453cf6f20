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

namespace {

constexpr double kRadToDeg = 57.29577951308232;

/// goals.max_targets in [1, 8] and a saccade priority of the model's size,
/// or std::invalid_argument.
int checked_max_targets(const HeadModel& model, const GoalParams& g) {
  const int n = model.dof();
  if (g.max_targets < 1 || g.max_targets > 8) {
    throw std::invalid_argument("goals.max_targets: expected an integer in [1, 8], got " + std::to_string(g.max_targets));
  }
  if (g.saccade_priority.size() != 0 && g.saccade_priority.size() != n) {
    throw std::invalid_argument("goals.saccade_priority: expected " + std::to_string(n) + " values, got " +
                                std::to_string(g.saccade_priority.size()));
  }
  return g.max_targets;
}

}  // namespace

/// What one cycle aims at: the goal's pointing angles now and one period
/// ahead, its direction and depth, the pointing error, and on a two-eye head
/// the vergence now and its demand now and one period ahead.
struct GazeController::Aim {
  bool tracking = false;
  bool eyes = false;
  Eigen::Vector2d th_goal, th_goal_next;
  Eigen::Vector3d dir;
  /// A point goal's point now and one period ahead [m, B] (a world point mapped with the base's pose).
  Eigen::Vector3d point_m = Eigen::Vector3d::Zero(), point_next_m = Eigen::Vector3d::Zero();
  double depth_m = 0.0;
  double error = 0.0;
  double gamma_rad = 0.0, gamma_goal_rad = 0.0, gamma_goal_next_rad = 0.0;
  /// What a movement must cover: the larger of the pointing error and the
  /// vergence error (a look-at point nearer on the same line is all vergence).
  double move_rad = 0.0;
};

GazeController::GazeController(const HeadModel& model, const GazeControllerParams& params)
    : model_(model),
      params_(effective_params(params)),
      control_(params_.control),
      control_goal_(params.control),
      ik_(model, params_.ik),
      ego_(params_.egomotion),
      bank_(params_.estimator, checked_max_targets(model, params.goals), params_.goals.target_memory_s),
      checker_(model, params_.goals, params_.ik.limit_margin_rad),
      goals_(params_.goals, model.dof()) {
  const int n = model.dof();
  const GoalParams& g = params.goals;
  out_.qd_cmd_radps = VecJ::Zero(n);
  out_.ik = ik_.last();
  kin_.J.resize(2, n);
  J3_.setZero(3, n);
  q_last_ = VecJ::Zero(n);
  // HOME: the lowest posture cost with the camera looking straight ahead (along
  // x_B, at the camera's height in the centre posture) at home_distance_m.
  KinematicsData k;
  kinematics(model, model.centre(), k);
  const Eigen::Vector3d p_home = k.p_m + Eigen::Vector3d(g.home_distance_m, 0.0, 0.0);
  q_home_ = posture_on_target(model, p_home, model.centre(), model.centre()).q_rad;
  kinematics(model, q_home_, k);
  n_home_ = k.n;
}

const TargetEstimator& GazeController::estimator() const {
  const GazeGoal& goal = goals_.goal();
  return bank_.estimator_of(goal.mode == GoalMode::kTrackTarget ? goal.target_id : 0U);
}

EstimatorCounters GazeController::counters() const { return bank_.counters(); }

bool GazeController::target_known(uint32_t target_id, double now_s) const { return bank_.known(target_id, now_s); }

MeasurementVerdict GazeController::set_target_truth(uint32_t target_id, double t_s, const Eigen::Vector3d& p_m,
                                                    const Eigen::Vector3d& v_mps, const Eigen::Vector3d& a_mps2) {
  const GazeGoal& goal = goals_.goal();
  TargetSlot* s = bank_.claim(target_id, t_s, goal.mode == GoalMode::kTrackTarget ? goal.target_id : UINT32_MAX);
  if (s == nullptr) return MeasurementVerdict::kRejectedNoTargetSlot;
  if (!(p_m.allFinite() && v_mps.allFinite() && a_mps2.allFinite() && std::isfinite(t_s))) {
    return MeasurementVerdict::kRejectedNotFinite;
  }
  update_egomotion(t_s);
  bank_.set_truth(*s, t_s, p_m, v_mps, a_mps2, ego_.state() != EgomotionState::kOff ? &ego_.base_at(t_s) : nullptr);
  return MeasurementVerdict::kFused;
}

MeasurementVerdict GazeController::add_measurement(const Measurement& m, double now_s) {
  const GazeGoal& goal = goals_.goal();
  TargetSlot* s = bank_.claim(m.target_id, now_s, goal.mode == GoalMode::kTrackTarget ? goal.target_id : UINT32_MAX);
  if (s == nullptr) return MeasurementVerdict::kRejectedNoTargetSlot;
  update_egomotion(now_s);
  const bool in_world = ego_.state() != EgomotionState::kOff && std::isfinite(m.capture_time_s);
  return bank_.fuse(*s, m, now_s, in_world ? &ego_.base_at(m.capture_time_s) : nullptr);
}

void GazeController::event(GazeEventType type, double t_s, const GazeGoal& g, GoalRejectReason reason, const char* detail) {
  push_event(events_, type, t_s, g, out_.goal_error_rad, reason, detail);
}

GoalRejectReason GazeController::submit_goal(const GazeGoal& g, double now_s) {
  char detail[96] = {0};
  CheckedGoal c;
  // A world-frame point needs the base's pose now: only while compensating
  // (a fresh stream), never the pose held while it is stale.
  update_egomotion(now_s);
  BaseMotion base_now;
  const bool have_base = ego_.state() == EgomotionState::kCompensating;
  if (have_base) base_now = ego_.base_at(now_s);
  const GoalCheckContext ctx{kin_, goals_.have_joint_state(), q_last_, q_home_, out_.fixation_point_m,
                             bank_.known(g.target_id, now_s), have_base ? &base_now : nullptr};
  const GoalRejectReason r = checker_.check(g, ctx, c, detail, sizeof detail);
  if (r != GoalRejectReason::kBadIdentity && r != GoalRejectReason::kStaleSequence) checker_.remember(g, now_s);
  if (r != GoalRejectReason::kNone) {
    goals_.reject(g, r, detail, now_s, events_, out_.goal_error_rad);
    return r;
  }
  goals_.accept(g, c.point_m, c.angles_rad, c.route ? &checker_.route_posture() : nullptr, now_s, events_,
                out_.goal_error_rad);
  profile_.stop();
  return GoalRejectReason::kNone;
}

BaseMotionVerdict GazeController::add_base_motion(const BaseMotion& b, double now_s) { return ego_.offer(b, now_s); }

void GazeController::update_egomotion(double now_s) {
  const EgomotionChange change = ego_.update(now_s);
  if (change == EgomotionChange::kStarted || change == EgomotionChange::kResumed) {
    // The filters restart at the next observation: what they hold was seen
    // with the base's motion uncompensated (their velocity is the base's as
    // much as the target's, their position as old as their last fusion, and
    // the base's motion since then is unknown when the stream was out).
    // Measured against keeping them: docs/CORE.md "Egomotion compensation".
    bank_.reset_all();
    const char* text = change == EgomotionChange::kStarted ? "base motion received: compensating the base's motion"
                                                           : "base motion fresh again: compensating";
    event(GazeEventType::kEgomotionResumed, now_s, goals_.goal(), GoalRejectReason::kNone, text);
  } else if (change == EgomotionChange::kLost) {
    // The filters' velocities in W become the target's velocity seen from
    // the held frame: the base's motion at its newest sample, from now on
    // seen as target motion, is handed over once (v - v_b - omega x (p -
    // p_b)) instead of found again by the filter over the next frames
    // (EgomotionClosedLoop.StreamOutageFallsBackSafely: the peak at the
    // fallback 6.78 -> 4.03 deg under torso yaw). The base itself is never
    // extrapolated: the frames in flight were captured near its newest sample.
    for (TargetSlot& s : bank_.slots()) {
      if (!s.used || !s.estimator.initialised()) continue;
      const Eigen::Vector3d p = s.estimator.estimate_m();
      s.estimator.add_velocity(ego_.fallback_velocity_change_w(p));
    }
    char text[96];
    std::snprintf(text, sizeof text, "base motion stale (none accepted for %.0f ms): compensation off",
                  1e3 * ego_.age_s(now_s));
    event(GazeEventType::kEgomotionLost, now_s, goals_.goal(), GoalRejectReason::kNone, text);
  }
}

void GazeController::no_motion(GazeStatus s) {
  out_.status = s;
  out_.qd_cmd_radps.setZero(model_.dof());
  out_.saccade_active = false;
  ik_.reset();  // the next motion starts from rest: no stale velocity weights
}

double GazeController::joint_move(const VecJ& q_rad, const VecJ& q_target_rad) {
  const GoalParams& g = params_.goals;
  const uint32_t lock_mask = goals_.goal().lock_mask;
  double worst = 0.0;
  for (int i = 0; i < model_.dof(); ++i) {
    if ((lock_mask >> i) & 1U) {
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
  if (goals_.begin()) {
    ik_.reset();
    if (worst > g.home_joint_tolerance_rad) {
      char text[96];
      std::snprintf(text, sizeof text, "moving home: the farthest joint %.3f rad away", worst);
      event(GazeEventType::kMotionOnset, in.t_s, goals_.goal(), GoalRejectReason::kNone, text);
    }
  }
  // Done on the joints (HOME is a posture), not on the gaze angle alone.
  out_.goal_state = goals_.update_progress(in.t_s, worst <= g.home_joint_tolerance_rad ? 0.0 : 1e9, profile_.active(),
                                           events_, out_.goal_error_rad);
  return out_;
}

bool GazeController::aim_at_target(const CycleInput& in, TargetSlot* slot, Aim& a) {
  const GoalParams& gp = params_.goals;
  if (slot == nullptr || !slot->estimator.initialised()) {
    out_.goal_state = GoalState::kWaiting;
    out_.goal_error_rad = 0.0;
    out_.fixation_point_m = kin_.p_m + kin_.n * gp.default_depth_m;
    no_motion(slot != nullptr && slot->lost ? GazeStatus::kTargetLost : GazeStatus::kWaitingForTarget);
    return false;
  }
  if (out_.observation_age_s > params_.supervisor.coast_s) {
    // Lost: hold the gaze, and start a fresh track when the target returns so
    // that a stale velocity estimate cannot make the head jump.
    slot->estimator.reset();
    slot->lost = true;
    goals_.lose_target(in.t_s, events_, out_.goal_error_rad);
    out_.goal_state = GoalState::kWaiting;
    profile_.stop();
    no_motion(GazeStatus::kTargetLost);
    return false;
  }
  slot->estimator.predict_to(in.t_s);
  out_.estimate_m = slot->estimator.estimate_m();
  out_.prediction_m = slot->estimator.prediction_m();
  if (ego_.state() != EgomotionState::kOff) {
    // The filter tracks the target in W: into B, the base's motion fed forward.
    ego_.into_base(in.t_s, params_.estimator.period_s, params_.ik.stop_lag_s, in.loop_delay_s, out_.estimate_m,
                   out_.prediction_m);
  }
  a.dir = out_.estimate_m - kin_.p_m;
  a.th_goal = pointing_angles(a.dir);
  a.th_goal_next = pointing_angles(out_.prediction_m - kin_.p_m);
  a.depth_m = a.dir.norm();
  return true;
}

bool GazeController::aim_at_goal(const CycleInput& in, TargetSlot* slot, Aim& a) {
  // The goal's direction now and one period ahead, and its depth.
  const GazeGoal& goal = goals_.goal();
  a.tracking = goal.mode == GoalMode::kTrackTarget;
  a.depth_m = params_.goals.default_depth_m;
  if (a.tracking) {
    if (!aim_at_target(in, slot, a)) return false;
  } else if (goal.mode == GoalMode::kLookAtAngles) {
    a.th_goal = a.th_goal_next = goals_.aim_angles_rad();
    a.dir = direction_from_angles(goals_.aim_angles_rad());
  } else {
    a.point_m = a.point_next_m = goals_.aim_point_m();
    if (goal.mode == GoalMode::kLookAtPoint && goal.frame == GoalFrame::kWorld && ego_.state() != EgomotionState::kOff) {
      // A point of W: into B with the base now, and one period ahead moved
      // by its velocity relative to the moving base (the base's motion fed
      // forward, as for a tracked target). Stale stream: the base held.
      a.point_m = a.point_next_m = goal.point_m;
      ego_.into_base(in.t_s, params_.control.period_s, params_.ik.stop_lag_s, in.loop_delay_s, a.point_m, a.point_next_m);
    }
    a.dir = a.point_m - kin_.p_m;
    a.th_goal = pointing_angles(a.dir);
    a.th_goal_next = pointing_angles(a.point_next_m - kin_.p_m);
    a.depth_m = a.dir.norm();
  }
  a.error = angle_between(kin_.n, a.dir);
  out_.goal_error_rad = a.error;
  out_.fixation_point_m = kin_.p_m + kin_.n * a.depth_m;
  // Two-eye heads: the point the vergence row fixates (the estimate and its
  // prediction, the goal point, or the goal direction at its depth), the
  // vergence it needs now and one period ahead, and the vergence error.
  a.eyes = model_.two_eyes();
  if (a.eyes) {
    Eigen::Vector3d v_now = a.point_m, v_next = a.point_next_m;
    if (a.tracking) {
      v_now = out_.estimate_m;
      v_next = out_.prediction_m;
    } else if (goal.mode == GoalMode::kLookAtAngles) {
      v_now = v_next = kin_.p_m + a.dir.normalized() * a.depth_m;
    }
    a.gamma_rad = vergence_angle(model_, in.q_rad);
    a.gamma_goal_rad = vergence_demand(model_, kin_, v_now);
    a.gamma_goal_next_rad = vergence_demand(model_, kin_, v_next);
  }
  a.move_rad = a.eyes ? std::max(a.error, std::abs(wrap_angle(a.gamma_goal_rad - a.gamma_rad))) : a.error;
  return true;
}

bool GazeController::plan_movement(const CycleInput& in, const Aim& a) {
  const GazeGoal& goal = goals_.goal();
  const GoalParams& gp = params_.goals;
  // Onset of a goal, and the planned movements: a movement time asked for, or
  // a saccade when the error is large (for targets: when one is acquired).
  bool saccade_candidate = !a.tracking;
  if (goals_.begin() && !a.tracking && a.move_rad > gp.onset_error_rad) {
    char text[96];
    std::snprintf(text, sizeof text, "moving: %.2f deg to go%s", a.move_rad * kRadToDeg,
                  goals_.phase() == GoalPhase::kRouting ? ", through joint space first" : "");
    event(GazeEventType::kMotionOnset, in.t_s, goal, GoalRejectReason::kNone, text);
    if (goal.movement_time_s > 0.0) {
      profile_.start(ProfileKind::kMovementTime, in.t_s, goal.movement_time_s, kin_.theta_rad, a.gamma_rad);
    }
  }
  if (goals_.phase() == GoalPhase::kRouting) {
    // Joint space to the posture found at validation, then the gaze law.
    if (joint_move(in.q_rad, goals_.route_posture()) > gp.route_handover_rad) {
      ik_.reset();
      profile_.stop();  // a movement time applies to the gaze law's part
      out_.goal_state = goals_.update_progress(in.t_s, a.error, profile_.active(), events_, out_.goal_error_rad);
      return false;
    }
    goals_.route_done();
  }
  if (a.tracking && goals_.acquire(in.t_s, events_, out_.goal_error_rad)) {
    saccade_candidate = true;  // acquisition (or a switch to this target): a saccade may catch it
  }
  if (!profile_.active() && saccade_candidate && goals_.saccades_enabled() && goal.movement_time_s <= 0.0 &&
      a.move_rad > gp.saccade_threshold_rad && in.t_s >= profile_.saccade_end_s() + gp.saccade_inhibition_s) {
    double v = gp.saccade_peak_speed_radps;
    if (goal.max_speed_radps > 0.0) v = std::min(v, goal.max_speed_radps);
    const double duration_s = saccade_duration_s(a.move_rad, v, gp.saccade_peak_accel_radps2, params_.control.period_s);
    profile_.start(ProfileKind::kSaccade, in.t_s, duration_s, kin_.theta_rad, a.gamma_rad);
    char text[96];
    std::snprintf(text, sizeof text, "saccade of %.1f deg in %.2f s, peak %.0f deg/s", a.move_rad * kRadToDeg, duration_s,
                  v * kRadToDeg);
    event(GazeEventType::kSaccadeOnset, in.t_s, goal, GoalRejectReason::kNone, text);
  }
  if (profile_.finish(in.t_s, gp.saccade_settle_s) == ProfileKind::kSaccade) {
    char text[96];
    std::snprintf(text, sizeof text, "saccade ended (settled): %.2f deg off", a.error * kRadToDeg);
    event(GazeEventType::kSaccadeDone, in.t_s, goal, GoalRejectReason::kNone, text);
  }
  return true;
}

void GazeController::command(const CycleInput& in, const Aim& a) {
  const int n = model_.dof();
  const GazeGoal& goal = goals_.goal();
  const GoalParams& gp = params_.goals;
  if (profile_.active()) {
    const ProfileTiming timing{params_.ik.stop_lag_s, params_.control.period_s, gp.saccade_lead_s, gp.saccade_gain_per_s};
    profile_.pointing(in.t_s, timing, kin_.theta_rad, a.th_goal, a.th_goal_next, out_.control);
    if (a.eyes) profile_.vergence(in.t_s, timing, a.gamma_rad, a.gamma_goal_rad, a.gamma_goal_next_rad, out_.vergence);
  } else if (a.tracking) {
    out_.control = control_.step(kin_.theta_rad, kin_.p_m, out_.estimate_m, out_.prediction_m);
  } else {
    out_.control = control_goal_.step_angles(kin_.theta_rad, a.th_goal, a.th_goal_next);
  }
  if (goal.max_speed_radps > 0.0) {
    const double speed = out_.control.theta_dot_radps.norm();
    if (speed > goal.max_speed_radps) out_.control.theta_dot_radps *= goal.max_speed_radps / speed;
  }
  const bool saccade = profile_.saccade();
  ik_.set_priority_override(saccade && gp.saccade_priority.size() == n ? &gp.saccade_priority : nullptr);
  if (a.eyes) {
    // Third row: the vergence toward the point the main axis aims at, on the
    // movement's profile (above), else with the same law as the pointing rows.
    if (!profile_.active()) {
      const ControlLaw& law = a.tracking ? control_ : control_goal_;
      out_.vergence = law.step_row(a.gamma_rad, a.gamma_goal_rad, a.gamma_goal_next_rad);
    }
    fixation_jacobian(model_, kin_, J3_);
    const Eigen::Vector3d task_dot(out_.control.theta_dot_radps[0], out_.control.theta_dot_radps[1],
                                   out_.vergence.theta_dot_radps);
    out_.ik = ik_.step(in.q_rad, J3_, task_dot);
  } else {
    out_.ik = ik_.step(in.q_rad, kin_.J, out_.control.theta_dot_radps);
  }
  ik_.set_priority_override(nullptr);
  out_.qd_cmd_radps = out_.ik.qd_radps;
  out_.saccade_active = saccade;
}

const CycleOutput& GazeController::step(const CycleInput& in) {
  const int n = model_.dof();
  const GazeGoal& goal = goals_.goal();
  // The loop beyond the period: the servos' velocity lag and the network's measured delay.
  control_.set_loop_delay(params_.ik.stop_lag_s + (std::isfinite(in.loop_delay_s) ? in.loop_delay_s : 0.0));
  out_.goal_client_id = goal.client_id;
  out_.goal_seq = goal.goal_seq;
  out_.goal_mode = goal.mode;
  out_.tracked_target_id = goal.mode == GoalMode::kTrackTarget ? goal.target_id : 0U;
  TargetSlot* slot = goal.mode == GoalMode::kTrackTarget ? bank_.find(goal.target_id) : nullptr;
  out_.observation_age_s = in.t_s - (slot != nullptr ? slot->last_capture_s : -1e300);  // reported in every status
  update_egomotion(in.t_s);
  out_.egomotion = ego_.state();
  out_.base_motion_age_s = ego_.age_s(in.t_s);
  if (!in.joint_state_valid || in.q_rad.size() != n || !in.q_rad.allFinite()) {
    goals_.joint_state_lost(in.t_s, events_, out_.goal_error_rad);
    out_.goal_state = GoalState::kSuspended;
    profile_.stop();
    no_motion(GazeStatus::kNoJointState);
    return out_;
  }
  goals_.joint_state_valid(in.t_s, events_, out_.goal_error_rad);
  q_last_ = in.q_rad;
  kinematics(model_, in.q_rad, kin_);
  out_.control.theta_rad = kin_.theta_rad;
  ik_.set_lock_mask(goal.lock_mask);

  if (goal.mode == GoalMode::kRelax) {
    out_.goal_error_rad = 0.0;
    out_.fixation_point_m = kin_.p_m + kin_.n * params_.goals.default_depth_m;
    out_.goal_state = GoalState::kRelaxed;
    no_motion(GazeStatus::kRelaxed);
    return out_;
  }
  if (goal.mode == GoalMode::kHome) return step_home(in);
  Aim a;
  if (!aim_at_goal(in, slot, a) || !plan_movement(in, a)) return out_;
  command(in, a);
  // Reached when both eyes are (the vergence error stands for the second eye's).
  out_.goal_state = goals_.update_progress(in.t_s, a.move_rad, profile_.active(), events_, out_.goal_error_rad);
  if (a.tracking) {
    // Coasting: measurements are older than one camera period plus latency.
    out_.status =
        out_.observation_age_s > params_.supervisor.stale_after_s ? GazeStatus::kCoasting : GazeStatus::kTracking;
  } else {
    out_.status = GazeStatus::kFixating;
  }
  return out_;
}

}  // namespace gaze
