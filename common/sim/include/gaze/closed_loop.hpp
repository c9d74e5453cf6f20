#pragma once
/// In-process closed-loop simulation of the paper's experiment: simulated
/// camera (50 ms, noise, latency) -> gaze controller (30 ms) -> simulated head
/// (1 kHz), on a 1 ms time base, with per-cycle records and the summary
/// metrics (gaze/run_metrics.hpp) used by the tests and the docs.
#include "gaze/base_motion_sim.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/run_metrics.hpp"
#include "gaze/sim_camera.hpp"
#include "gaze/sim_head.hpp"
#include "gaze/trajectory.hpp"

#include <limits>
#include <string>
#include <vector>

namespace gaze {

/// The paper's ladder of controllers (Sect. IV).
enum class Variant : uint8_t {
  kFeedback,     ///< constant K_p, no feedforward, W = I
  kFeedforward,  ///< + K_ff = 1
  kAdaptive,     ///< + adaptive K_p and K_ff
  kWeighted,     ///< + weighted pseudoinverse
  kFull,         ///< + self-motion
};
const char* to_string(Variant v);
/// Parses "feedback|feedforward|adaptive|weighted|full"; throws std::invalid_argument.
Variant parse_variant(const std::string& s);
/// Switches the stages of `params` to the variant (other parameters untouched).
void apply_variant(Variant v, GazeControllerParams& params);
/// The tuned-filter reference of docs/QUALITY.md (gaze_sim --fixed-sigma-q):
/// the estimator becomes the paper's single Kalman filter at a fixed
/// sigma_Q [m/s^2.5] (no eq. 10 adaptation, no IMM, no rest floor); the rest
/// of the controller is untouched. Swept over sigma_Q per motion class in
/// hindsight, it is what the camera leaves to a filter that knows the class.
/// Throws std::invalid_argument unless 1e-3 <= sigma_q <= 1e4.
void apply_fixed_filter(double sigma_q, GazeControllerParams& params);

/// Sensing and SimParams (section sim): gaze/sim_params.hpp.
const char* to_string(Sensing s);

/// CycleRecord, GoalResult, SimSummary and the summaries of a run
/// (summarize_records, summary_to_json, summary_to_text): gaze/run_metrics.hpp.

/// A goal of a timed script (gaze_sim --goals): submitted at t_s.
struct TimedGoal {
  double t_s = 0.0;  ///< simulated time of submission [s] (same clock as CycleRecord::t_s)
  GazeGoal goal;
};

class ClosedLoopSim {
 public:
  ClosedLoopSim(const HeadModel& model, const GazeControllerParams& controller, const SimHeadParams& head,
                const SimCameraParams& camera, const Trajectory& trajectory, const SimParams& sim);
  /// A timed goal script (submitted in order at their times).
  void set_goals(std::vector<TimedGoal> goals) { goals_ = std::move(goals); }
  /// More targets, ids 1, 2, ...: each seen by its own simulated camera (same
  /// parameters, seed + id), after the same lead-in. Not owned.
  void add_target(const Trajectory& t) { extra_targets_.push_back(&t); }
  /// A moving head base (docs/CORE.md "Egomotion compensation"): the
  /// trajectories are then in the world frame W, the camera sees them from
  /// the moving B, pointing_error_deg is against the true target in B at each
  /// instant, and the simulated IMU feeds the controller when
  /// egomotion.compensation is on. Not owned.
  void set_base_motion(const BaseMotionSource& base, const SimImuParams& imu) {
    base_ = &base;
    imu_ = imu;
  }
  /// Runs to the end; returns the summary. Records every cycle.
  SimSummary run(const std::string& variant_name);
  const std::vector<CycleRecord>& records() const { return records_; }
  /// Writes one CSV row per control cycle.
  void write_csv(const std::string& path) const;

 private:
  const HeadModel& model_;
  GazeControllerParams controller_params_;
  SimHeadParams head_params_;
  SimCameraParams camera_params_;
  const Trajectory& trajectory_;
  SimParams sim_;
  std::vector<CycleRecord> records_;
  std::vector<TimedGoal> goals_;
  std::vector<const Trajectory*> extra_targets_;
  const BaseMotionSource* base_ = nullptr;
  SimImuParams imu_;
};

/// Reads a goal script (YAML, docs/GOALS.md "gaze_sim --goals"): a list
/// `goals:` of entries with `at_s` and one mode key (track, look_at,
/// look_at_angles, look_at_pixel, hold, home, relax) plus options, and an
/// optional list `targets:` of trajectory specs for targets 1, 2, ...
/// Throws ConfigError-like std::runtime_error naming the file, entry and key.
struct GoalScript {
  std::vector<TimedGoal> goals;
  std::vector<std::string> targets;
};
GoalScript load_goal_script(const std::string& path, const HeadModel& model);

}  // namespace gaze
