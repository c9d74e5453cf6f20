#include "gaze/run_metrics.hpp"

#include "gaze/posture.hpp"
#include "gaze/vergence.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <numbers>
#include <sstream>

namespace gaze {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

ErrorStats stats(std::vector<double> v) {
  ErrorStats s;
  if (v.empty()) return s;
  double sq = 0.0;
  for (double x : v) sq += x * x;
  s.rms = std::sqrt(sq / static_cast<double>(v.size()));
  std::sort(v.begin(), v.end());
  s.max = v.back();
  s.p95 = nearest_rank(v, 0.95);
  return s;
}

// The error statistics after the settle time: against the goal in force,
// against target 0, both eyes (two-eye heads), the task error.
void error_figures(const HeadModel& model_, const std::vector<CycleRecord>& records_, double settle_s, SimSummary& s) {
  std::vector<double> pe, pe0, pan, tilt;
  for (const CycleRecord& r : records_) {
    if (r.t_s < settle_s) continue;  // acquisition of the start position is not tracking
    // A cycle without a judgement (RELAX: the head was told to stay) is no error.
    if (std::isfinite(r.pointing_error_rad)) pe.push_back(r.pointing_error_rad * kDeg);
    if (std::isfinite(r.target0_pointing_error_rad)) pe0.push_back(r.target0_pointing_error_rad * kDeg);
    pan.push_back(std::abs(r.dtheta_rad[0]) * kDeg);
    tilt.push_back(std::abs(r.dtheta_rad[1]) * kDeg);
  }
  s.cycles_judged = static_cast<long>(pe.size());
  s.pointing_error_deg = stats(pe);
  s.target0_pointing_error_deg = stats(pe0);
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
}

}  // namespace

const char* to_string(GoalJudge j) {
  switch (j) {
    case GoalJudge::kTruth: return "truth";
    case GoalJudge::kGeometry: return "geometry";
    case GoalJudge::kController: return "controller";
    case GoalJudge::kNone: return "none";
  }
  return "?";
}

GoalJudgement judge_goal(const GazeGoal& g, const KinematicsData& kin, const Eigen::Vector3d& target_true_m,
                         double controller_error_rad) {
  switch (g.mode) {
    case GoalMode::kTrackTarget:
      if (target_true_m.allFinite()) return {angle_between(kin.n, target_true_m - kin.p_m), GoalJudge::kTruth};
      break;
    case GoalMode::kLookAtPoint:
      if (g.frame == GoalFrame::kHeadBase) return {angle_between(kin.n, g.point_m - kin.p_m), GoalJudge::kGeometry};
      break;
    case GoalMode::kLookAtAngles:
      if (!g.relative) return {angle_between(kin.n, direction_from_angles(g.angles_rad)), GoalJudge::kGeometry};
      break;
    case GoalMode::kRelax: return {std::numeric_limits<double>::quiet_NaN(), GoalJudge::kNone};
    default: break;
  }
  return {controller_error_rad, GoalJudge::kController};
}

void GoalTrack::add(const GazeGoal& g, double error_rad, const KinematicsData& kin) {
  errors.push_back(error_rad);
  if ((g.mode == GoalMode::kLookAtPoint && g.frame == GoalFrame::kHeadBase) ||
      (g.mode == GoalMode::kLookAtAngles && !g.relative)) {
    dir.push_back(kin.n);
    dir_target.push_back(g.mode == GoalMode::kLookAtPoint ? Eigen::Vector3d((g.point_m - kin.p_m).normalized())
                                                         : direction_from_angles(g.angles_rad));
  }
}

void GoalTrack::close(GoalResult& r, double period_s) {
  if (errors.empty()) return;
  r.final_error_deg = errors.back() * kDeg;
  // Time until the error stayed below 1 deg.
  long last_above = -1;
  for (size_t i = 0; i < errors.size(); ++i) {
    if (!(errors[i] * kDeg < 1.0)) last_above = static_cast<long>(i);
  }
  if (last_above + 1 < static_cast<long>(errors.size())) r.time_within_1deg_s = static_cast<double>(last_above + 1) * period_s;
  // Overshoot: how far the gaze went past the goal along the movement,
  // on the sphere of directions (no pan wrap-around): the angle from the
  // start direction beyond the goal's (static goals with an independent
  // truth: point, absolute angles).
  if (dir.size() > 1) {
    const Eigen::Vector3d start = dir.front();
    for (size_t i = 0; i < dir.size(); ++i) {
      const double past = angle_between(start, dir[i]) - angle_between(start, dir_target[i]);
      // Only near the goal (within 5 deg): a detour far from it is not an overshoot.
      if (angle_between(dir[i], dir_target[i]) < 5.0 / kDeg) r.overshoot_deg = std::max(r.overshoot_deg, past * kDeg);
    }
  }
  errors.clear();
  dir.clear();
  dir_target.clear();
}

SimSummary summarize_records(const HeadModel& model_, const std::vector<CycleRecord>& records_, double settle_s,
                             double T) {
  const int n = model_.dof();
  SimSummary s;
  s.cycles = static_cast<long>(records_.size());
  error_figures(model_, records_, settle_s, s);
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
      if (r.t_s >= t_stop + 0.5 && std::isfinite(r.pointing_error_rad)) err_after.push_back(r.pointing_error_rad * kDeg);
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
        if (r.t_s >= t_from && r.t_s <= t_to && std::isfinite(r.pointing_error_rad)) {
          peak = std::max(peak, r.pointing_error_rad * kDeg);
        }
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

std::string summary_to_json(const SimSummary& s) {
  auto st = [](const ErrorStats& e) { return nlohmann::json{{"rms", e.rms}, {"p95", e.p95}, {"max", e.max}}; };
  nlohmann::json j;
  j["variant"] = s.variant;
  j["trajectory"] = s.trajectory;
  j["sensing"] = s.sensing;
  j["cycles"] = s.cycles;
  j["duration_s"] = s.duration_s;
  j["pointing_error_deg"] = st(s.pointing_error_deg);
  j["target0_pointing_error_deg"] = st(s.target0_pointing_error_deg);
  j["cycles_judged"] = s.cycles_judged;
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
  o << "  pointing error (" << (s.goals.empty() ? "true target" : "the goal in force") << ") [deg]: rms " << s.pointing_error_deg.rms << ", p95 " << s.pointing_error_deg.p95
    << ", max " << s.pointing_error_deg.max << (s.two_eyes ? " (main axis: the left eye)" : "") << "\n";
  if (!s.goals.empty()) {
    o << "  pointing error against target 0 [deg]: rms " << s.target0_pointing_error_deg.rms << ", max "
      << s.target0_pointing_error_deg.max << "\n";
  }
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
      << ", final error ";
    if (std::isfinite(g.final_error_deg)) o << g.final_error_deg << " deg";
    else o << "n/a (not judged: RELAX)";
    o << ", overshoot " << g.overshoot_deg << " deg, saccades " << g.saccades
      << (g.preempted ? ", preempted" : "") << "\n";
  }
  return o.str();
}

}  // namespace gaze
