#pragma once
/// Target trajectories for the simulator: where the true target is, in the
/// head base frame B (x forward, y left, z up), as a function of time.
#include "gaze/sim_params.hpp"
#include "gaze/target_position.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>

namespace gaze {

/// A target trajectory p_t(t) in metres, head base frame B. Immutable and
/// allocation free after construction, so it can be sampled from any loop.
class Trajectory {
 public:
  virtual ~Trajectory() = default;
  /// Position of the target at time t_s (seconds since the start) [m, frame B].
  /// Before 0 it is the position at 0; after duration_s() the last position.
  virtual Eigen::Vector3d position_m(double t_s) const = 0;
  /// Time after which the target stays where it is [s].
  virtual double duration_s() const = 0;
  /// Short name for logs and summaries ("paper", "static", "step", "csv:FILE").
  virtual std::string name() const = 0;
};

/// `inner` held at its start position for delay_s, then run: position_m(t) =
/// inner.position_m(max(0, t - delay_s)). The lead-in of the simulator and of
/// the vision gateway's simulated camera (the head acquires the target before
/// it moves). Does not own `inner`, which must outlive it.
class DelayedTrajectory : public Trajectory {
 public:
  DelayedTrajectory(const Trajectory& inner, double delay_s) : inner_(inner), delay_s_(delay_s) {}
  Eigen::Vector3d position_m(double t_s) const override;
  double duration_s() const override { return inner_.duration_s() + delay_s_; }
  std::string name() const override { return inner_.name(); }

 private:
  const Trajectory& inner_;
  double delay_s_;
};

/// Raised for a malformed trajectory file: the message names the file and line.
class TrajectoryError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// PaperTrajectoryParams: gaze/sim_params.hpp (section paper_trajectory).

/// The paper's experiment: starts at rest, turns (each at its own pace) and
/// passes (rest to rest, reversing at the ends) are C2-smooth, the fastest
/// reaches exactly params.peak_speed_mps; then at rest for params.rest_s.
/// Throws std::invalid_argument for non-positive sizes or speeds.
std::unique_ptr<Trajectory> make_paper_trajectory(const PaperTrajectoryParams& params = {});
/// Always at p_m; duration_s() is 0 (at rest from the start).
std::unique_ptr<Trajectory> make_static_trajectory(const Eigen::Vector3d& p_m);
/// At rest at p0 until t_step_s, then at rest at p1 (a jump: tests the step response).
/// Throws std::invalid_argument unless t_step_s <= duration_s, both finite.
std::unique_ptr<Trajectory> make_step_trajectory(const Eigen::Vector3d& p0_m, const Eigen::Vector3d& p1_m,
                                                 double t_step_s, double duration_s);
/// A figure-eight in the plane x = centre.x: y = c.y + a sin(w t), z = c.z +
/// b sin(2 w t), w = 2 pi / period_s, for duration_s, then at rest where it
/// is. The amplitude fades in over the first period (C1 from rest), so the
/// target never stops moving after that: the fault trials' "head moving fast".
/// Throws std::invalid_argument for non-positive sizes or times.
std::unique_ptr<Trajectory> make_figure_eight_trajectory(const Eigen::Vector3d& centre_m, double a_m, double b_m,
                                                         double period_s, double duration_s);
/// The plausibility rule of target positions (check_target_position): gaze/target_position.hpp (the core).

/// CSV with header `t,x,y,z` (seconds ascending, metres in frame B), linear
/// interpolation. Throws TrajectoryError naming the file and the line for a
/// missing file, a bad header, a missing column, a non-numeric or non-finite
/// value, a time that does not increase, a position that check_target_position
/// refuses (behind the head, farther than max_range_m: millimetres?), or fewer
/// than two rows.
std::unique_ptr<Trajectory> load_csv_trajectory(const std::string& path,
                                                double max_range_m = kDefaultMaxTargetRangeM);

}  // namespace gaze
