#include "gaze/closed_loop.hpp"

#include "gaze/posture.hpp"
#include "gaze/trajectory_suite.hpp"
#include "gaze/vergence.hpp"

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

/// The extra targets (ids 1, 2, ...) of a run: each after the lead-in,
/// seen from the moving base when there is one, with its own camera (the
/// main camera's parameters, seed + id).
struct ExtraTargets {
  ExtraTargets(const std::vector<const Trajectory*>& targets, double settle_s, const BaseMotionSource* base,
               const SimCameraParams& camera) {
    for (size_t i = 0; i < targets.size(); ++i) {
      world.push_back(std::make_unique<DelayedTrajectory>(*targets[i], settle_s));
      seen.push_back(world.back().get());
      if (base != nullptr) {
        from_base.push_back(std::make_unique<SeenFromBase>(*world.back(), *base));
        seen.back() = from_base.back().get();
      }
      SimCameraParams p = camera;
      p.seed = camera.seed + (i + 1);  // target id: as vision_gateway --extra-target
      cameras.push_back(std::make_unique<SimCamera>(*seen.back(), p));
    }
  }
  std::vector<std::unique_ptr<DelayedTrajectory>> world;
  std::vector<std::unique_ptr<SeenFromBase>> from_base;
  std::vector<const Trajectory*> seen;  ///< what the head sees (B)
  std::vector<std::unique_ptr<SimCamera>> cameras;
};

/// A world-frame point goal as a head-base one, where the true base has the
/// point at t (goals of other frames, or without a base, as they are).
GazeGoal in_base(const GazeGoal& g, const BaseMotionSource* base, double t) {
  GazeGoal b = g;
  if (g.mode == GoalMode::kLookAtPoint && g.frame == GoalFrame::kWorld && base != nullptr) {
    b.point_m = to_base(base->at(t), g.point_m);
    b.frame = GoalFrame::kHeadBase;
  }
  return b;
}

/// Submits a scripted goal at t; its result so far into r. Returns whether it was accepted.
bool submit_goal(const GazeGoal& g, double t, GazeController& controller, GoalResult& r) {
  r.t_sent_s = t;
  r.client_id = g.client_id;
  r.goal_seq = g.goal_seq;
  r.mode = g.mode;
  r.reason = controller.submit_goal(g, t);
  r.accepted = r.reason == GoalRejectReason::kNone;
  return r.accepted;
}

/// The largest joint speed and acceleration of a goal so far (qd_prev: the
/// velocities one control period_s earlier).
void note_joint_peaks(GoalResult& r, const VecJ& qd, const VecJ& qd_prev, double period_s) {
  for (int i = 0; i < qd.size(); ++i) {
    r.peak_joint_speed_radps = std::max(r.peak_joint_speed_radps, std::abs(qd[i]));
    r.peak_joint_accel_radps2 = std::max(r.peak_joint_accel_radps2, std::abs(qd[i] - qd_prev[i]) / period_s);
  }
}

/// Sensing::kIdeal: the true motion of every target at t, told to the controller.
void tell_truth(GazeController& controller, const Trajectory& target, const std::vector<const Trajectory*>& extra, double t) {
  const TargetMotion tm = target_motion(target, t);
  controller.set_target_truth(0, t, tm.p_m, tm.v_mps, tm.a_mps2);
  for (size_t i = 0; i < extra.size(); ++i) {
    const TargetMotion te = target_motion(*extra[i], t);
    controller.set_target_truth(static_cast<uint32_t>(i + 1), t, te.p_m, te.v_mps, te.a_mps2);
  }
}

/// An event of the controller, into the results of the scripted goal it names.
void note_goal_event(const GazeEvent& e, std::vector<GoalResult>& results) {
  for (GoalResult& r : results) {
    if (r.client_id != e.client_id || r.goal_seq != e.goal_seq || e.client_id == 0) continue;
    if (e.type == GazeEventType::kMotionDone && !r.reached) {
      r.reached = true;
      r.time_to_reach_s = e.t_s - r.t_sent_s;
    }
    if (e.type == GazeEventType::kGoalPreempted) r.preempted = true;
    if (e.type == GazeEventType::kSaccadeOnset) ++r.saccades;
  }
}

/// One control cycle's record: the head at t (kin: its kinematics), the
/// controller's output, the true target in B (target) and, with a moving
/// base, in W (world; nullptr without one).
CycleRecord record_cycle(const HeadModel& model, double t, double settle_s, const CycleOutput& out, const SimHead& head,
                         const KinematicsData& kin, const Trajectory& target, const Trajectory* world) {
  CycleRecord r;
  r.t_s = t;
  r.traj_t_s = std::max(0.0, t - settle_s);
  r.status = out.status;
  r.target_true_m = target.position_m(t);
  if (world != nullptr) r.target_world_m = world->position_m(t);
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
  r.h0 = posture_cost(model, head.q_rad());
  r.pointing_error_rad = angle_between(kin.n, r.target_true_m - kin.p_m);
  if (model.two_eyes()) {
    const EyeErrors ee = eye_errors(model, kin, head.q_rad(), r.target_true_m);
    r.left_eye_error_rad = ee.main_rad;
    r.right_eye_error_rad = ee.second_rad;
    r.vergence_error_rad = std::abs(ee.vergence_rad);
    r.eyes_recorded = true;
  }
  return r;
}

/// The moving base's part of the summary.
void add_base_summary(SimSummary& s, const GazeController& controller, bool compensation, const BaseMotionSource& base,
                      const SimImuParams& imu, long cycles_after_settle, long cycles_compensating) {
  s.base_moving = true;
  s.base_motion = base.name();
  s.egomotion_compensation = compensation;
  s.imu = imu;
  s.base_samples_accepted = controller.base_motion_counters().accepted();
  s.base_samples_rejected = controller.base_motion_counters().rejected();
  s.egomotion_fallbacks = controller.egomotion_fallbacks();
  s.compensating_fraction =
      cycles_after_settle > 0 ? static_cast<double>(cycles_compensating) / static_cast<double>(cycles_after_settle) : 0.0;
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
  const ExtraTargets extras(extra_targets_, sim_.settle_s, base_, camera_params_);
  const std::vector<const Trajectory*>& extra = extras.seen;
  const std::vector<std::unique_ptr<SimCamera>>& extra_cams = extras.cameras;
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
  GoalTrack track;  // the goal in force, per cycle since it started
  size_t next_goal = 0;
  long active = -1;  // index of the scripted goal in force
  VecJ qd_prev = VecJ::Zero(model_.dof());
  // The error of the goal in force, judged on the simulated head's state
  // (kin, this cycle) and the true geometry where the goal has an
  // independent truth (point, absolute angles, a target's true position);
  // the controller's own error otherwise (pixel, hold, home).
  auto goal_error = [&](const GazeGoal& g, double t, const CycleOutput& out) {
    Eigen::Vector3d truth = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    if (g.mode == GoalMode::kTrackTarget) {
      const Trajectory* tr = g.target_id == 0 ? static_cast<const Trajectory*>(&target)
                             : g.target_id <= extra.size() ? extra[g.target_id - 1] : nullptr;
      if (tr != nullptr) truth = tr->position_m(t);
    }
    return judge_goal(g, kin, truth, out.goal_error_rad).error_rad;
  };
  auto close_goal = [&](long k) {
    if (k >= 0) track.close(results[static_cast<size_t>(k)], T);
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
      if (sim_.sensing == Sensing::kIdeal) tell_truth(controller, target, extra, t);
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
        if (submit_goal(goals_[next_goal].goal, t, controller, results[next_goal])) {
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
        note_goal_event(e, results);
      }
      records_.push_back(record_cycle(model_, t, sim_.settle_s, out, head, kin, target,
                                      base_ != nullptr ? &target_w : nullptr));
      CycleRecord& rec = records_.back();
      rec.target0_pointing_error_rad = rec.pointing_error_rad;
      if (active >= 0) {
        GoalResult& r = results[static_cast<size_t>(active)];
        const GazeGoal& ag = goals_[static_cast<size_t>(active)].goal;
        // The run's pointing error is judged against the goal in force (as the
        // monitor does); a world point where the true base has it now.
        const GazeGoal jg = in_base(ag, base_, t);
        rec.pointing_error_rad = goal_error(jg, t, out);
        track.add(jg, rec.pointing_error_rad, kin);
        note_joint_peaks(r, head.qd_radps(), qd_prev, T);
      }
      qd_prev = head.qd_radps();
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
    add_base_summary(s, controller, controller_params_.egomotion.compensation, *base_, imu_, cycles_after_settle,
                     cycles_compensating);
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

}  // namespace gaze
