#include "gaze/base_motion_sim.hpp"

#include "csv_text.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <string_view>

namespace gaze {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

Eigen::Matrix3d rot_z(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

/// exp([w]x dt) for a rotation vector w dt (as egomotion.cpp's).
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& rv) {
  const double a = rv.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, rv / a).toRotationMatrix();
}

/// The rotation vector of R (log map).
Eigen::Vector3d log_so3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

class TorsoYaw final : public BaseMotionSource {
 public:
  explicit TorsoYaw(const TorsoYawParams& p) : p_(p) {}
  BaseMotion at(double t) const override {
    const double w = kTwoPi * p_.frequency_hz;
    const double yaw = p_.amplitude_rad * std::sin(w * t);
    const double yaw_rate = p_.amplitude_rad * w * std::cos(w * t);
    BaseMotion b;
    b.t_s = t;
    b.R_wb = rot_z(yaw);
    const Eigen::Vector3d& c = p_.axis_w_m;
    b.p_wb_m = c + b.R_wb * (-c);  // B's origin at 0 when yaw = 0
    b.omega_w_radps = Eigen::Vector3d(0.0, 0.0, yaw_rate);
    b.v_w_mps = b.omega_w_radps.cross(b.p_wb_m - c);
    return b;
  }
  std::string name() const override { return "torso-yaw"; }

 private:
  TorsoYawParams p_;
};

class Walk final : public BaseMotionSource {
 public:
  explicit Walk(const WalkParams& p) : p_(p) {}
  BaseMotion at(double t) const override {
    const double w = kTwoPi * p_.step_frequency_hz, wr = 0.5 * w;
    const double roll = p_.roll_rad * std::sin(wr * t), roll_rate = p_.roll_rad * wr * std::cos(wr * t);
    BaseMotion b;
    b.t_s = t;
    b.R_wb = Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()).toRotationMatrix();
    b.p_wb_m = Eigen::Vector3d(p_.surge_m * std::cos(w * t), 0.0, p_.bob_m * std::sin(w * t));
    b.omega_w_radps = Eigen::Vector3d(roll_rate, 0.0, 0.0);
    b.v_w_mps = Eigen::Vector3d(-p_.surge_m * w * std::sin(w * t), 0.0, p_.bob_m * w * std::cos(w * t));
    return b;
  }
  std::string name() const override { return "walk"; }

 private:
  WalkParams p_;
};

class CsvBaseMotion final : public BaseMotionSource {
 public:
  CsvBaseMotion(std::string path, std::vector<BaseMotion> nodes) : path_(std::move(path)), n_(std::move(nodes)) {
    // Velocities at the rows: central differences (one-sided at the ends).
    const size_t k = n_.size();
    for (size_t i = 0; i < k; ++i) {
      const BaseMotion& a = n_[i == 0 ? 0 : i - 1];
      const BaseMotion& b = n_[i + 1 == k ? k - 1 : i + 1];
      const double dt = b.t_s - a.t_s;
      n_[i].v_w_mps = (b.p_wb_m - a.p_wb_m) / dt;
      n_[i].omega_w_radps = log_so3(b.R_wb * a.R_wb.transpose()) / dt;  // R_b = exp([w] dt) R_a, w in W
    }
  }
  BaseMotion at(double t) const override {
    if (!(t > n_.front().t_s)) return held(n_.front(), t);  // also catches NaN
    if (t >= n_.back().t_s) return held(n_.back(), t);
    const auto it = std::upper_bound(n_.begin(), n_.end(), t, [](double x, const BaseMotion& m) { return x < m.t_s; });
    const auto i = static_cast<size_t>(it - n_.begin()) - 1;
    return interpolate(n_[i], n_[i + 1], t);
  }
  std::string name() const override { return "csv:" + path_; }

 private:
  static BaseMotion held(BaseMotion b, double t) {
    b.t_s = t;
    b.omega_w_radps.setZero();
    b.v_w_mps.setZero();
    return b;
  }
  std::string path_;
  std::vector<BaseMotion> n_;
};

using csv_text::format_number;
using csv_text::split_commas;
using csv_text::trim;

}  // namespace

std::unique_ptr<BaseMotionSource> make_torso_yaw_motion(const TorsoYawParams& p) { return std::make_unique<TorsoYaw>(p); }
std::unique_ptr<BaseMotionSource> make_walk_motion(const WalkParams& p) { return std::make_unique<Walk>(p); }

std::unique_ptr<BaseMotionSource> load_base_motion_csv(const std::string& path) {
  std::ifstream in;
  if (const std::string why = csv_text::open_for_reading(path, in); !why.empty()) throw BaseMotionError(why);
  static constexpr std::array<const char*, 7> kColumns{"t_s", "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"};
  static constexpr const char* kHeader = "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad";
  std::vector<BaseMotion> nodes;
  bool header_seen = false;
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) { throw BaseMotionError(path + ":" + std::to_string(line_no) + ": " + what); };
  while (std::getline(in, line)) {
    ++line_no;
    const std::string_view content = trim(line);
    if (content.empty() || content.front() == '#') continue;
    const auto fields = split_commas(content);
    if (!header_seen) {
      bool ok = fields.size() == kColumns.size();
      for (std::size_t i = 0; ok && i < fields.size(); ++i) ok = fields[i] == kColumns[i];
      if (!ok) fail(std::string("expected header '") + kHeader + "', got '" + std::string(content) + "'");
      header_seen = true;
      continue;
    }
    if (fields.size() != kColumns.size()) {
      fail(std::string("expected 7 columns ") + kHeader + ", got " + std::to_string(fields.size()));
    }
    std::array<double, 7> v{};
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (const std::string why = csv_text::parse_number(fields[i], kColumns[i], v[i]); !why.empty()) fail(why);
      if (i >= 1 && i <= 3 && std::abs(v[i]) > 100.0) {
        fail("expected |" + std::string(kColumns[i]) + "| <= 100 m, got " + format_number(v[i]) + " (metres, not millimetres?) (column " +
             kColumns[i] + ")");
      }
      if (i >= 4 && std::abs(v[i]) > kTwoPi) {
        fail("expected an angle in [-2 pi, 2 pi] rad, got " + format_number(v[i]) + " (degrees?) (column " + kColumns[i] + ")");
      }
    }
    if (!nodes.empty() && !(v[0] > nodes.back().t_s)) {
      fail("time " + format_number(v[0]) + " s does not increase (previous " + format_number(nodes.back().t_s) +
           " s) (column t_s)");
    }
    BaseMotion b;
    b.t_s = v[0];
    b.p_wb_m = Eigen::Vector3d(v[1], v[2], v[3]);
    b.R_wb = (Eigen::AngleAxisd(v[6], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(v[5], Eigen::Vector3d::UnitY()) *
              Eigen::AngleAxisd(v[4], Eigen::Vector3d::UnitX()))
                 .toRotationMatrix();
    nodes.push_back(b);
  }
  if (in.bad()) throw BaseMotionError(path + ": read error after line " + std::to_string(line_no));
  if (!header_seen) throw BaseMotionError(path + ": empty file, expected header '" + std::string(kHeader) + "'");
  if (nodes.size() < 2) throw BaseMotionError(path + ": needs at least 2 rows, got " + std::to_string(nodes.size()));
  return std::make_unique<CsvBaseMotion>(path, std::move(nodes));
}

std::unique_ptr<BaseMotionSource> make_base_motion(const std::string& spec) {
  if (spec == "torso-yaw") return make_torso_yaw_motion();
  if (spec == "walk") return make_walk_motion();
  if (spec.size() > 4 && spec.substr(spec.size() - 4) == ".csv") return load_base_motion_csv(spec);
  throw BaseMotionError("unknown base motion '" + spec + "', expected torso-yaw | walk | FILE.csv");
}

// --- SimImu -----------------------------------------------------------------

SimImu::SimImu(const BaseMotionSource& truth, const SimImuParams& params)
    : truth_(truth), params_(params), rng_(params.seed) {}

void SimImu::capture_until(double t_s) {
  while (next_s_ <= t_s + 1e-12) {
    BaseMotion b = truth_.at(next_s_);
    b.seq = ++seq_;
    next_s_ += params_.period_s;
    auto noise3 = [&](double sigma) {
      return sigma > 0.0 ? Eigen::Vector3d(sigma * normal_(rng_), sigma * normal_(rng_), sigma * normal_(rng_))
                         : Eigen::Vector3d::Zero();
    };
    b.omega_w_radps += noise3(params_.gyro_noise_radps);
    b.v_w_mps += noise3(params_.velocity_noise_mps);
    b.p_wb_m += noise3(params_.position_noise_m);
    if (params_.orientation_noise_rad > 0.0) b.R_wb = exp_so3(noise3(params_.orientation_noise_rad)) * b.R_wb;
    if (b.t_s >= params_.outage_from_s && b.t_s < params_.outage_to_s) continue;  // injected outage
    queue_.push(b);
  }
}

bool SimImu::deliver(double t_s, BaseMotion& out) {
  return queue_.pop_due(t_s, [this](const BaseMotion& b) { return b.t_s + params_.delay_s; }, out);
}

}  // namespace gaze
