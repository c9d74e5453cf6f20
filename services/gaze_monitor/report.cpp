#include "report.hpp"

#include "recorder.hpp"
#include "sqlite.hpp"

#include "gaze/run_metrics.hpp"
#include "gaze/inverse_kinematics.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/vergence.hpp"

#include <Eigen/Geometry>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <set>
#include <fstream>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <thread>
#include <vector>

extern char** environ;

namespace gaze::monitor {
namespace {

// p50, p99 and max, nearest rank as in summarize_records (gaze::nearest_rank).
nlohmann::json percentiles(std::vector<double> v) {
  nlohmann::json j = {{"p50", nullptr}, {"p99", nullptr}, {"max", nullptr}};
  if (v.empty()) return j;
  std::sort(v.begin(), v.end());
  j["p50"] = nearest_rank(v, 0.50);
  j["p99"] = nearest_rank(v, 0.99);
  j["max"] = v.back();
  return j;
}

std::string joint_list(const char* prefix, const char* suffix) {
  std::string s;
  for (int i = 1; i <= gaze_msgs_MAX_JOINTS; ++i) s += std::string(", ") + prefix + std::to_string(i) + suffix;
  return s;
}

struct RecordedCycle {
  CycleRecord record;
  int64_t cycle_time_ns = 0;
  bool has_truth = false;
  bool observation_is_new = false;
  bool chain_complete = false;
  double capture_to_command_ms = 0, command_to_servo_ms = 0, compute_time_us = 0, wake_lateness_us = 0;
  uint64_t observations_accepted = 0, observations_rejected = 0;
  uint32_t goal_client_id = 0;  ///< the goal in force (0: the default goal)
  uint64_t goal_seq = 0;
};

std::vector<RecordedCycle> read_owner_cycles(Database& db, const HeadModel& model) {
  const std::string sql =
      "SELECT cycle_time_ns, trajectory_time_s, truth_x_m, truth_y_m, truth_z_m, "
      "estimate_x_m, estimate_y_m, estimate_z_m, prediction_x_m, prediction_y_m, prediction_z_m, "
      "theta_pan_rad, theta_tilt_rad, theta_f_pan_rad, theta_f_tilt_rad, dtheta_pan_rad, dtheta_tilt_rad, "
      "kp_pan_per_s, kp_tilt_per_s, kff_pan, kff_tilt, k0, h0, pointing_error_rad, status, n_joints, "
      "observation_is_new, chain_complete, capture_to_command_ms, command_to_servo_ms, compute_time_us, "
      "wake_lateness_us, observations_accepted, observations_rejected" +
      joint_list("q", "_rad") + joint_list("qd", "_rad_s") + joint_list("qd_cmd", "_rad_s") + joint_list("w", "") +
      // The goal columns (recordings before them: the default goal, judged against target 0).
      (has_column(db, "cycles", "pointing_error_judge")
           ? ", pointing_error_judge, target0_pointing_error_deg, goal_client_id, goal_seq"
           : ", 'truth', pointing_error_deg, 0, 0") +
      " FROM cycles WHERE owner = 1 ORDER BY cycle_time_ns, id";
  Statement st = db.prepare(sql);
  std::vector<RecordedCycle> out;
  const int n = model.dof();
  constexpr int kJoints0 = 34;  // first per-joint column
  KinematicsData kin;
  auto zero_if_null = [](double v) { return std::isnan(v) ? 0.0 : v; };
  while (st.step()) {
    RecordedCycle c;
    CycleRecord& r = c.record;
    c.cycle_time_ns = st.column_i64(0);
    c.has_truth = !st.is_null(1);
    r.traj_t_s = c.has_truth ? st.column_f64(1) : 0.0;
    r.target_true_m = c.has_truth ? Eigen::Vector3d(st.column_f64(2), st.column_f64(3), st.column_f64(4))
                                  : Eigen::Vector3d::Zero();
    r.target_est_m = {st.column_f64(5), st.column_f64(6), st.column_f64(7)};
    r.target_pred_m = {st.column_f64(8), st.column_f64(9), st.column_f64(10)};
    r.theta_rad = {st.column_f64(11), st.column_f64(12)};
    r.theta_f_rad = {st.column_f64(13), st.column_f64(14)};
    r.dtheta_rad = {st.column_f64(15), st.column_f64(16)};
    r.kp = {st.column_f64(17), st.column_f64(18)};
    r.kff = {st.column_f64(19), st.column_f64(20)};
    r.k0 = st.column_f64(21);
    r.h0 = st.column_f64(22);
    // Against the goal in force; NULL: nothing judged (RELAX), NaN here and not counted.
    constexpr int kGoal0 = kJoints0 + 4 * gaze_msgs_MAX_JOINTS;
    const bool judged = st.column_text(kGoal0) != "none";
    r.pointing_error_rad = !judged ? std::nan("") : c.has_truth ? zero_if_null(st.column_f64(23)) : 0.0;
    r.target0_pointing_error_rad = st.column_f64(kGoal0 + 1) / (180.0 / 3.14159265358979323846);
    c.goal_client_id = static_cast<uint32_t>(st.column_i64(kGoal0 + 2));
    c.goal_seq = static_cast<uint64_t>(st.column_i64(kGoal0 + 3));
    r.status = static_cast<GazeStatus>(st.column_i64(24));
    const int64_t nj = st.column_i64(25);
    if (nj != n) {
      throw std::runtime_error(db.path() + ": the recording has cycles with " + std::to_string(nj) +
                               " joints, the head model of the configuration has " + std::to_string(n) +
                               " (pass the configuration of the recording with --config)");
    }
    c.observation_is_new = st.column_i64(26) != 0;
    c.chain_complete = st.column_i64(27) != 0;
    c.capture_to_command_ms = st.column_f64(28);
    c.command_to_servo_ms = st.column_f64(29);
    c.compute_time_us = st.column_f64(30);
    c.wake_lateness_us = st.column_f64(31);
    c.observations_accepted = static_cast<uint64_t>(st.column_i64(32));
    c.observations_rejected = static_cast<uint64_t>(st.column_i64(33));
    r.q_rad.resize(n);
    r.qd_radps.resize(n);
    r.qd_cmd_radps.resize(n);
    r.w.resize(n);
    for (int i = 0; i < n; ++i) {
      r.q_rad[i] = st.column_f64(kJoints0 + i);
      r.qd_radps[i] = zero_if_null(st.column_f64(kJoints0 + gaze_msgs_MAX_JOINTS + i));
      r.qd_cmd_radps[i] = st.column_f64(kJoints0 + 2 * gaze_msgs_MAX_JOINTS + i);
      r.w[i] = st.column_f64(kJoints0 + 3 * gaze_msgs_MAX_JOINTS + i);
    }
    // A two-eye head: both eyes' errors and the vergence error against the
    // true target, from the recorded joint positions (the servo's state at
    // the cycle), as gaze_sim computes them.
    if (model.two_eyes() && c.has_truth && r.q_rad.allFinite()) {
      forward_kinematics(model, r.q_rad, kin);
      const EyeErrors ee = eye_errors(model, kin, r.q_rad, r.target_true_m);
      r.left_eye_error_rad = ee.main_rad;
      r.right_eye_error_rad = ee.second_rad;
      r.vergence_error_rad = std::abs(ee.vergence_rad);
      r.eyes_recorded = true;
    }
    out.push_back(c);
  }
  return out;
}

// Per topic, the sum over every service (and the monitor itself) of a
// counter in the last health snapshot of each (service, instance), only the
// topics where it is not 0 (an empty object: none).
// The counters as the run ended: for each service, its last health snapshot
// stamped at or before the end of the run (meta run_end_ns: the vision
// gateway's source stopped; Monitor::run_end_ns), and before the last control
// cycle (+ 100 ms), so that what the orderly shutdown itself causes (readers
// of a stopped writer missing deadlines) is not counted; without either, the
// last snapshot.
nlohmann::json counters_by_topic(Database& db, const char* counter, int64_t run_end_ns) {
  Statement st = db.prepare(
      std::string("SELECT topic, SUM(") + counter +
      ") FROM health h WHERE snapshot_id = (SELECT MAX(snapshot_id) FROM health g "
      "WHERE g.service = h.service AND g.instance_id = h.instance_id AND "
      "g.stamp_ns <= COALESCE((SELECT MAX(command_publish_time_ns) FROM cycles) + 100000000, g.stamp_ns) AND "
      "g.stamp_ns <= " + (run_end_ns > 0 ? std::to_string(run_end_ns) : std::string("g.stamp_ns")) + ") "
      "GROUP BY topic ORDER BY topic");
  nlohmann::json j = nlohmann::json::object();
  while (st.step()) {
    if (st.column_i64(1) != 0) j[st.column_text(0)] = st.column_i64(1);
  }
  return j;
}

// A recording with closed segments (recorder.hpp, "Retention"): the closed
// ones are attached to the live one's connection and TEMP views named like
// the tables (found before main's tables) union them, oldest first, so the
// queries below read the whole retained run. Returns the segments covered.

}  // namespace

bool has_column(Database& db, const char* table, const char* column) {
  Statement st = db.prepare(std::string("SELECT COUNT(*) FROM pragma_table_info('") + table + "') WHERE name = '" + column + "'");
  return st.step() && st.column_i64(0) > 0;
}

bool has_table(Database& db, const char* table) {
  Statement st = db.prepare(std::string("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = '") + table + "'");
  return st.step() && st.column_i64(0) > 0;
}

int attach_segments(Database& db, const std::string& db_path) {
  std::vector<std::string> closed = recording_segments(db_path);
  closed.pop_back();  // the live one is main
  const int limit = sqlite3_limit(db.handle(), SQLITE_LIMIT_ATTACHED, -1);
  if (static_cast<int>(closed.size()) > limit) {
    spdlog::warn("report: {} closed segments, SQLite attaches at most {}: the report covers the newest {} and {}",
                 closed.size(), limit, limit, db_path);
    closed.erase(closed.begin(), closed.end() - limit);
  }
  if (closed.empty()) return 1;
  for (size_t i = 0; i < closed.size(); ++i) {
    Statement at = db.prepare("ATTACH DATABASE ? AS s" + std::to_string(i));
    at.text(closed[i]).execute();
  }
  for (const char* table : {"cycles", "observations", "truth", "joint_states", "base_motion", "servo_applies", "health",
                            "qos_events", "goals", "gaze_events"}) {
    if (!has_table(db, table)) continue;  // a recording from before the table
    std::string sql = std::string("CREATE TEMP VIEW ") + table + " AS ";
    for (size_t i = 0; i < closed.size(); ++i) sql += "SELECT * FROM s" + std::to_string(i) + "." + table + " UNION ALL ";
    sql += std::string("SELECT * FROM main.") + table;
    db.exec(sql);
  }
  return static_cast<int>(closed.size()) + 1;
}

std::map<std::string, std::string> read_meta(const std::string& db_path) {
  Database db(db_path, Database::Mode::kRead);
  Statement st = db.prepare("SELECT key, value FROM meta");
  std::map<std::string, std::string> m;
  while (st.step()) m[st.column_text(0)] = st.column_text(1);
  return m;
}

namespace {

constexpr double kRadPerDeg = 3.14159265358979323846 / 180.0;

template <class E, int N>
E enum_named(const std::string& name, E fallback) {
  for (int k = 0; k < N; ++k) {
    if (name == to_string(static_cast<E>(k))) return static_cast<E>(k);
  }
  return fallback;
}

// With a moving base (the base_motion table), the true target in W: the
// target's own motion (stops, reversals) is judged there, as gaze_sim judges
// it (CycleRecord::target_world_m); the truth is in B. Each truth sample
// (10 ms grid of the trajectory's clock) goes to W with the base's pose
// sampled at the same instant (the simulated base samples every 5 ms on the
// same clock; R_wb from its Z-Y-X angles), and a cycle's position is
// interpolated linearly in W between them: no interpolation of a rotating
// frame, whose error (tens of um) would read as motion of a static target.
void add_world_positions(Database& db, std::vector<CycleRecord>& records) {
  if (!has_table(db, "base_motion")) return;
  struct Pose {
    double t_s;
    Eigen::Matrix3d R;
    Eigen::Vector3d p;
  };
  std::vector<Pose> poses;
  Statement st = db.prepare(
      "SELECT trajectory_time_s, x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad FROM base_motion ORDER BY trajectory_time_s");
  while (st.step()) {
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(st.column_f64(6), Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(st.column_f64(5), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(st.column_f64(4), Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    poses.push_back({st.column_f64(0), R, Eigen::Vector3d(st.column_f64(1), st.column_f64(2), st.column_f64(3))});
  }
  if (poses.empty()) return;
  std::vector<std::pair<double, Eigen::Vector3d>> world;  // (trajectory time, true target in W)
  Statement tr = db.prepare("SELECT trajectory_time_s, x_m, y_m, z_m FROM truth ORDER BY trajectory_time_s");
  while (tr.step()) {
    const double t = tr.column_f64(0);
    auto it = std::lower_bound(poses.begin(), poses.end(), t - 1e-4, [](const Pose& a, double x) { return a.t_s < x; });
    if (it == poses.end() || std::abs(it->t_s - t) > 1e-4) continue;  // no base sample at that instant
    world.emplace_back(t, it->R * Eigen::Vector3d(tr.column_f64(1), tr.column_f64(2), tr.column_f64(3)) + it->p);
  }
  if (world.size() < 2) return;
  for (CycleRecord& r : records) {
    auto hi = std::lower_bound(world.begin(), world.end(), r.t_s, [](const auto& w, double t) { return w.first < t; });
    if (hi == world.begin()) hi = std::next(hi);
    if (hi == world.end()) hi = std::prev(hi);
    const auto lo = std::prev(hi);
    const double f = std::clamp((r.t_s - lo->first) / (hi->first - lo->first), 0.0, 1.0);
    r.target_world_m = lo->second + f * (hi->second - lo->second);
  }
}

// The goals of the run from the owner's events (gaze_events) and cycles, as
// gaze_sim reports its script's (GoalResult): accepted or rejected,
// MOTION_DONE and its time after GOAL_ACCEPTED, preempted, saccades, and
// from the cycles while it was in force the final error, the time within
// 1 deg, the overshoot and the joint peaks (GoalTrack). Times on the
// trajectory's clock (epoch_ns: its 0; else the first cycle's time).
void recorded_goals(Database& db, const std::vector<RecordedCycle>& owner, const HeadModel& model, double period_s,
                    int64_t epoch_ns, SimSummary& s) {
  if (!has_table(db, "gaze_events") || owner.empty()) return;
  int64_t controller = -1;
  {
    Statement c = db.prepare("SELECT controller_id FROM cycles WHERE owner = 1 GROUP BY controller_id ORDER BY COUNT(*) DESC LIMIT 1");
    if (c.step()) controller = c.column_i64(0);
  }
  Statement st = db.prepare(
      "SELECT stamp_ns, event_seq, type, client_id, goal_seq, mode, reason, text, error_deg, target_id FROM gaze_events "
      "WHERE controller_id = " + std::to_string(controller) + " AND stamp_ns >= " + std::to_string(owner.front().cycle_time_ns) +
      " ORDER BY stamp_ns, event_seq");
  std::set<int64_t> seen;
  std::vector<int64_t> accepted_ns;
  auto t_of = [&](int64_t ns) { return static_cast<double>(ns - epoch_ns) * 1e-9; };
  while (st.step()) {
    if (!seen.insert(st.column_i64(1)).second) continue;  // the same event again (a late joiner's history)
    GazeEvent e;
    const int64_t stamp = st.column_i64(0);
    e.t_s = t_of(stamp);
    e.type = enum_named<GazeEventType, static_cast<int>(GazeEventType::kEgomotionResumed) + 1>(st.column_text(2), GazeEventType::kGoalAccepted);
    e.client_id = static_cast<uint32_t>(st.column_i64(3));
    e.goal_seq = static_cast<uint64_t>(st.column_i64(4));
    e.mode = enum_named<GoalMode, kGoalModeCount>(st.column_text(5), GoalMode::kHold);
    e.reason = static_cast<GoalRejectReason>(st.column_i64(6));
    const std::string text = st.column_text(7);
    std::snprintf(e.text.data(), e.text.size(), "%s", text.c_str());
    e.error_rad = st.column_f64(8) * kRadPerDeg;
    e.target_id = static_cast<uint32_t>(st.column_i64(9));
    s.events.push_back(e);
    if (e.client_id == 0) continue;
    if (e.type == GazeEventType::kGoalAccepted || e.type == GazeEventType::kGoalRejected) {
      GoalResult r;
      r.t_sent_s = e.t_s;
      r.client_id = e.client_id;
      r.goal_seq = e.goal_seq;
      r.mode = e.mode;
      r.accepted = e.type == GazeEventType::kGoalAccepted;
      r.reason = e.reason;
      s.goals.push_back(r);
      accepted_ns.push_back(stamp);
      continue;
    }
    for (size_t k = 0; k < s.goals.size(); ++k) {
      GoalResult& r = s.goals[k];
      if (r.client_id != e.client_id || r.goal_seq != e.goal_seq) continue;
      if (e.type == GazeEventType::kMotionDone && !r.reached) {
        r.reached = true;
        r.time_to_reach_s = static_cast<double>(stamp - accepted_ns[k]) * 1e-9;
      }
      if (e.type == GazeEventType::kGoalPreempted) r.preempted = true;
      if (e.type == GazeEventType::kSaccadeOnset) ++r.saccades;
    }
  }
  // Each accepted goal's cycles: its geometry from the goals table (what the application sent).
  KinematicsData kin;
  for (GoalResult& r : s.goals) {
    if (!r.accepted) continue;
    GazeGoal g;
    g.mode = r.mode == GoalMode::kLookAtPoint || r.mode == GoalMode::kLookAtAngles ? GoalMode::kHold : r.mode;
    if (has_table(db, "goals")) {
      Statement q = db.prepare("SELECT frame, x_m, y_m, z_m, pan_rad, tilt_rad, relative, target_id FROM goals WHERE client_id = " +
                               std::to_string(r.client_id) + " AND goal_seq = " + std::to_string(r.goal_seq) + " LIMIT 1");
      if (q.step()) {
        g.mode = r.mode;
        g.frame = q.column_i64(0) == 0 ? GoalFrame::kHeadBase : GoalFrame::kWorld;
        g.point_m = {q.column_f64(1), q.column_f64(2), q.column_f64(3)};
        g.angles_rad = {q.column_f64(4), q.column_f64(5)};
        g.relative = q.column_i64(6) != 0;
        g.target_id = static_cast<uint32_t>(q.column_i64(7));
      }
    }
    GoalTrack track;
    const VecJ* qd_prev = nullptr;
    for (const RecordedCycle& c : owner) {
      if (c.goal_client_id != r.client_id || c.goal_seq != r.goal_seq) continue;
      if (!c.record.q_rad.allFinite()) continue;
      forward_kinematics(model, c.record.q_rad, kin);
      track.add(g, c.record.pointing_error_rad, kin);
      const VecJ& qd = c.record.qd_radps;
      for (int i = 0; i < qd.size(); ++i) {
        r.peak_joint_speed_radps = std::max(r.peak_joint_speed_radps, std::abs(qd[i]));
        if (qd_prev) r.peak_joint_accel_radps2 = std::max(r.peak_joint_accel_radps2, std::abs(qd[i] - (*qd_prev)[i]) / period_s);
      }
      qd_prev = &qd;
    }
    track.close(r, period_s);
  }
}

}  // namespace

nlohmann::json summarize_recording(const std::string& db_path, const GazeConfig& config) {
  if (!std::filesystem::exists(db_path)) throw SqliteError(db_path + ": no such recording");
  Database db(db_path, Database::Mode::kRead);
  const int segments = attach_segments(db, db_path);
  const HeadModel& model = *config.head;
  const double period_s = config.control_period_s;
  const double settle_s = config.sim.settle_s;
  const std::vector<RecordedCycle> owner = read_owner_cycles(db, model);
  const bool has_truth = std::any_of(owner.begin(), owner.end(), [](const RecordedCycle& c) { return c.has_truth; });

  // The run window, one for every figure of the summary (issue 22: the
  // launcher printed the window's cycles, 667, beside the recording's, 680):
  // the owner's cycles with a true target when the truth is known (while the
  // camera ran), else all of them. Tracking metrics on the trajectory's time
  // when the truth is known (its lead-in is settle_s), else on the recording's.
  std::vector<const RecordedCycle*> window;
  std::vector<CycleRecord> records;
  records.reserve(owner.size());
  window.reserve(owner.size());
  int64_t first_ns = 0, last_ns = 0;
  long limit_violations = 0;
  for (const RecordedCycle& c : owner) {
    if (has_truth && !c.has_truth) continue;
    window.push_back(&c);
    CycleRecord r = c.record;
    if (records.empty()) first_ns = c.cycle_time_ns;
    last_ns = c.cycle_time_ns;
    r.t_s = has_truth ? r.traj_t_s : static_cast<double>(c.cycle_time_ns - first_ns) * 1e-9;
    r.traj_t_s = std::max(0.0, r.t_s - settle_s);
    bool beyond = false;
    for (int i = 0; i < model.dof(); ++i) {
      beyond = beyond || r.q_rad[i] < model.joint(i).q_min_rad - 1e-6 || r.q_rad[i] > model.joint(i).q_max_rad + 1e-6;
    }
    limit_violations += beyond ? 1 : 0;
    records.push_back(r);
  }
  add_world_positions(db, records);
  SimSummary s = summarize_records(model, records, settle_s, period_s);
  const auto meta = read_meta(db_path);
  // The trajectory's time 0 (from the truth), else the first owner cycle's time.
  int64_t epoch_ns = first_ns;
  if (has_truth) {
    Statement e = db.prepare("SELECT stamp_ns, trajectory_time_s FROM truth ORDER BY stamp_ns LIMIT 1");
    if (e.step()) epoch_ns = e.column_i64(0) - std::llround(e.column_f64(1) * 1e9);
  } else if (!owner.empty()) {
    epoch_ns = owner.front().cycle_time_ns;
  }
  recorded_goals(db, owner, model, period_s, epoch_ns, s);
  s.variant = "distributed";
  s.trajectory = meta.count("trajectory") ? meta.at("trajectory") : "";
  s.duration_s = static_cast<double>(last_ns - first_ns) * 1e-9;
  s.joint_limit_violations = limit_violations;
  if (!window.empty()) {
    s.observations_fused = window.back()->observations_accepted;
    s.observations_rejected = window.back()->observations_rejected;
  }
  nlohmann::json j = nlohmann::json::parse(summary_to_json(s));
  if (records.empty()) j["joint_range_used"] = std::vector<std::nullptr_t>(static_cast<size_t>(model.dof()), nullptr);
  if (!has_truth) {
    // Without gaze/target_truth nothing about the true target is known.
    for (const char* k : {"rms", "p95", "max"}) j["pointing_error_deg"][k] = nullptr;
    for (const char* k : {"rms", "p95", "max"}) j["pointing_error_after_stop_deg"][k] = nullptr;
    for (const char* k : {"reversal_error_deg", "reversals", "posture_cost_at_stop", "posture_cost_stop_plus_2s",
                          "posture_cost_floor", "self_motion_progress_2s"}) {
      j[k] = nullptr;
    }
  }

  std::vector<double> cap_cmd, cmd_servo, compute, lateness;
  long incomplete = 0;
  for (const RecordedCycle* c : window) {
    if (c->observation_is_new && std::isfinite(c->capture_to_command_ms)) cap_cmd.push_back(c->capture_to_command_ms);
    if (std::isfinite(c->command_to_servo_ms)) cmd_servo.push_back(c->command_to_servo_ms);
    if (std::isfinite(c->compute_time_us)) compute.push_back(c->compute_time_us);
    if (std::isfinite(c->wake_lateness_us)) lateness.push_back(c->wake_lateness_us);
    incomplete += c->chain_complete ? 0 : 1;
  }
  // The window's cycles: what every figure covers, and what compares with
  // the in-process simulator's cycles over the same duration.
  j["cycles"] = static_cast<long>(window.size());
  // Every owner cycle of the recording, also before and after the window.
  j["cycles_recorded"] = static_cast<long>(owner.size());
  j["cycles_incomplete"] = incomplete;
  j["latency_ms"] = {{"capture_to_command", percentiles(cap_cmd)}, {"command_to_servo", percentiles(cmd_servo)}};
  j["compute_time_us"] = percentiles(compute);
  j["wake_lateness_us"] = percentiles(lateness);
  const int64_t run_end_ns = meta.count("run_end_ns") ? std::stoll(meta.at("run_end_ns")) : 0;
  j["run_end_ns"] = run_end_ns > 0 ? nlohmann::json(run_end_ns) : nlohmann::json(nullptr);
  j["deadline_misses"] = counters_by_topic(db, "deadline_missed", run_end_ns);
  j["liveliness_losses"] = counters_by_topic(db, "liveliness_lost", run_end_ns);
  // Retention: what the figures above cover (the segments kept on disk).
  j["recording_segments"] = segments;
  j["recording_segments_deleted"] = meta.count("segments_deleted") ? std::stoll(meta.at("segments_deleted")) : 0;
  return j;
}

bool make_plots(const PlotOptions& plot, const std::string& db_path, const std::string& out_dir) {
  if (plot.script.empty()) return false;
  if (!std::filesystem::exists(plot.script)) {
    spdlog::warn("plots skipped: the plot script '{}' does not exist (--plot-script)", plot.script);
    return false;
  }
  std::vector<std::string> argv_s = {plot.python, plot.script, "--db", db_path, "--out", out_dir};
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  // The child must not inherit the SIGINT/SIGTERM mask of the monitor's threads.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, plot.python.c_str(), nullptr, &attr, argv.data(), environ);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) {
    spdlog::warn("plots skipped: cannot run '{}' ({})", plot.python, std::strerror(rc));
    return false;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(plot.timeout_s);
  int status = 0;
  for (;;) {
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) break;
    if (r < 0 && errno != EINTR) return false;
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      spdlog::warn("plots skipped: {} took longer than {} s", plot.script, plot.timeout_s);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (code == 0) return true;
  if (code == 3) {
    spdlog::warn("plots skipped: matplotlib is not available to '{}' (Debian: apt install python3-matplotlib; or --python)",
                 plot.python);
  } else if (code == 127) {
    spdlog::warn("plots skipped: '{}' was not found (--python)", plot.python);
  } else {
    spdlog::warn("plots failed: {} exited with status {}", plot.script, code);
  }
  return false;
}

namespace {
// A two-eye head: eyes.csv in the report's folder, both eyes' errors and the
// vergence error per owner cycle (against the true target), which
// plot_recording.py draws as eyes.png.
void write_eye_errors(const std::string& db_path, const std::string& out_dir, const GazeConfig& config) {
  Database db(db_path, Database::Mode::kRead);
  attach_segments(db, db_path);
  const std::string path = (std::filesystem::path(out_dir) / "eyes.csv").string();
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path + ": cannot write the eye errors");
  out << "trajectory_time_s,left_eye_error_deg,right_eye_error_deg,vergence_error_deg\n";
  for (const RecordedCycle& c : read_owner_cycles(db, *config.head)) {
    const CycleRecord& r = c.record;
    if (!r.eyes_recorded) continue;
    constexpr double kDeg = 180.0 / 3.14159265358979323846;
    out << r.traj_t_s << ',' << r.left_eye_error_rad * kDeg << ',' << r.right_eye_error_rad * kDeg << ','
        << r.vergence_error_rad * kDeg << '\n';
  }
}
}  // namespace

nlohmann::json write_report(const std::string& db_path, const std::string& out_dir, const GazeConfig& config,
                            const PlotOptions& plot) {
  std::filesystem::create_directories(out_dir);
  const nlohmann::json summary = summarize_recording(db_path, config);
  const std::string path = (std::filesystem::path(out_dir) / "summary.json").string();
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path + ": cannot write the summary");
  out << summary.dump(2) << '\n';
  out.close();
  spdlog::info("summary written to {}", path);
  if (config.head->two_eyes()) write_eye_errors(db_path, out_dir, config);
  if (make_plots(plot, db_path, out_dir)) spdlog::info("plots written to {}", out_dir);
  return summary;
}

}  // namespace gaze::monitor
