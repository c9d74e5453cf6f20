#include "gaze/trajectory_suite.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace gaze {
namespace {

constexpr double kPi = std::numbers::pi;
// Where targets are generated: in front of the head, within reach of the gaze
// (frame B; the camera is ~0.15 m above the base) [m].
const Eigen::Vector3d kBoxLo(0.8, -0.45, -0.15);
const Eigen::Vector3d kBoxHi(1.6, 0.45, 0.45);

double smoothstep01(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return s * s * (3.0 - 2.0 * s);
}

struct Knot {
  double t_s;
  Eigen::Vector3d p_m, v_mps;
};

/// Quintic Hermite between knots with zero acceleration at every knot: C2.
class KnotTrajectory final : public Trajectory {
 public:
  KnotTrajectory(std::vector<Knot> knots, std::string name) : k_(std::move(knots)), name_(std::move(name)) {}
  Eigen::Vector3d position_m(double t) const override {
    if (t <= k_.front().t_s) return k_.front().p_m;
    if (t >= k_.back().t_s) return k_.back().p_m;
    const auto it = std::upper_bound(k_.begin(), k_.end(), t, [](double x, const Knot& k) { return x < k.t_s; });
    const Knot& a = *(it - 1);
    const Knot& b = *it;
    const double d = b.t_s - a.t_s;
    const double s = (t - a.t_s) / d, s3 = s * s * s, s4 = s3 * s, s5 = s4 * s;
    const double h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    const double h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    const double h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    return h0 * a.p_m + h1 * d * a.v_mps + (1.0 - h0) * b.p_m + h4 * d * b.v_mps;
  }
  double duration_s() const override { return k_.back().t_s; }
  std::string name() const override { return name_; }

 private:
  std::vector<Knot> k_;
  std::string name_;
};

/// c + g(t) (a sin(w t) u + b sin(k w t + phi) v), g fading in over the first
/// period and out over the last, then at rest at c.
class LissajousTrajectory final : public Trajectory {
 public:
  LissajousTrajectory(const Eigen::Vector3d& c, const Eigen::Vector3d& u, const Eigen::Vector3d& v, double a, double b,
                      double k, double phi, double period_s, double duration_s, std::string name)
      : c_(c), u_(u), v_(v), a_(a), b_(b), k_(k), phi_(phi), w_(2.0 * kPi / period_s), period_(period_s),
        duration_(duration_s), name_(std::move(name)) {}
  Eigen::Vector3d position_m(double t) const override {
    t = std::clamp(t, 0.0, duration_);
    const double g = smoothstep01(t / period_) * smoothstep01((duration_ - t) / period_);
    return c_ + g * (a_ * std::sin(w_ * t) * u_ + b_ * std::sin(k_ * w_ * t + phi_) * v_);
  }
  double duration_s() const override { return duration_; }
  std::string name() const override { return name_; }

 private:
  Eigen::Vector3d c_, u_, v_;
  double a_, b_, k_, phi_, w_, period_, duration_;
  std::string name_;
};

/// Sums of sines per axis around a centre, faded in and out over 1 s.
class MultiSineTrajectory final : public Trajectory {
 public:
  struct Tone {
    int axis;
    double amplitude_m, freq_hz, phase_rad;
  };
  MultiSineTrajectory(const Eigen::Vector3d& c, std::vector<Tone> tones, double duration_s, std::string name)
      : c_(c), tones_(std::move(tones)), duration_(duration_s), name_(std::move(name)) {}
  Eigen::Vector3d position_m(double t) const override {
    t = std::clamp(t, 0.0, duration_);
    const double g = smoothstep01(t) * smoothstep01(duration_ - t);
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (const Tone& x : tones_) p[x.axis] += x.amplitude_m * std::sin(2.0 * kPi * x.freq_hz * t + x.phase_rad);
    return c_ + g * p;
  }
  double duration_s() const override { return duration_; }
  std::string name() const override { return name_; }
  void scale(double f) {
    for (Tone& x : tones_) x.amplitude_m *= f;
  }

 private:
  Eigen::Vector3d c_;
  std::vector<Tone> tones_;
  double duration_;
  std::string name_;
};

/// At rest at points_[i] from times_[i] on (jumps between).
class JumpTrajectory final : public Trajectory {
 public:
  JumpTrajectory(std::vector<double> times_s, std::vector<Eigen::Vector3d> points_m, std::string name)
      : t_(std::move(times_s)), p_(std::move(points_m)), name_(std::move(name)) {}
  Eigen::Vector3d position_m(double t) const override {
    const auto it = std::upper_bound(t_.begin(), t_.end(), t);
    return it == t_.begin() ? p_.front() : p_[static_cast<size_t>(it - t_.begin() - 1)];
  }
  double duration_s() const override { return t_.back(); }
  std::string name() const override { return name_; }

 private:
  std::vector<double> t_;
  std::vector<Eigen::Vector3d> p_;
  std::string name_;
};

class Gen {
 public:
  explicit Gen(uint64_t seed) : rng_(seed * 0x9E3779B97F4A7C15ULL + 12345) {}
  double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }
  Eigen::Vector3d point() {
    return {uniform(kBoxLo.x(), kBoxHi.x()), uniform(kBoxLo.y(), kBoxHi.y()), uniform(kBoxLo.z(), kBoxHi.z())};
  }
  /// A point at least min_m from `from`.
  Eigen::Vector3d point_away(const Eigen::Vector3d& from, double min_m) {
    for (int i = 0; i < 1000; ++i) {
      const Eigen::Vector3d p = point();
      if ((p - from).norm() >= min_m) return p;
    }
    return point();
  }

 private:
  std::mt19937_64 rng_;
};

/// Largest speed of t over [0, duration] sampled every 1 ms [m/s].
double peak_speed(const Trajectory& t) {
  double best = 0.0;
  for (double s = 0.0; s <= t.duration_s(); s += 0.001) best = std::max(best, target_motion(t, s).v_mps.norm());
  return best;
}

std::unique_ptr<Trajectory> multisine(uint64_t seed, const std::string& name) {
  Gen g(seed);
  const Eigen::Vector3d c(1.2, 0.0, 0.15);
  std::vector<MultiSineTrajectory::Tone> tones;
  // Lateral and vertical: four tones each between 0.2 and 1.6 Hz with
  // amplitudes ~1/f (every tone adds a similar speed); depth: one slow tone.
  for (int axis : {1, 2}) {
    for (int i = 0; i < 4; ++i) {
      const double f = g.uniform(0.2, 1.6);
      tones.push_back({axis, (axis == 1 ? 0.06 : 0.04) / f, f, g.uniform(0.0, 2.0 * kPi)});
    }
  }
  tones.push_back({0, 0.15, g.uniform(0.1, 0.3), g.uniform(0.0, 2.0 * kPi)});
  auto t = std::make_unique<MultiSineTrajectory>(c, tones, 20.0, name);
  t->scale(2.7 / peak_speed(*t));  // the fast target: peak speed 2.7 m/s
  return t;
}

std::unique_ptr<Trajectory> stop_and_go(uint64_t seed, const std::string& name) {
  Gen g(seed);
  std::vector<Knot> k;
  Eigen::Vector3d p = g.point();
  double t = 0.0;
  k.push_back({t, p, Eigen::Vector3d::Zero()});
  while (t < 18.0) {
    t += g.uniform(0.3, 1.5);  // rest
    k.push_back({t, p, Eigen::Vector3d::Zero()});
    const Eigen::Vector3d q = g.point_away(p, 0.3);
    // Minimum jerk from rest to rest peaks at 1.875 d / duration.
    t += 1.875 * (q - p).norm() / g.uniform(1.0, 2.0);
    p = q;
    k.push_back({t, p, Eigen::Vector3d::Zero()});
  }
  k.push_back({t + 1.0, p, Eigen::Vector3d::Zero()});
  return std::make_unique<KnotTrajectory>(std::move(k), name);
}

std::unique_ptr<Trajectory> steps(uint64_t seed, const std::string& name) {
  Gen g(seed);
  std::vector<double> times{0.0};
  std::vector<Eigen::Vector3d> points{g.point()};
  for (int i = 0; i < 10; ++i) {
    times.push_back(times.back() + g.uniform(1.0, 2.0));
    points.push_back(g.point_away(points.back(), 0.2));
  }
  times.push_back(times.back() + 2.0);  // at rest 2 s after the last jump
  points.push_back(points.back());
  return std::make_unique<JumpTrajectory>(std::move(times), std::move(points), name);
}

std::unique_ptr<Trajectory> depth(uint64_t seed, const std::string& name, double near_m = 0.5) {
  Gen g(seed);
  std::vector<Knot> k;
  auto at = [&](double x) { return Eigen::Vector3d(x, g.uniform(-0.2, 0.2), g.uniform(0.0, 0.3)); };
  Eigen::Vector3d p = at(2.5);
  double t = 0.0;
  k.push_back({t, p, Eigen::Vector3d::Zero()});
  for (int i = 0; i < 2; ++i) {
    for (double x : {near_m, 2.5}) {
      t += g.uniform(0.5, 1.0);
      k.push_back({t, p, Eigen::Vector3d::Zero()});
      const Eigen::Vector3d q = at(x);
      t += 1.875 * (q - p).norm() / g.uniform(0.8, 1.5);
      p = q;
      k.push_back({t, p, Eigen::Vector3d::Zero()});
    }
  }
  k.push_back({t + 1.0, p, Eigen::Vector3d::Zero()});
  return std::make_unique<KnotTrajectory>(std::move(k), name);
}

std::unique_ptr<Trajectory> elevation(uint64_t seed, const std::string& name) {
  Gen g(seed);
  const double el = g.uniform(35.0, 40.0) * kPi / 180.0, az = g.uniform(-10.0, 10.0) * kPi / 180.0;
  const double d = g.uniform(1.0, 1.2);
  const Eigen::Vector3d los(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  const Eigen::Vector3d c = Eigen::Vector3d(0.0, 0.0, 0.15) + d * los;
  const Eigen::Vector3d u = Eigen::Vector3d::UnitZ().cross(los).normalized();  // horizontal, across the line of sight
  const Eigen::Vector3d v = los.cross(u);                                     // up in the image
  const double period = g.uniform(2.0, 3.0);
  return std::make_unique<LissajousTrajectory>(c, u, v, g.uniform(0.15, 0.25), g.uniform(0.08, 0.15), 1.0, kPi / 2.0,
                                               period, 6.0 * period, name);
}

std::unique_ptr<Trajectory> figure_eight(uint64_t seed, const std::string& name) {
  Gen g(seed);
  const Eigen::Vector3d c(g.uniform(1.0, 1.3), g.uniform(-0.1, 0.1), g.uniform(0.05, 0.25));
  const double period = g.uniform(2.2, 3.2);
  return std::make_unique<LissajousTrajectory>(c, Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), g.uniform(0.3, 0.45),
                                               g.uniform(0.12, 0.2), 2.0, 0.0, period, 7.0 * period, name);
}

std::unique_ptr<Trajectory> drift(uint64_t seed, const std::string& name) {
  Gen g(seed);
  const Eigen::Vector3d c(g.uniform(1.0, 1.4), 0.0, 0.15);
  const double period = g.uniform(10.0, 16.0);
  return std::make_unique<LissajousTrajectory>(c, Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), g.uniform(0.2, 0.3),
                                               g.uniform(0.08, 0.12), 1.0, g.uniform(0.0, 2.0 * kPi), period, 2.0 * period,
                                               name);
}

std::unique_ptr<Trajectory> random_walk(uint64_t seed, const std::string& name) {
  Gen g(seed);
  std::vector<Knot> k;
  Eigen::Vector3d p = g.point(), v = Eigen::Vector3d::Zero();
  double t = 0.0;
  k.push_back({t, p, v});
  t = 0.5;
  k.push_back({t, p, v});
  auto random_velocity = [&]() -> Eigen::Vector3d {
    const double speed = g.uniform(0.4, 1.5), ang = g.uniform(0.0, 2.0 * kPi);
    return Eigen::Vector3d(g.uniform(-0.3, 0.3), std::cos(ang), std::sin(ang)).normalized() * speed;
  };
  while (t < 19.0) {
    // A sudden reversal (the velocity flips within 0.12-0.2 s) or a new heading.
    const bool reversal = v.norm() > 0.1 && g.uniform(0.0, 1.0) < 0.4;
    const Eigen::Vector3d v1 = reversal ? Eigen::Vector3d(-v * g.uniform(0.7, 1.2)) : random_velocity();
    const double dt = reversal ? g.uniform(0.12, 0.2) : g.uniform(0.3, 0.7);
    Eigen::Vector3d p1 = p + 0.5 * dt * (v + v1);
    Eigen::Vector3d v1_kept = v1;
    for (int i = 0; i < 3; ++i) {  // at the box's walls the motion turns back
      if (p1[i] < kBoxLo[i] || p1[i] > kBoxHi[i]) {
        p1[i] = std::clamp(p1[i], kBoxLo[i], kBoxHi[i]);
        v1_kept[i] = p1[i] <= kBoxLo[i] ? std::abs(v1[i]) : -std::abs(v1[i]);
      }
    }
    t += dt;
    p = p1;
    v = v1_kept;
    k.push_back({t, p, v});
  }
  t += 0.5;
  k.push_back({t, p + 0.25 * v, Eigen::Vector3d::Zero()});  // comes to rest
  k.push_back({t + 1.0, p + 0.25 * v, Eigen::Vector3d::Zero()});
  return std::make_unique<KnotTrajectory>(std::move(k), name);
}

}  // namespace

const char* to_string(MotionClass c) {
  switch (c) {
    case MotionClass::kMultiSine: return "multisine";
    case MotionClass::kStopAndGo: return "stopgo";
    case MotionClass::kSteps: return "steps";
    case MotionClass::kDepth: return "depth";
    case MotionClass::kElevation: return "elevation";
    case MotionClass::kFigureEight: return "figure8";
    case MotionClass::kDrift: return "drift";
    case MotionClass::kRandomWalk: return "walk";
  }
  return "unknown";
}

bool parse_motion_class(const std::string& name, MotionClass& out) {
  for (MotionClass c : kMotionClasses) {
    if (name == to_string(c)) {
      out = c;
      return true;
    }
  }
  return false;
}

std::unique_ptr<Trajectory> make_suite_trajectory(MotionClass c, uint64_t seed) {
  const std::string name = std::string(to_string(c)) + ":" + std::to_string(seed);
  switch (c) {
    case MotionClass::kMultiSine: return multisine(seed, name);
    case MotionClass::kStopAndGo: return stop_and_go(seed, name);
    case MotionClass::kSteps: return steps(seed, name);
    case MotionClass::kDepth: return depth(seed, name);
    case MotionClass::kElevation: return elevation(seed, name);
    case MotionClass::kFigureEight: return figure_eight(seed, name);
    case MotionClass::kDrift: return drift(seed, name);
    case MotionClass::kRandomWalk: return random_walk(seed, name);
  }
  throw std::invalid_argument("unknown motion class");
}

std::unique_ptr<Trajectory> make_depth_near_trajectory(uint64_t seed) {
  return depth(seed, "depth_near:" + std::to_string(seed), 0.3);
}

TargetMotion target_motion(const Trajectory& t, double t_s) {
  constexpr double h = 1e-3;
  const Eigen::Vector3d a = t.position_m(t_s - h), b = t.position_m(t_s), c = t.position_m(t_s + h);
  return {b, (c - a) / (2.0 * h), (c - 2.0 * b + a) / (h * h)};
}

}  // namespace gaze
