#pragma once
/// Target trajectories for the simulator: where the true target is, in the
/// head base frame B (x forward, y left, z up), as a function of time.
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

/// Parameters of the paper's experiment (Sect. IV, Fig. 10): several rotations
/// on an ellipse, then back and forth along a segment, then at rest, in a plane
/// parallel to (y_B, z_B) at distance plane_x_m.
struct PaperTrajectoryParams {
  double plane_x_m = 1.10;          ///< distance of the motion plane [m]
  double centre_y_m = 0.0;          ///< centre of the figure in y_B [m]
  double centre_z_m = 0.15;         ///< centre of the figure in z_B [m] (camera height)
  double ellipse_a_m = 0.40;        ///< major half-axis, along y_B [m]
  double ellipse_b_m = 0.25;        ///< minor half-axis, along z_B [m]
  int ellipse_turns = 3;            ///< number of rotations
  double segment_length_m = 1.15;   ///< length of the back-and-forth segment [m]
  double segment_angle_rad = 0.35;  ///< segment inclination in the (y,z) plane [rad]
  int segment_passes = 4;           ///< number of single passes (there and back = 2)
  double peak_speed_mps = 2.0;      ///< highest target speed reached [m/s]
  double rest_s = 5.0;              ///< time at rest at the end [s]
};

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
/// Farthest plausible target from B by default [m] (config vision_gateway.max_range_m).
inline constexpr double kDefaultMaxTargetRangeM = 5.0;

/// Why a target position is not plausible (the first failing check, in this order).
enum class TargetPositionFault {
  kNone = 0,    ///< plausible
  kNotFinite,   ///< a coordinate is NaN or infinite
  kOutOfRange,  ///< |p| > max_range_m (for example a file in millimetres)
  kBehindHead,  ///< x <= 0: not in front of the head (frame B, x forward)
};
/// The one rule for a target position p_m [m, frame B], used by every input
/// path (vision UDP datagrams, trajectory files, point:X,Y,Z): finite, |p| <=
/// max_range_m, x > 0. Does not allocate (usable on the receive path).
TargetPositionFault check_target_position(const Eigen::Vector3d& p_m, double max_range_m) noexcept;
/// The fault in words with the numbers, "expected |p| <= 5 m, got 1200 m",
/// written into buf (always terminated; no allocation). Returns buf.
const char* describe_target_position_fault(TargetPositionFault fault, const Eigen::Vector3d& p_m, double max_range_m,
                                           char* buf, std::size_t size) noexcept;

/// CSV with header `t,x,y,z` (seconds ascending, metres in frame B), linear
/// interpolation. Throws TrajectoryError naming the file and the line for a
/// missing file, a bad header, a missing column, a non-numeric or non-finite
/// value, a time that does not increase, a position that check_target_position
/// refuses (behind the head, farther than max_range_m: millimetres?), or fewer
/// than two rows.
std::unique_ptr<Trajectory> load_csv_trajectory(const std::string& path,
                                                double max_range_m = kDefaultMaxTargetRangeM);

}  // namespace gaze
