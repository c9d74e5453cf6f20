#include "gaze/trajectory.hpp"

#include "csv_text.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <string_view>
#include <utility>
#include <vector>

namespace gaze {

Eigen::Vector3d DelayedTrajectory::position_m(double t_s) const {
  return inner_.position_m(std::max(0.0, t_s - delay_s_));
}
namespace {

using csv_text::format_number;
using csv_text::split_commas;
using csv_text::trim;


constexpr double kPi = std::numbers::pi;

// ---------------------------------------------------------------------------
// Smooth 1-D motion built from velocity knots.
//
// Between two knots the velocity blends with the quintic smootherstep
// S(x) = 6x^5 - 15x^4 + 10x^3, whose first and second derivatives vanish at
// both ends. So velocity, acceleration (and even jerk) are continuous at every
// knot whatever the knot values, and a blend between equal values is a
// plateau. The position is the exact integral of S, so sampling is analytic:
// no numerical integration, no drift, identical results on every call.
// ---------------------------------------------------------------------------
class KnotProfile {
 public:
  KnotProfile() : t_s_{0.0}, v_{0.0}, s_{0.0} {}

  /// Append a knot dt_s after the last one, where the velocity is v_next.
  void add(double dt_s, double v_next) {
    if (!(dt_s > 0.0)) return;  // a zero-length blend would divide by zero
    const double v_prev = v_.back();
    // The blend integrates to the trapezoid because S is antisymmetric about 1/2.
    s_.push_back(s_.back() + dt_s * 0.5 * (v_prev + v_next));
    t_s_.push_back(t_s_.back() + dt_s);
    v_.push_back(v_next);
  }

  double end_time_s() const { return t_s_.back(); }
  double end_position() const { return s_.back(); }

  /// Position at t_s, clamped to the first/last knot. O(log knots), no allocation.
  double position(double t_s) const {
    if (!(t_s > 0.0)) return s_.front();  // also catches NaN
    if (t_s >= t_s_.back()) return s_.back();
    const auto it = std::upper_bound(t_s_.begin(), t_s_.end(), t_s);
    const auto i = static_cast<std::size_t>(it - t_s_.begin()) - 1;
    const double h = t_s_[i + 1] - t_s_[i];
    const double x = (t_s - t_s_[i]) / h;
    // Integral of S from 0 to x: x^6 - 3x^5 + 2.5x^4.
    const double x2 = x * x;
    const double integral_s = x2 * x2 * (x2 - 3.0 * x + 2.5);
    return s_[i] + h * (v_[i] * x + (v_[i + 1] - v_[i]) * integral_s);
  }

  /// Velocity at t_s (zero outside the knots).
  double velocity(double t_s) const {
    if (!(t_s > 0.0)) return v_.front();
    if (t_s >= t_s_.back()) return v_.back();
    const auto it = std::upper_bound(t_s_.begin(), t_s_.end(), t_s);
    const auto i = static_cast<std::size_t>(it - t_s_.begin()) - 1;
    const double x = (t_s - t_s_[i]) / (t_s_[i + 1] - t_s_[i]);
    const double smooth = x * x * x * (x * (6.0 * x - 15.0) + 10.0);
    return v_[i] + (v_[i + 1] - v_[i]) * smooth;
  }

 private:
  std::vector<double> t_s_;  // knot times, strictly increasing
  std::vector<double> v_;    // velocity at each knot
  std::vector<double> s_;    // exact position at each knot
};

// ---------------------------------------------------------------------------
// Paper trajectory
// ---------------------------------------------------------------------------

// Relative peak speed of each ellipse turn / segment pass (cycled if there are
// more): a hand does not repeat a gesture at the same pace. The fastest piece is
// scaled to exactly peak_speed_mps, the others are proportionally slower.
constexpr std::array kEllipseTurnFraction{0.50, 0.75, 1.00, 0.65, 0.90};
constexpr std::array kSegmentPassFraction{0.60, 0.85, 0.50, 0.70, 0.95, 0.55};

// Ellipse phase in angle space: accelerate from rest over 5/8 of a turn, blend
// between the turn speeds over a quarter turn centred on each turn boundary,
// and slow down to rest over the last 5/8 turn (a hand starts and stops gently).
constexpr double kEllipseRampAngle_rad = 1.25 * kPi;
constexpr double kEllipseBlendAngle_rad = kPi / 2.0;
static_assert(kEllipseRampAngle_rad + 0.5 * kEllipseBlendAngle_rad <= 2.0 * kPi, "first turn has no room");

constexpr double kApproachSpeedFraction = 0.25;  // ellipse exit -> segment end, relative to the peak
constexpr double kApproachMinDuration_s = 0.6;   // keeps a very short approach from jerking
constexpr double kReversalDwell_s = 0.6;         // the hand pauses before reversing at a segment end
constexpr double kPhasePause_s = 2.0;            // pause between the ellipse and the segment

class PaperTrajectory final : public Trajectory {
 public:
  explicit PaperTrajectory(const PaperTrajectoryParams& p) : p_(p) {
    validate(p);
    const double ca = std::cos(p.segment_angle_rad);
    const double sa = std::sin(p.segment_angle_rad);
    dir_y_ = ca;
    dir_z_ = sa;
    // Start (and end) the ellipse where it crosses the segment's line on the +dir
    // side, so the ellipse hands over to the segment without any sideways move.
    theta0_rad_ = std::atan2(p.ellipse_a_m * sa, p.ellipse_b_m * ca);
    exit_u_m_ = p.ellipse_a_m * p.ellipse_b_m / std::hypot(p.ellipse_b_m * ca, p.ellipse_a_m * sa);

    const int turns = p.ellipse_turns;
    const int passes = p.segment_passes;
    double fraction_max = 0.0;
    double ellipse_fraction_max = 0.0;
    for (int k = 0; k < turns; ++k) {
      ellipse_fraction_max = std::max(ellipse_fraction_max, turn_fraction(k));
    }
    fraction_max = ellipse_fraction_max;
    for (int k = 0; k < passes; ++k) fraction_max = std::max(fraction_max, pass_fraction(k));

    if (turns > 0) {
      // Angular speed of turn k so that its top speed (at the end of the minor
      // axis, where ds/dtheta = max(a, b)) is fraction * peak. Along each turn the
      // speed then varies with the curvature as in the two-thirds power law of
      // human hand motion (harmonic motion on an ellipse satisfies it exactly).
      const double radius_max_m = std::max(p.ellipse_a_m, p.ellipse_b_m);
      std::vector<double> omega_radps(static_cast<std::size_t>(turns));
      for (int k = 0; k < turns; ++k) {
        omega_radps[static_cast<std::size_t>(k)] =
            turn_fraction(k) / fraction_max * p.peak_speed_mps / radius_max_m;
      }
      ellipse_ = build_ellipse_profile(omega_radps);
      // A turn whose plateau is shorter than half a turn (first/last turn) may
      // miss the max-radius point, so measure the actual top speed and rescale
      // time uniformly, which scales all speeds by the same factor.
      const double wanted_mps = ellipse_fraction_max / fraction_max * p.peak_speed_mps;
      const double measured_mps = measure_ellipse_peak_speed_mps();
      if (measured_mps > 0.0 && std::abs(measured_mps - wanted_mps) > 1e-9 * wanted_mps) {
        for (double& w : omega_radps) w *= wanted_mps / measured_mps;
        ellipse_ = build_ellipse_profile(omega_radps);
      }
      ellipse_end_s_ = ellipse_.end_time_s();
    }

    segment_start_s_ = ellipse_end_s_ + (turns > 0 && passes > 0 ? kPhasePause_s : 0.0);
    if (passes > 0) {
      const double half_m = 0.5 * p.segment_length_m;
      // Approach: from the ellipse exit point, along the segment line, to its +dir end.
      const double approach_m = half_m - exit_u_m_;
      if (std::abs(approach_m) > 1e-9) {
        const double v_mps = kApproachSpeedFraction * p.peak_speed_mps;
        const double duration_s = std::max(2.0 * std::abs(approach_m) / v_mps, kApproachMinDuration_s);
        add_stroke(approach_m, duration_s);
        segment_.add(kReversalDwell_s, 0.0);
      }
      // Passes alternate between the two ends, each from rest to rest: a smooth
      // stop and reversal, as a hand does at the end of a stroke.
      double sign = -1.0;
      for (int k = 0; k < passes; ++k) {
        const double v_mps = pass_fraction(k) / fraction_max * p.peak_speed_mps;
        add_stroke(sign * p.segment_length_m, 2.0 * p.segment_length_m / v_mps);
        if (k + 1 < passes) segment_.add(kReversalDwell_s, 0.0);
        sign = -sign;
      }
      motion_end_s_ = segment_start_s_ + segment_.end_time_s();
    } else {
      motion_end_s_ = ellipse_end_s_;
    }
  }

  Eigen::Vector3d position_m(double t_s) const override {
    if (p_.ellipse_turns > 0 && t_s < ellipse_end_s_) {
      const double theta = theta0_rad_ + ellipse_.position(t_s);
      return {p_.plane_x_m, p_.centre_y_m + p_.ellipse_a_m * std::cos(theta),
              p_.centre_z_m + p_.ellipse_b_m * std::sin(theta)};
    }
    const double u_m = exit_u_m_ + segment_.position(t_s - segment_start_s_);
    return {p_.plane_x_m, p_.centre_y_m + u_m * dir_y_, p_.centre_z_m + u_m * dir_z_};
  }

  double duration_s() const override { return motion_end_s_ + p_.rest_s; }
  std::string name() const override { return "paper"; }

 private:
  static void validate(const PaperTrajectoryParams& p) {
    auto require = [](bool ok, const char* what) {
      if (!ok) throw std::invalid_argument(std::string("paper trajectory: ") + what);
    };
    require(std::isfinite(p.plane_x_m) && std::isfinite(p.centre_y_m) && std::isfinite(p.centre_z_m),
            "plane_x_m, centre_y_m and centre_z_m must be finite");
    require(std::isfinite(p.segment_angle_rad), "segment_angle_rad must be finite");
    require(p.ellipse_turns >= 0 && p.segment_passes >= 0, "ellipse_turns and segment_passes must be >= 0");
    // The half-axes are needed even without turns: they place the segment's start point.
    require(std::isfinite(p.ellipse_a_m) && std::isfinite(p.ellipse_b_m) && p.ellipse_a_m > 0.0 &&
                p.ellipse_b_m > 0.0,
            "ellipse half-axes must be > 0");
    require(p.segment_passes == 0 || (std::isfinite(p.segment_length_m) && p.segment_length_m > 0.0),
            "segment_length_m must be > 0");
    require(std::isfinite(p.peak_speed_mps) && p.peak_speed_mps > 0.0, "peak_speed_mps must be > 0");
    require(std::isfinite(p.rest_s) && p.rest_s >= 0.0, "rest_s must be >= 0");
  }

  static double turn_fraction(int k) {
    return kEllipseTurnFraction[static_cast<std::size_t>(k) % kEllipseTurnFraction.size()];
  }
  static double pass_fraction(int k) {
    return kSegmentPassFraction[static_cast<std::size_t>(k) % kSegmentPassFraction.size()];
  }

  static KnotProfile build_ellipse_profile(const std::vector<double>& omega_radps) {
    KnotProfile prof;
    const std::size_t n = omega_radps.size();
    const double turn = 2.0 * kPi;
    // A single turn has to fit both ramps.
    const double ramp_rad = n == 1 ? std::min(kEllipseRampAngle_rad, kPi) : kEllipseRampAngle_rad;
    // A smootherstep blend from w0 to w1 over dt covers dt * (w0 + w1) / 2.
    prof.add(2.0 * ramp_rad / omega_radps[0], omega_radps[0]);
    for (std::size_t k = 0; k < n; ++k) {
      const double w = omega_radps[k];
      const double before = k == 0 ? ramp_rad : 0.5 * kEllipseBlendAngle_rad;
      const double after = k + 1 == n ? ramp_rad : 0.5 * kEllipseBlendAngle_rad;
      const double plateau_rad = turn - before - after;
      if (plateau_rad > 1e-12) prof.add(plateau_rad / w, w);
      if (k + 1 < n) {
        const double w_next = omega_radps[k + 1];
        prof.add(2.0 * kEllipseBlendAngle_rad / (w + w_next), w_next);
      }
    }
    prof.add(2.0 * ramp_rad / omega_radps[n - 1], 0.0);
    return prof;
  }

  double measure_ellipse_peak_speed_mps() const {
    // Dense sampling of the analytic speed |dtheta/dt| * |dp/dtheta|; the speed
    // is smooth, so 1e5 samples find its maximum to ~1e-8 relative.
    constexpr int kSamples = 100000;
    const double a = p_.ellipse_a_m;
    const double b = p_.ellipse_b_m;
    double peak_mps = 0.0;
    for (int i = 0; i <= kSamples; ++i) {
      const double t_s = ellipse_.end_time_s() * i / kSamples;
      const double theta = theta0_rad_ + ellipse_.position(t_s);
      const double ds_dtheta = std::hypot(a * std::sin(theta), b * std::cos(theta));
      peak_mps = std::max(peak_mps, std::abs(ellipse_.velocity(t_s)) * ds_dtheta);
    }
    return peak_mps;
  }

  /// A rest-to-rest stroke of signed length du_m along the segment line: the
  /// velocity rises smoothly to its peak at mid-stroke and falls back to zero.
  void add_stroke(double du_m, double duration_s) {
    const double v_peak = 2.0 * du_m / duration_s;
    segment_.add(0.5 * duration_s, v_peak);
    segment_.add(0.5 * duration_s, 0.0);
  }

  PaperTrajectoryParams p_;
  double dir_y_ = 1.0;
  double dir_z_ = 0.0;
  double theta0_rad_ = 0.0;  // ellipse angle of the start / exit point
  double exit_u_m_ = 0.0;    // distance of that point from the centre, along the segment
  KnotProfile ellipse_;      // ellipse angle travelled since theta0 [rad]
  KnotProfile segment_;      // offset along the segment from the exit point [m]
  double ellipse_end_s_ = 0.0;
  double segment_start_s_ = 0.0;
  double motion_end_s_ = 0.0;
};

// ---------------------------------------------------------------------------
// Static and step
// ---------------------------------------------------------------------------

class StaticTrajectory final : public Trajectory {
 public:
  explicit StaticTrajectory(const Eigen::Vector3d& p_m) : p_m_(p_m) {}
  Eigen::Vector3d position_m(double) const override { return p_m_; }
  double duration_s() const override { return 0.0; }  // at rest from the start
  std::string name() const override { return "static"; }

 private:
  Eigen::Vector3d p_m_;
};

class StepTrajectory final : public Trajectory {
 public:
  StepTrajectory(const Eigen::Vector3d& p0_m, const Eigen::Vector3d& p1_m, double t_step_s, double duration_s)
      : p0_m_(p0_m), p1_m_(p1_m), t_step_s_(t_step_s), duration_s_(duration_s) {}
  Eigen::Vector3d position_m(double t_s) const override { return t_s < t_step_s_ ? p0_m_ : p1_m_; }
  double duration_s() const override { return duration_s_; }
  std::string name() const override { return "step"; }

 private:
  Eigen::Vector3d p0_m_;
  Eigen::Vector3d p1_m_;
  double t_step_s_;
  double duration_s_;
};

// ---------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------

class CsvTrajectory final : public Trajectory {
 public:
  CsvTrajectory(std::string path, std::vector<double> t_s, std::vector<Eigen::Vector3d> p_m)
      : path_(std::move(path)), t_s_(std::move(t_s)), p_m_(std::move(p_m)) {}

  Eigen::Vector3d position_m(double t_s) const override {
    if (!(t_s > t_s_.front())) return p_m_.front();  // also catches NaN
    if (t_s >= t_s_.back()) return p_m_.back();
    const auto it = std::upper_bound(t_s_.begin(), t_s_.end(), t_s);
    const auto i = static_cast<std::size_t>(it - t_s_.begin()) - 1;
    const double w = (t_s - t_s_[i]) / (t_s_[i + 1] - t_s_[i]);
    return p_m_[i] + w * (p_m_[i + 1] - p_m_[i]);
  }
  double duration_s() const override { return t_s_.back(); }
  std::string name() const override { return "csv:" + path_; }

 private:
  std::string path_;
  std::vector<double> t_s_;
  std::vector<Eigen::Vector3d> p_m_;
};

}  // namespace

std::unique_ptr<Trajectory> make_paper_trajectory(const PaperTrajectoryParams& params) {
  return std::make_unique<PaperTrajectory>(params);
}

std::unique_ptr<Trajectory> make_static_trajectory(const Eigen::Vector3d& p_m) {
  return std::make_unique<StaticTrajectory>(p_m);
}

namespace {
class FigureEightTrajectory final : public Trajectory {
 public:
  FigureEightTrajectory(const Eigen::Vector3d& c, double a, double b, double period, double duration)
      : c_(c), a_(a), b_(b), w_(2.0 * M_PI / period), period_(period), duration_(duration) {}
  Eigen::Vector3d position_m(double t) const override {
    t = std::clamp(t, 0.0, duration_);
    // Fade-in: the amplitude rises as s^2 (3 - 2 s) over the first period.
    const double s = std::min(1.0, t / period_);
    const double g = s * s * (3.0 - 2.0 * s);
    return c_ + Eigen::Vector3d(0.0, g * a_ * std::sin(w_ * t), g * b_ * std::sin(2.0 * w_ * t));
  }
  double duration_s() const override { return duration_; }
  std::string name() const override { return "figure8"; }

 private:
  Eigen::Vector3d c_;
  double a_, b_, w_, period_, duration_;
};
}  // namespace

std::unique_ptr<Trajectory> make_figure_eight_trajectory(const Eigen::Vector3d& centre_m, double a_m, double b_m,
                                                         double period_s, double duration_s) {
  if (!(a_m > 0.0) || !(b_m > 0.0) || !(period_s > 0.0) || !(duration_s > 0.0) || !centre_m.allFinite()) {
    throw std::invalid_argument("figure-eight trajectory: needs positive sizes, period and duration, a finite centre");
  }
  return std::make_unique<FigureEightTrajectory>(centre_m, a_m, b_m, period_s, duration_s);
}

std::unique_ptr<Trajectory> make_step_trajectory(const Eigen::Vector3d& p0_m, const Eigen::Vector3d& p1_m,
                                                 double t_step_s, double duration_s) {
  if (!std::isfinite(t_step_s) || !std::isfinite(duration_s) || duration_s < t_step_s) {
    throw std::invalid_argument("step trajectory: needs finite t_step_s <= duration_s");
  }
  return std::make_unique<StepTrajectory>(p0_m, p1_m, t_step_s, duration_s);
}

std::unique_ptr<Trajectory> load_csv_trajectory(const std::string& path, double max_range_m) {
  std::ifstream in;
  if (const std::string why = csv_text::open_for_reading(path, in); !why.empty()) throw TrajectoryError(why);

  static constexpr std::array<const char*, 4> kColumns{"t", "x", "y", "z"};
  std::vector<double> times_s;
  std::vector<Eigen::Vector3d> points_m;
  bool header_seen = false;
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) { throw TrajectoryError(path + ":" + std::to_string(line_no) + ": " + what); };

  while (std::getline(in, line)) {
    ++line_no;
    const std::string_view content = trim(line);  // also drops the \r of CRLF files
    if (content.empty() || content.front() == '#') continue;
    const auto fields = split_commas(content);

    if (!header_seen) {
      bool ok = fields.size() == kColumns.size();
      for (std::size_t i = 0; ok && i < fields.size(); ++i) ok = fields[i] == kColumns[i];
      if (!ok) fail("expected header 't,x,y,z', got '" + std::string(content) + "'");
      header_seen = true;
      continue;
    }

    if (fields.size() != kColumns.size()) {
      fail("expected 4 columns t,x,y,z, got " + std::to_string(fields.size()));
    }
    std::array<double, 4> values{};
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (const std::string why = csv_text::parse_number(fields[i], kColumns[i], values[i]); !why.empty()) fail(why);
    }
    if (!times_s.empty() && !(values[0] > times_s.back())) {
      fail("time " + format_number(values[0]) + " s does not increase (previous " + format_number(times_s.back()) +
           " s)");
    }
    const Eigen::Vector3d p_m(values[1], values[2], values[3]);
    if (const TargetPositionFault f = check_target_position(p_m, max_range_m); f != TargetPositionFault::kNone) {
      char why[128];
      fail("target position " + std::string(describe_target_position_fault(f, p_m, max_range_m, why, sizeof why)));
    }
    times_s.push_back(values[0]);
    points_m.push_back(p_m);
  }
  if (in.bad()) throw TrajectoryError(path + ": read error after line " + std::to_string(line_no));
  if (!header_seen) throw TrajectoryError(path + ": empty file, expected header 't,x,y,z'");
  if (times_s.size() < 2) {
    throw TrajectoryError(path + ": needs at least 2 rows, got " + std::to_string(times_s.size()));
  }
  return std::make_unique<CsvTrajectory>(path, std::move(times_s), std::move(points_m));
}

}  // namespace gaze
