#include "gaze/closed_loop.hpp"

#include "gaze/posture.hpp"
#include "gaze/trajectory_suite.hpp"
#include "gaze/vergence.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <fstream>
#include <iomanip>
#include <memory>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace gaze {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

/// A trajectory of W seen from the moving base: p_B(t) = R(t)^T (p_W(t) - p_base(t)).
class SeenFromBase final : public Trajectory {
 public:
  SeenFromBase(const Trajectory& world, const BaseMotionSource& base) : world_(world), base_(base) {}
  Eigen::Vector3d position_m(double t_s) const override { return to_base(base_.at(t_s), world_.position_m(t_s)); }
  double duration_s() const override { return world_.duration_s(); }
  std::string name() const override { return world_.name(); }

 private:
  const Trajectory& world_;
  const BaseMotionSource& base_;
};

ErrorStats stats(std::vector<double> v) {
  ErrorStats s;
  if (v.empty()) return s;
  double sq = 0.0;
  for (double x : v) sq += x * x;
  s.rms = std::sqrt(sq / static_cast<double>(v.size()));
  std::sort(v.begin(), v.end());
  s.max = v.back();
  s.p95 = v[static_cast<size_t>(std::floor(0.95 * static_cast<double>(v.size() - 1)))];
  return s;
}


}  // namespace

const char* to_string(Sensing s) { return s == Sensing::kIdeal ? "ideal" : "camera"; }

const char* to_string(Variant v) {
  switch (v) {
    case Variant::kFeedback: return "feedback";
    case Variant::kFeedforward: return "feedforward";
    case Variant::kAdaptive: return "adaptive";
    case Variant::kWeighted: return "weighted";
    case Variant::kFull: return "full";
  }
  return "unknown";
}

Variant parse_variant(const std::string& s) {
  for (Variant v : {Variant::kFeedback, Variant::kFeedforward, Variant::kAdaptive, Variant::kWeighted, Variant::kFull}) {
    if (s == to_string(v)) return v;
  }
  throw std::invalid_argument("unknown variant '" + s + "', expected feedback|feedforward|adaptive|weighted|full");
}

void apply_variant(Variant v, GazeControllerParams& p) {
  const int rung = static_cast<int>(v);
  p.control.gain_mode = rung >= static_cast<int>(Variant::kAdaptive) ? GainMode::kAdaptive : GainMode::kConstant;
  p.control.ff_mode = rung == static_cast<int>(Variant::kFeedback)      ? FeedforwardMode::kOff
                      : rung == static_cast<int>(Variant::kFeedforward) ? FeedforwardMode::kUnit
                                                                        : FeedforwardMode::kAdaptive;
  p.ik.weighted = rung >= static_cast<int>(Variant::kWeighted);
  p.ik.self_motion = rung >= static_cast<int>(Variant::kFull);
  p.full.enabled = v == Variant::kFull && p.full.beyond_paper;
}

void apply_fixed_filter(double sigma_q, GazeControllerParams& p) {
  if (!(sigma_q >= 1e-3 && sigma_q <= 1e4)) {
    throw std::invalid_argument("fixed sigma_Q " + std::to_string(sigma_q) + " outside [0.001, 10000] m/s^2.5");
  }
  p.estimator.imm = false;
  p.estimator.adaptive = false;
  p.estimator.rest_b_sigma_q = 0.0;
  p.estimator.b_sigma_q = sigma_q;
  p.estimator.sigma_q_max = std::max(p.estimator.sigma_q_max, sigma_q);
  p.full.imm_smooth_sigma_q = {};  // effective_params would put the smooth models back
}

ClosedLoopSim::ClosedLoopSim(const HeadModel& model, const GazeControllerParams& controller, const SimHeadParams& head,
                             const SimCameraParams& camera, const Trajectory& trajectory, const SimParams& sim)
    : model_(model),
      controller_params_(controller),
      head_params_(head),
      camera_params_(camera),
      trajectory_(trajectory),
      sim_(sim) {}

SimSummary summarize_records(const HeadModel& model_, const std::vector<CycleRecord>& records_, double settle_s,
                             double T) {
  const int n = model_.dof();
  SimSummary s;
  s.cycles = static_cast<long>(records_.size());
  std::vector<double> pe, pan, tilt;
  for (const CycleRecord& r : records_) {
    if (r.t_s < settle_s) continue;  // acquisition of the start position is not tracking
    pe.push_back(r.pointing_error_rad * kDeg);
    pan.push_back(std::abs(r.dtheta_rad[0]) * kDeg);
    tilt.push_back(std::abs(r.dtheta_rad[1]) * kDeg);
  }
  s.pointing_error_deg = stats(pe);
  // Only records that carry both eyes (a recording of a two-eye head without
  // them must not read as perfect vergence).
  if (model_.two_eyes() && std::any_of(records_.begin(), records_.end(), [](const CycleRecord& r) { return r.eyes_recorded; })) {
    std::vector<double> le, re, ve;
    for (const CycleRecord& r : records_) {
      if (r.t_s < settle_s || !r.eyes_recorded) continue;
      le.push_back(r.left_eye_error_rad * kDeg);
      re.push_back(r.right_eye_error_rad * kDeg);
      ve.push_back(r.vergence_error_rad * kDeg);
    }
    s.two_eyes = true;
    s.left_eye_error_deg = stats(std::move(le));
    s.right_eye_error_deg = stats(std::move(re));
    s.vergence_error_deg = stats(std::move(ve));
  }
  s.task_error_pan_deg = stats(pan);
  s.task_error_tilt_deg = stats(tilt);
  s.joint_min_rad.assign(static_cast<size_t>(n), 1e300);
  s.joint_max_rad.assign(static_cast<size_t>(n), -1e300);
  for (const CycleRecord& r : records_) {
    for (int i = 0; i < n; ++i) {
      s.joint_min_rad[static_cast<size_t>(i)] = std::min(s.joint_min_rad[static_cast<size_t>(i)], r.q_rad[i]);
      s.joint_max_rad[static_cast<size_t>(i)] = std::max(s.joint_max_rad[static_cast<size_t>(i)], r.q_rad[i]);
    }
  }
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    s.joint_range_used.push_back((s.joint_max_rad[k] - s.joint_min_rad[k]) / model_.joint(i).range_rad());
  }
  long vel_violations = 0;
  for (const CycleRecord& r : records_) {
    bool over = false;
    for (int i = 0; i < n && i < static_cast<int>(r.qd_cmd_radps.size()); ++i) {
      const double lim = model_.joint(i).qd_max_radps * (1.0 + 1e-9);
      over = over || std::abs(r.qd_cmd_radps[i]) > lim || std::abs(r.qd_radps[i]) > lim;
    }
    vel_violations += over ? 1 : 0;
  }
  s.velocity_limit_violations = vel_violations;
  // Chatter: a joint's measured velocity changing by more than 0.1 rad/s in
  // one cycle and back by more than 0.1 rad/s in the next.
  long chatter = 0;
  for (size_t k = 2; k < records_.size(); ++k) {
    for (int i = 0; i < n && i < static_cast<int>(records_[k].qd_radps.size()); ++i) {
      const double d1 = records_[k - 1].qd_radps[i] - records_[k - 2].qd_radps[i];
      const double d2 = records_[k].qd_radps[i] - records_[k - 1].qd_radps[i];
      chatter += d1 * d2 < 0.0 && std::abs(d1) > 0.1 && std::abs(d2) > 0.1 ? 1 : 0;
    }
  }
  s.joint_velocity_chatter = chatter;
  s.posture_cost_final = records_.empty() ? 0.0 : records_.back().h0;

  // When the target comes to rest for good, and the reversals of its motion.
  // The target's own motion: in W when the base moves (CycleRecord::target_world_m).
  auto own = [](const CycleRecord& r) -> const Eigen::Vector3d& {
    return r.target_world_m.allFinite() ? r.target_world_m : r.target_true_m;
  };
  std::vector<double> speed(records_.size(), 0.0);
  for (size_t k = 1; k < records_.size(); ++k) {
    speed[k] = (own(records_[k]) - own(records_[k - 1])).norm() / T;
  }
  double t_stop = -1.0;
  for (size_t k = records_.size(); k-- > 1;) {
    if (speed[k] > 1e-3) {
      t_stop = records_[k].t_s;
      break;
    }
  }
  s.target_stopped = t_stop >= 0.0;
  if (t_stop >= 0.0) {
    // H0 at the stop and 2 s later, each the mean over 5 cycles (0.15 s at
    // T = 30 ms): one cycle's H0 jitters with the eyes' corrections.
    double h_stop = 0.0, h_2s = 0.0;
    long n_stop = 0, n_2s = 0;
    std::vector<double> err_after;
    const double window_s = 5.0 * T - 1e-9;
    const CycleRecord* at_stop = nullptr;
    for (const CycleRecord& r : records_) {
      if (r.t_s <= t_stop) at_stop = &r;
      if (r.t_s <= t_stop && r.t_s > t_stop - window_s) {
        h_stop += r.h0;
        ++n_stop;
      }
      if (r.t_s <= t_stop + 2.0 && r.t_s > t_stop + 2.0 - window_s) {
        h_2s += r.h0;
        ++n_2s;
      }
      if (r.t_s >= t_stop + 0.5) err_after.push_back(r.pointing_error_rad * kDeg);
    }
    s.posture_cost_at_stop = n_stop > 0 ? h_stop / static_cast<double>(n_stop) : 0.0;
    s.posture_cost_stop_plus_2s = n_2s > 0 ? h_2s / static_cast<double>(n_2s) : s.posture_cost_final;
    // No cycle from 0.5 s after the stop (a run that ends at the stop): no
    // figure (NaN: null in the JSON, n/a in the text), never a perfect 0.
    const bool any_after = !err_after.empty();
    const ErrorStats after = stats(std::move(err_after));
    const double none = std::numeric_limits<double>::quiet_NaN();
    s.pointing_error_after_stop_max_deg = any_after ? after.max : none;
    s.pointing_error_after_stop_p95_deg = any_after ? after.p95 : none;
    s.pointing_error_after_stop_rms_deg = any_after ? after.rms : none;
    // The floor: the lowest H0 with the gaze on the resting target.
    if (at_stop != nullptr) {
      const PostureSolution best = comfortable_posture_on_target(model_, records_.back().target_true_m, at_stop->q_rad);
      if (best.converged) {
        s.posture_cost_floor = best.cost;
        const double removable = s.posture_cost_at_stop - best.cost;
        s.self_motion_progress_2s = removable > 1e-9 ? (s.posture_cost_at_stop - s.posture_cost_stop_plus_2s) / removable : 1.0;
      }
    }
  }
  // A reversal: the target starts moving (faster than 0.2 m/s) in a direction
  // opposite (more than 120 degrees) to the one it had when it last moved,
  // less than 1.5 s before: the motion direction changes of Fig. 11. The
  // peak pointing error from the slow-down to 0.6 s after the new onset is taken.
  Eigen::Vector3d last_dir = Eigen::Vector3d::Zero();
  size_t last_moving = 0;
  double sum_peaks = 0.0;
  for (size_t k = 1; k < records_.size(); ++k) {
    if (speed[k] < 0.2) continue;
    const Eigen::Vector3d dir = (own(records_[k]) - own(records_[k - 1])).normalized();
    const bool reversed = last_dir.squaredNorm() > 0.0 && k > last_moving + 1 && dir.dot(last_dir) < -0.5 &&
                          records_[k].t_s - records_[last_moving].t_s < 1.5;
    if (reversed) {
      double peak = 0.0;
      const double t_from = records_[last_moving].t_s - 0.3, t_to = records_[k].t_s + 0.6;
      for (const CycleRecord& r : records_) {
        if (r.t_s >= t_from && r.t_s <= t_to) peak = std::max(peak, r.pointing_error_rad * kDeg);
      }
      sum_peaks += peak;
      ++s.reversals;
    }
    last_dir = dir;
    last_moving = k;
  }
  s.reversal_error_deg = s.reversals > 0 ? sum_peaks / s.reversals : 0.0;
  return s;
}

SimSummary ClosedLoopSim::run(const std::string& variant_name) {
  GazeController controller(model_, controller_params_);
  SimHead head(model_, head_params_);
  const DelayedTrajectory target_w(trajectory_, sim_.settle_s);
  // With a moving base the trajectories are in W; everything below (camera,
  // truth, errors) sees them from B.
  std::unique_ptr<SeenFromBase> target_b;
  if (base_ != nullptr) target_b = std::make_unique<SeenFromBase>(target_w, *base_);
  const Trajectory& target = base_ != nullptr ? static_cast<const Trajectory&>(*target_b) : target_w;
  SimCamera camera(target, camera_params_);
  std::vector<std::unique_ptr<DelayedTrajectory>> extra_w;
  std::vector<std::unique_ptr<SeenFromBase>> extra_b;
  std::vector<const Trajectory*> extra;
  std::vector<std::unique_ptr<SimCamera>> extra_cams;
  for (size_t i = 0; i < extra_targets_.size(); ++i) {
    extra_w.push_back(std::make_unique<DelayedTrajectory>(*extra_targets_[i], sim_.settle_s));
    extra.push_back(extra_w.back().get());
    if (base_ != nullptr) {
      extra_b.push_back(std::make_unique<SeenFromBase>(*extra_w.back(), *base_));
      extra.back() = extra_b.back().get();
    }
    SimCameraParams p = camera_params_;
    p.seed = camera_params_.seed + (i + 1);  // target id: as vision_gateway --extra-target
    extra_cams.push_back(std::make_unique<SimCamera>(*extra.back(), p));
  }
  std::unique_ptr<SimImu> imu;
  if (base_ != nullptr) imu = std::make_unique<SimImu>(*base_, imu_);
  long cycles_after_settle = 0, cycles_compensating = 0;
  const double dt = head_params_.servo_period_s;
  const double T = controller_params_.control.period_s;
  const double duration = sim_.duration_s > 0.0 ? sim_.duration_s : target.duration_s();
  const long control_ticks = std::max(1L, std::lround(T / dt));
  const long start_tick = std::lround(sim_.start_s / dt);
  const long n_ticks = std::lround(duration / dt);

  records_.clear();
  records_.reserve(static_cast<size_t>(n_ticks / control_ticks + 2));
  KinematicsData kin;
  CycleInput in;
  std::vector<GazeEvent> events;
  std::vector<GoalResult> results(goals_.size());
  std::vector<double> goal_errors;  // independent error of the goal in force, per cycle since it started
  std::vector<Eigen::Vector3d> goal_dir, goal_dir_target;  // camera axis and the goal's direction, per cycle (static goals)
  size_t next_goal = 0;
  long active = -1;  // index of the scripted goal in force
  VecJ qd_prev = VecJ::Zero(model_.dof());
  // The error of the goal in force, judged on the simulated head's state
  // (kin, this cycle) and the true geometry where the goal has an
  // independent truth (point, absolute angles, a target's true position);
  // the controller's own error otherwise (pixel, hold, home).
  auto goal_error = [&](const GazeGoal& g, double t, const CycleOutput& out) {
    switch (g.mode) {
      case GoalMode::kLookAtPoint: return angle_between(kin.n, g.point_m - kin.p_m);
      case GoalMode::kLookAtAngles:
        return g.relative ? out.goal_error_rad : angle_between(kin.n, direction_from_angles(g.angles_rad));
      case GoalMode::kTrackTarget: {
        const Trajectory* tr = g.target_id == 0 ? static_cast<const Trajectory*>(&target)
                               : g.target_id <= extra.size() ? extra[g.target_id - 1] : nullptr;
        return tr == nullptr ? out.goal_error_rad : angle_between(kin.n, tr->position_m(t) - kin.p_m);
      }
      default: return out.goal_error_rad;
    }
  };
  auto close_goal = [&](long k) {
    if (k < 0) return;
    GoalResult& r = results[static_cast<size_t>(k)];
    if (goal_errors.empty()) return;
    r.final_error_deg = goal_errors.back() * kDeg;
    // Time until the error stayed below 1 deg.
    long last_above = -1;
    for (size_t i = 0; i < goal_errors.size(); ++i) {
      if (goal_errors[i] * kDeg >= 1.0) last_above = static_cast<long>(i);
    }
    if (last_above + 1 < static_cast<long>(goal_errors.size())) r.time_within_1deg_s = static_cast<double>(last_above + 1) * T;
    // Overshoot: how far the gaze went past the goal along the movement,
    // on the sphere of directions (no pan wrap-around): the angle from the
    // start direction beyond the goal's (static goals with an independent
    // truth: point, absolute angles).
    if (goal_dir.size() > 1) {
      const Eigen::Vector3d start = goal_dir.front();
      for (size_t i = 0; i < goal_dir.size(); ++i) {
        const double past = angle_between(start, goal_dir[i]) - angle_between(start, goal_dir_target[i]);
        // Only near the goal (within 5 deg): a detour far from it is not an overshoot.
        if (angle_between(goal_dir[i], goal_dir_target[i]) < 5.0 / kDeg) r.overshoot_deg = std::max(r.overshoot_deg, past * kDeg);
      }
    }
    goal_errors.clear();
    goal_dir.clear();
    goal_dir_target.clear();
  };
  // Commands on their way to the servos (SimParams::command_delay_s).
  struct Pending {
    double due_s;
    VecJ qd_radps;
  };
  // Sized here for the commands a delay can hold (one per period, + 2): the
  // control period may be as short as 1 ms, so no fixed ring is large enough.
  std::vector<Pending> pending(static_cast<size_t>(std::ceil(sim_.command_delay_s / T)) + 2,
                               Pending{0.0, VecJ::Zero(model_.dof())});
  size_t pending_head = 0, pending_tail = 0;
  for (long tick = 0; tick <= n_ticks; ++tick) {
    const double t = static_cast<double>(tick) * dt;
    while (pending_head < pending_tail && pending[pending_head % pending.size()].due_s <= t + 1e-9) {
      head.command(pending[pending_head % pending.size()].qd_radps);
      ++pending_head;
    }
    camera.capture_until(t);
    for (auto& c : extra_cams) c->capture_until(t);
    if (imu) {
      imu->capture_until(t);
      BaseMotion bm;
      while (imu->deliver(t, bm)) {
        if (controller_params_.egomotion.compensation) controller.add_base_motion(bm, t);
      }
    }
    if (tick >= start_tick && (tick - start_tick) % control_ticks == 0) {
      Measurement m;
      if (sim_.sensing == Sensing::kIdeal) {
        const TargetMotion tm = target_motion(target, t);
        controller.set_target_truth(0, t, tm.p_m, tm.v_mps, tm.a_mps2);
        for (size_t i = 0; i < extra.size(); ++i) {
          const TargetMotion te = target_motion(*extra[i], t);
          controller.set_target_truth(static_cast<uint32_t>(i + 1), t, te.p_m, te.v_mps, te.a_mps2);
        }
      }
      while (camera.deliver(t, m)) {
        if (sim_.sensing == Sensing::kCamera) controller.add_measurement(m, t);
      }
      for (size_t i = 0; i < extra_cams.size(); ++i) {
        while (extra_cams[i]->deliver(t, m)) {
          m.target_id = static_cast<uint32_t>(i + 1);
          if (sim_.sensing == Sensing::kCamera) controller.add_measurement(m, t);
        }
      }
      while (next_goal < goals_.size() && goals_[next_goal].t_s <= t + 1e-9) {
        GoalResult& r = results[next_goal];
        const GazeGoal& g = goals_[next_goal].goal;
        r.t_sent_s = t;
        r.client_id = g.client_id;
        r.goal_seq = g.goal_seq;
        r.mode = g.mode;
        r.reason = controller.submit_goal(g, t);
        r.accepted = r.reason == GoalRejectReason::kNone;
        if (r.accepted) {
          close_goal(active);
          active = static_cast<long>(next_goal);
        }
        ++next_goal;
      }
      in.t_s = t;
      in.q_rad = head.q_rad();
      in.loop_delay_s = sim_.command_delay_s;
      const CycleOutput& out = controller.step(in);
      if (t >= sim_.settle_s) {
        ++cycles_after_settle;
        cycles_compensating += out.egomotion == EgomotionState::kCompensating ? 1 : 0;
      }
      if (sim_.command_delay_s > 0.0) {
        pending[pending_tail % pending.size()] = {t + sim_.command_delay_s, out.qd_cmd_radps};
        ++pending_tail;
      } else {
        head.command(out.qd_cmd_radps);
      }
      forward_kinematics(model_, head.q_rad(), kin);  // the head at t: every judgement below uses it
      GazeEvent e;
      while (controller.events().pop(e)) {
        events.push_back(e);
        for (size_t k = 0; k < goals_.size(); ++k) {
          GoalResult& r = results[k];
          if (r.client_id != e.client_id || r.goal_seq != e.goal_seq || e.client_id == 0) continue;
          if (e.type == GazeEventType::kMotionDone && !r.reached) {
            r.reached = true;
            r.time_to_reach_s = e.t_s - r.t_sent_s;
          }
          if (e.type == GazeEventType::kGoalPreempted) r.preempted = true;
          if (e.type == GazeEventType::kSaccadeOnset) ++r.saccades;
        }
      }
      if (active >= 0) {
        GoalResult& r = results[static_cast<size_t>(active)];
        const GazeGoal& ag = goals_[static_cast<size_t>(active)].goal;
        goal_errors.push_back(goal_error(ag, t, out));
        if (ag.mode == GoalMode::kLookAtPoint || (ag.mode == GoalMode::kLookAtAngles && !ag.relative)) {
          goal_dir.push_back(kin.n);
          goal_dir_target.push_back(ag.mode == GoalMode::kLookAtPoint ? Eigen::Vector3d((ag.point_m - kin.p_m).normalized())
                                                                      : direction_from_angles(ag.angles_rad));
        }
        for (int i = 0; i < model_.dof(); ++i) {
          r.peak_joint_speed_radps = std::max(r.peak_joint_speed_radps, std::abs(head.qd_radps()[i]));
          r.peak_joint_accel_radps2 = std::max(r.peak_joint_accel_radps2, std::abs(head.qd_radps()[i] - qd_prev[i]) / T);
        }
      }
      qd_prev = head.qd_radps();

      CycleRecord r;
      r.t_s = t;
      r.traj_t_s = std::max(0.0, t - sim_.settle_s);
      r.status = out.status;
      r.target_true_m = target.position_m(t);
      if (base_ != nullptr) r.target_world_m = target_w.position_m(t);
      r.target_est_m = out.estimate_m;
      r.target_pred_m = out.prediction_m;
      r.theta_rad = out.control.theta_rad;
      r.theta_f_rad = out.control.theta_f_rad;
      r.dtheta_rad = out.control.dtheta_rad;
      r.kp = out.control.kp;
      r.kff = out.control.kff;
      r.q_rad = head.q_rad();
      r.qd_radps = head.qd_radps();
      r.qd_cmd_radps = out.qd_cmd_radps;
      r.w = out.ik.w;
      r.k0 = out.ik.k0;
      r.h0 = posture_cost(model_, head.q_rad());
      r.pointing_error_rad = angle_between(kin.n, r.target_true_m - kin.p_m);
      if (model_.two_eyes()) {
        const EyeErrors ee = eye_errors(model_, kin, head.q_rad(), r.target_true_m);
        r.left_eye_error_rad = ee.main_rad;
        r.right_eye_error_rad = ee.second_rad;
        r.vergence_error_rad = std::abs(ee.vergence_rad);
        r.eyes_recorded = true;
      }
      records_.push_back(r);
    }
    head.step();
  }
  close_goal(active);

  SimSummary s = summarize_records(model_, records_, sim_.settle_s, controller_params_.control.period_s);
  s.variant = variant_name;
  s.trajectory = trajectory_.name();
  s.sensing = to_string(sim_.sensing);
  s.duration_s = duration;
  s.joint_limit_violations = head.limit_hits();
  s.observations_fused = controller.counters().fused;
  s.observations_rejected = controller.counters().rejected();
  s.goals = std::move(results);
  s.events = std::move(events);
  if (base_ != nullptr) {
    s.base_moving = true;
    s.base_motion = base_->name();
    s.egomotion_compensation = controller_params_.egomotion.compensation;
    s.imu = imu_;
    s.base_samples_accepted = controller.base_motion_counters().accepted();
    s.base_samples_rejected = controller.base_motion_counters().rejected();
    s.egomotion_fallbacks = controller.egomotion_fallbacks();
    s.compensating_fraction =
        cycles_after_settle > 0 ? static_cast<double>(cycles_compensating) / static_cast<double>(cycles_after_settle) : 0.0;
  }
  return s;
}

void ClosedLoopSim::write_csv(const std::string& path) const {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
  const int n = model_.dof();
  out << "t_s,status,target_x_m,target_y_m,target_z_m,est_x_m,est_y_m,est_z_m,theta_pan_rad,theta_tilt_rad,"
         "theta_f_pan_rad,theta_f_tilt_rad,dtheta_pan_rad,dtheta_tilt_rad,kp_pan,kp_tilt,kff_pan,kff_tilt,k0,h0,"
         "pointing_error_deg";
  if (model_.two_eyes()) out << ",left_eye_error_deg,right_eye_error_deg,vergence_error_deg";
  for (const char* name : {"q", "qd", "qd_cmd", "w"}) {
    for (int i = 0; i < n; ++i) out << ',' << name << i + 1;
  }
  out << '\n' << std::setprecision(9);
  for (const CycleRecord& r : records_) {
    out << r.t_s << ',' << to_string(r.status);
    for (const auto* v : {&r.target_true_m, &r.target_est_m}) out << ',' << (*v)[0] << ',' << (*v)[1] << ',' << (*v)[2];
    for (const auto* v : {&r.theta_rad, &r.theta_f_rad, &r.dtheta_rad, &r.kp, &r.kff}) out << ',' << (*v)[0] << ',' << (*v)[1];
    out << ',' << r.k0 << ',' << r.h0 << ',' << r.pointing_error_rad * kDeg;
    if (model_.two_eyes()) {
      out << ',' << r.left_eye_error_rad * kDeg << ',' << r.right_eye_error_rad * kDeg << ',' << r.vergence_error_rad * kDeg;
    }
    for (const VecJ* v : {&r.q_rad, &r.qd_radps, &r.qd_cmd_radps, &r.w}) {
      for (int i = 0; i < n; ++i) out << ',' << (*v)[i];
    }
    out << '\n';
  }
}

std::string summary_to_json(const SimSummary& s) {
  auto st = [](const ErrorStats& e) { return nlohmann::json{{"rms", e.rms}, {"p95", e.p95}, {"max", e.max}}; };
  nlohmann::json j;
  j["variant"] = s.variant;
  j["trajectory"] = s.trajectory;
  j["sensing"] = s.sensing;
  j["cycles"] = s.cycles;
  j["duration_s"] = s.duration_s;
  j["pointing_error_deg"] = st(s.pointing_error_deg);
  if (s.two_eyes) {
    j["left_eye_error_deg"] = st(s.left_eye_error_deg);
    j["right_eye_error_deg"] = st(s.right_eye_error_deg);
    j["vergence_error_deg"] = st(s.vergence_error_deg);
  }
  j["task_error_deg"] = {{"pan", {{"rms", s.task_error_pan_deg.rms}, {"max", s.task_error_pan_deg.max}}},
                         {"tilt", {{"rms", s.task_error_tilt_deg.rms}, {"max", s.task_error_tilt_deg.max}}}};
  j["joint_range_used"] = s.joint_range_used;
  j["joint_limit_violations"] = s.joint_limit_violations;
  j["velocity_limit_violations"] = s.velocity_limit_violations;
  j["joint_velocity_chatter"] = s.joint_velocity_chatter;
  // A figure the run does not have (no stop, no reversal) is null, never 0.
  auto stop_figure = [&](double v) { return s.target_stopped && std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  j["posture_cost_final"] = s.posture_cost_final;
  j["target_stopped"] = s.target_stopped;
  j["posture_cost_at_stop"] = stop_figure(s.posture_cost_at_stop);
  j["posture_cost_stop_plus_2s"] = stop_figure(s.posture_cost_stop_plus_2s);
  j["posture_cost_floor"] = stop_figure(s.posture_cost_floor);
  j["self_motion_progress_2s"] = stop_figure(s.self_motion_progress_2s);
  j["pointing_error_after_stop_deg"] = {{"rms", stop_figure(s.pointing_error_after_stop_rms_deg)},
                                        {"p95", stop_figure(s.pointing_error_after_stop_p95_deg)},
                                        {"max", stop_figure(s.pointing_error_after_stop_max_deg)}};
  j["reversal_error_deg"] = s.reversals > 0 ? nlohmann::json(s.reversal_error_deg) : nlohmann::json(nullptr);
  j["reversals"] = s.reversals;
  j["observations"] = {{"fused", s.observations_fused}, {"rejected", s.observations_rejected}};
  if (s.base_moving) {
    j["base_motion"] = {{"motion", s.base_motion},
                        {"compensation", s.egomotion_compensation},
                        {"imu", {{"period_s", s.imu.period_s}, {"delay_s", s.imu.delay_s},
                                 {"gyro_noise_radps", s.imu.gyro_noise_radps},
                                 {"orientation_noise_rad", s.imu.orientation_noise_rad},
                                 {"velocity_noise_mps", s.imu.velocity_noise_mps},
                                 {"position_noise_m", s.imu.position_noise_m}}},
                        {"samples", {{"accepted", s.base_samples_accepted}, {"rejected", s.base_samples_rejected}}},
                        {"fallbacks", s.egomotion_fallbacks},
                        {"compensating_fraction", s.compensating_fraction}};
  }
  if (!s.goals.empty()) {
    nlohmann::json goals = nlohmann::json::array();
    for (const GoalResult& g : s.goals) {
      goals.push_back({{"t_sent_s", g.t_sent_s}, {"goal_seq", g.goal_seq}, {"mode", to_string(g.mode)},
                       {"accepted", g.accepted}, {"reason", to_string(g.reason)}, {"reached", g.reached},
                       {"time_to_reach_s", g.reached ? nlohmann::json(g.time_to_reach_s) : nlohmann::json(nullptr)},
                       {"time_within_1deg_s", g.time_within_1deg_s >= 0.0 ? nlohmann::json(g.time_within_1deg_s) : nlohmann::json(nullptr)},
                       {"overshoot_deg", g.overshoot_deg}, {"final_error_deg", g.final_error_deg},
                       {"preempted", g.preempted}, {"saccades", g.saccades},
                       {"peak_joint_speed_radps", g.peak_joint_speed_radps},
                       {"peak_joint_accel_radps2", g.peak_joint_accel_radps2}});
    }
    j["goals"] = goals;
    nlohmann::json ev = nlohmann::json::array();
    for (const GazeEvent& e : s.events) {
      ev.push_back({{"t_s", e.t_s}, {"type", to_string(e.type)}, {"goal_seq", e.goal_seq}, {"text", e.text.data()},
                    {"error_deg", e.error_rad * kDeg}});
    }
    j["events"] = ev;
  }
  return j.dump(2);
}

std::string summary_to_text(const SimSummary& s) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(2);
  o << "variant " << s.variant << " on trajectory " << s.trajectory
    << (s.sensing == "camera" ? std::string() : " (sensing " + s.sensing + ")") << ": " << s.cycles << " cycles, " << s.duration_s
    << " s\n";
  o << "  pointing error (true target) [deg]: rms " << s.pointing_error_deg.rms << ", p95 " << s.pointing_error_deg.p95
    << ", max " << s.pointing_error_deg.max << (s.two_eyes ? " (main axis: the left eye)" : "") << "\n";
  if (s.two_eyes) {
    auto line = [&](const char* what, const ErrorStats& e) {
      o << "  " << what << " [deg]: rms " << e.rms << ", p95 " << e.p95 << ", max " << e.max << "\n";
    };
    line("left eye error (true target)", s.left_eye_error_deg);
    line("right eye error (true target)", s.right_eye_error_deg);
    line("vergence error (against the true target's)", s.vergence_error_deg);
  }
  o << "  task error pan/tilt (estimate) [deg]: rms " << s.task_error_pan_deg.rms << " / " << s.task_error_tilt_deg.rms
    << ", max " << s.task_error_pan_deg.max << " / " << s.task_error_tilt_deg.max << "\n";
  o << "  mean peak error at " << s.reversals << " direction reversals [deg]: ";
  if (s.reversals > 0) o << s.reversal_error_deg << "\n";
  else o << "n/a\n";
  o << "  joint velocity chatter (a change > 0.1 rad/s and back in the next cycle): " << s.joint_velocity_chatter
    << " times\n";
  if (s.target_stopped && !std::isfinite(s.pointing_error_after_stop_rms_deg)) {
    o << "  pointing error at rest, from 0.5 s after the stop [deg]: n/a (the run ended within 0.5 s of the stop)\n";
  } else if (s.target_stopped) {
    o << "  pointing error at rest, from 0.5 s after the stop [deg]: rms " << s.pointing_error_after_stop_rms_deg
      << ", p95 " << s.pointing_error_after_stop_p95_deg << ", max " << s.pointing_error_after_stop_max_deg << "\n";
  } else {
    o << "  pointing error at rest after the stop [deg]: n/a (no stop: the target never moved and came to rest)\n";
  }
  o << "  joint range used [%]:";
  for (double r : s.joint_range_used) o << ' ' << std::setprecision(0) << 100.0 * r;
  if (s.target_stopped) {
    o << std::setprecision(4) << "\n  posture cost H0: at stop " << s.posture_cost_at_stop << ", 2 s later "
      << s.posture_cost_stop_plus_2s << ", final " << s.posture_cost_final << "; floor with the gaze on the target "
      << s.posture_cost_floor << " (" << std::setprecision(0) << 100.0 * s.self_motion_progress_2s
      << " % of the way there in 2 s)\n";
  } else {
    o << std::setprecision(4) << "\n  posture cost H0: final " << s.posture_cost_final
      << "; at stop, 2 s later, floor: n/a (no stop: the target never moved and came to rest)\n";
  }
  if (s.base_moving) {
    o << "  base motion " << s.base_motion << ", egomotion compensation " << (s.egomotion_compensation ? "on" : "off")
      << " (IMU every " << std::setprecision(1) << 1e3 * s.imu.period_s << " ms, delay " << 1e3 * s.imu.delay_s
      << " ms, gyro noise " << std::setprecision(4) << s.imu.gyro_noise_radps << " rad/s); samples accepted "
      << s.base_samples_accepted << ", rejected " << s.base_samples_rejected << ", fallbacks " << s.egomotion_fallbacks
      << ", compensating " << std::setprecision(0) << 100.0 * s.compensating_fraction << " % of the cycles\n"
      << std::setprecision(2);
  }
  o << "  limit violations: position " << s.joint_limit_violations << ", velocity " << s.velocity_limit_violations
    << "; observations fused " << s.observations_fused << ", rejected " << s.observations_rejected << "\n";
  for (const GoalResult& g : s.goals) {
    o << std::setprecision(2) << "  goal " << g.goal_seq << " " << to_string(g.mode) << " at " << g.t_sent_s << " s: ";
    if (!g.accepted) {
      o << "rejected (" << to_string(g.reason) << ")\n";
      continue;
    }
    o << (g.reached ? "reached in " + std::to_string(g.time_to_reach_s).substr(0, 5) + " s" : std::string("not reached"))
      << ", within 1 deg after " << (g.time_within_1deg_s >= 0.0 ? std::to_string(g.time_within_1deg_s).substr(0, 5) + " s" : std::string("never"))
      << ", final error " << g.final_error_deg << " deg, overshoot " << g.overshoot_deg << " deg, saccades " << g.saccades
      << (g.preempted ? ", preempted" : "") << "\n";
  }
  return o.str();
}

}  // namespace gaze
