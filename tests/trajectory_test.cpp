#include "gaze/trajectory.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

constexpr double kDt_s = 1e-3;  // the simulator samples the target at 1 kHz

/// Positions sampled every kDt_s from 0 to t_end_s, with finite-difference
/// speeds and accelerations.
struct Sampled {
  std::vector<double> t_s;
  std::vector<Eigen::Vector3d> p_m;
  std::vector<Eigen::Vector3d> v_mps;   // (p[k+1] - p[k]) / dt, at t[k] + dt/2
  std::vector<Eigen::Vector3d> a_mps2;  // (v[k+1] - v[k]) / dt
};

Sampled sample(const gaze::Trajectory& traj, double t_end_s) {
  Sampled s;
  const auto n = static_cast<std::size_t>(std::ceil(t_end_s / kDt_s)) + 1;
  for (std::size_t k = 0; k < n; ++k) {
    const double t_s = static_cast<double>(k) * kDt_s;
    s.t_s.push_back(t_s);
    s.p_m.push_back(traj.position_m(t_s));
  }
  for (std::size_t k = 0; k + 1 < n; ++k) s.v_mps.push_back((s.p_m[k + 1] - s.p_m[k]) / kDt_s);
  for (std::size_t k = 0; k + 1 < s.v_mps.size(); ++k) s.a_mps2.push_back((s.v_mps[k + 1] - s.v_mps[k]) / kDt_s);
  return s;
}

double max_norm(const std::vector<Eigen::Vector3d>& v) {
  double m = 0.0;
  for (const auto& x : v) m = std::max(m, x.norm());
  return m;
}

/// Peak speed of each movement between two stops (speed below stop_mps).
std::vector<double> movement_peaks_mps(const Sampled& s, double stop_mps = 0.02) {
  std::vector<double> peaks;
  double peak = 0.0;
  for (const auto& v : s.v_mps) {
    const double speed = v.norm();
    if (speed < stop_mps) {
      if (peak > 0.2) peaks.push_back(peak);
      peak = 0.0;
    } else {
      peak = std::max(peak, speed);
    }
  }
  if (peak > 0.2) peaks.push_back(peak);
  return peaks;
}

/// A CSV file in the temp directory, removed at the end of the test. Written in
/// binary so that CRLF line ends reach the parser as they are.
class TempCsv {
 public:
  TempCsv(const std::string& tag, const std::string& content) {
    path_ = fs::temp_directory_path() /
            ("gaze_trajectory_test_" + std::to_string(::getpid()) + "_" + tag + ".csv");
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out << content;
  }
  ~TempCsv() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  TempCsv(const TempCsv&) = delete;
  TempCsv& operator=(const TempCsv&) = delete;
  std::string path() const { return path_.string(); }

 private:
  fs::path path_;
};

/// Loads `content` expecting a TrajectoryError; returns its message.
std::string csv_error(const std::string& tag, const std::string& content) {
  TempCsv file(tag, content);
  try {
    gaze::load_csv_trajectory(file.path());
  } catch (const gaze::TrajectoryError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no TrajectoryError for " << tag;
  return {};
}

// ---------------------------------------------------------------------------
// Paper trajectory
// ---------------------------------------------------------------------------

TEST(Trajectory, PaperPeakSpeedAndAccelerationAreHumanLike) {
  const auto traj = gaze::make_paper_trajectory();
  const Sampled s = sample(*traj, traj->duration_s() + 1.0);
  const double peak_mps = max_norm(s.v_mps);
  const double peak_acc_mps2 = max_norm(s.a_mps2);
  RecordProperty("peak_speed_mps", std::to_string(peak_mps));
  RecordProperty("peak_acceleration_mps2", std::to_string(peak_acc_mps2));
  EXPECT_NEAR(peak_mps, 2.0, 0.02 * 2.0);
  EXPECT_LE(peak_acc_mps2, 15.0);
  EXPECT_GT(peak_acc_mps2, 1.0);  // it does move
}

TEST(Trajectory, PaperSpeedVariesBetweenTurnsAndPasses) {
  const gaze::PaperTrajectoryParams params;
  const auto traj = gaze::make_paper_trajectory(params);
  const Sampled s = sample(*traj, traj->duration_s());
  // Movements between stops: the ellipse, the approach to the segment's end,
  // then each pass.
  const auto peaks = movement_peaks_mps(s);
  ASSERT_EQ(peaks.size(), 2u + static_cast<std::size_t>(params.segment_passes));
  const double peak_mps = *std::max_element(peaks.begin(), peaks.end());
  const double slowest_pass_mps = *std::min_element(peaks.begin() + 2, peaks.end());
  EXPECT_NEAR(peak_mps, params.peak_speed_mps, 0.02 * params.peak_speed_mps);
  EXPECT_LT(slowest_pass_mps, 0.8 * peak_mps);  // not all at the same pace
  EXPECT_GT(slowest_pass_mps, 0.8);             // but still a brisk hand motion

  // The ellipse turns have different paces: the top speed of each turn, at the
  // top/bottom of the ellipse, differs from turn to turn. Sample the top speed
  // per 2*pi of polar angle around the centre.
  std::vector<double> turn_peaks_mps;
  double angle_rad = 0.0;
  double turn_peak = 0.0;
  for (std::size_t k = 0; k + 1 < s.p_m.size() && turn_peaks_mps.size() < 3; ++k) {
    const double y0 = s.p_m[k].y() - params.centre_y_m, z0 = s.p_m[k].z() - params.centre_z_m;
    const double y1 = s.p_m[k + 1].y() - params.centre_y_m, z1 = s.p_m[k + 1].z() - params.centre_z_m;
    angle_rad += std::atan2(y0 * z1 - z0 * y1, y0 * y1 + z0 * z1);
    turn_peak = std::max(turn_peak, s.v_mps[k].norm());
    if (angle_rad >= 2.0 * M_PI * static_cast<double>(turn_peaks_mps.size() + 1)) {
      turn_peaks_mps.push_back(turn_peak);
      turn_peak = 0.0;
    }
  }
  ASSERT_EQ(turn_peaks_mps.size(), 3u);
  EXPECT_GT(std::abs(turn_peaks_mps[1] - turn_peaks_mps[0]), 0.2);
  EXPECT_GT(std::abs(turn_peaks_mps[2] - turn_peaks_mps[1]), 0.2);
}

TEST(Trajectory, PaperFollowsEllipseThenSegmentInPlane) {
  const gaze::PaperTrajectoryParams params;
  const auto traj = gaze::make_paper_trajectory(params);
  const Sampled s = sample(*traj, traj->duration_s());
  const double dir_y = std::cos(params.segment_angle_rad);
  const double dir_z = std::sin(params.segment_angle_rad);

  double ellipse_max_dy = 0.0, ellipse_max_dz = 0.0;
  double segment_min_u = 0.0, segment_max_u = 0.0;
  std::size_t last_ellipse = 0, first_segment_only = s.p_m.size();
  for (std::size_t k = 0; k < s.p_m.size(); ++k) {
    const Eigen::Vector3d& p = s.p_m[k];
    EXPECT_NEAR(p.x(), params.plane_x_m, 0.021) << "t=" << s.t_s[k];
    const double dy = p.y() - params.centre_y_m;
    const double dz = p.z() - params.centre_z_m;
    const double off_line_m = std::abs(dy * dir_z - dz * dir_y);
    const double ellipse_residual =
        std::pow(dy / params.ellipse_a_m, 2) + std::pow(dz / params.ellipse_b_m, 2) - 1.0;
    const bool on_line = off_line_m < 1e-9;
    const bool on_ellipse = std::abs(ellipse_residual) < 1e-9;
    ASSERT_TRUE(on_line || on_ellipse) << "t=" << s.t_s[k] << " p=" << p.transpose();
    if (on_ellipse && !on_line) {
      last_ellipse = k;
      ellipse_max_dy = std::max(ellipse_max_dy, std::abs(dy));
      ellipse_max_dz = std::max(ellipse_max_dz, std::abs(dz));
    }
    if (on_line) {
      const double u = dy * dir_y + dz * dir_z;
      segment_min_u = std::min(segment_min_u, u);
      segment_max_u = std::max(segment_max_u, u);
      if (!on_ellipse) first_segment_only = std::min(first_segment_only, k);
    }
  }
  EXPECT_LT(last_ellipse, first_segment_only);  // first the ellipse, then the segment
  EXPECT_NEAR(ellipse_max_dy, params.ellipse_a_m, 0.005);
  EXPECT_NEAR(ellipse_max_dz, params.ellipse_b_m, 0.005);
  EXPECT_NEAR(segment_max_u - segment_min_u, params.segment_length_m, 0.005);
  EXPECT_NEAR(segment_max_u, 0.5 * params.segment_length_m, 1e-6);
  EXPECT_NEAR(segment_min_u, -0.5 * params.segment_length_m, 1e-6);
}

TEST(Trajectory, PaperVelocityAndAccelerationAreContinuous) {
  const auto traj = gaze::make_paper_trajectory();
  const Sampled s = sample(*traj, traj->duration_s() + 1.0);
  // Starts from rest.
  EXPECT_LT(s.v_mps.front().norm(), 1e-3);
  // A jump in velocity (or acceleration) would show as one large step between
  // consecutive finite differences; smooth motion moves by accel*dt (jerk*dt).
  double max_dv_mps = 0.0, max_da_mps2 = 0.0;
  for (std::size_t k = 0; k + 1 < s.v_mps.size(); ++k) {
    max_dv_mps = std::max(max_dv_mps, (s.v_mps[k + 1] - s.v_mps[k]).norm());
  }
  for (std::size_t k = 0; k + 1 < s.a_mps2.size(); ++k) {
    max_da_mps2 = std::max(max_da_mps2, (s.a_mps2[k + 1] - s.a_mps2[k]).norm());
  }
  RecordProperty("max_velocity_step_mps", std::to_string(max_dv_mps));
  RecordProperty("max_acceleration_step_mps2", std::to_string(max_da_mps2));
  EXPECT_LT(max_dv_mps, 0.02);   // < 20 m/s^2 * 1 ms
  EXPECT_LT(max_da_mps2, 0.25);  // < 250 m/s^3 * 1 ms
}

TEST(Trajectory, PaperReversesOnTheSegmentAndComesToRest) {
  const gaze::PaperTrajectoryParams params;
  const auto traj = gaze::make_paper_trajectory(params);
  const double moving_s = traj->duration_s() - params.rest_s;
  EXPECT_GE(moving_s, 18.0);
  EXPECT_LE(moving_s, 30.0);
  EXPECT_EQ(traj->name(), "paper");

  const Sampled s = sample(*traj, traj->duration_s());
  // Direction changes along the segment: the velocity along it changes sign
  // once per pass (approach +, then -, +, -, +). Hysteresis ignores the stops.
  const double dir_y = std::cos(params.segment_angle_rad);
  const double dir_z = std::sin(params.segment_angle_rad);
  int reversals = 0;
  int sign = 0;
  const auto after_ellipse = static_cast<std::size_t>(0.5 * moving_s / kDt_s);
  bool in_segment = false;
  for (std::size_t k = after_ellipse; k < s.v_mps.size(); ++k) {
    const double dy = s.p_m[k].y() - params.centre_y_m, dz = s.p_m[k].z() - params.centre_z_m;
    if (std::abs(dy * dir_z - dz * dir_y) > 1e-9) continue;  // still on the ellipse
    in_segment = true;
    const double v_along = s.v_mps[k].y() * dir_y + s.v_mps[k].z() * dir_z;
    const int new_sign = v_along > 0.1 ? 1 : (v_along < -0.1 ? -1 : 0);
    if (new_sign != 0 && sign != 0 && new_sign != sign) ++reversals;
    if (new_sign != 0) sign = new_sign;
  }
  EXPECT_TRUE(in_segment);
  EXPECT_EQ(reversals, params.segment_passes);

  // At rest for rest_s at the end, and for ever after.
  const Eigen::Vector3d last = traj->position_m(traj->duration_s());
  for (double t_s = moving_s; t_s <= traj->duration_s() + 10.0; t_s += 0.01) {
    ASSERT_LT((traj->position_m(t_s) - last).norm(), 1e-12) << "t=" << t_s;
  }
  // ... but still moving shortly before.
  EXPECT_GT((traj->position_m(moving_s - 0.3) - last).norm(), 1e-3);
}

TEST(Trajectory, PaperHonoursOtherParameters) {
  gaze::PaperTrajectoryParams params;
  params.plane_x_m = 0.8;
  params.centre_y_m = 0.1;
  params.ellipse_a_m = 0.3;
  params.ellipse_b_m = 0.35;  // minor > major: top speed on the y axis ends
  params.ellipse_turns = 2;
  params.segment_passes = 3;
  params.segment_length_m = 0.9;
  params.peak_speed_mps = 1.5;
  params.rest_s = 2.0;
  const auto traj = gaze::make_paper_trajectory(params);
  const Sampled s = sample(*traj, traj->duration_s() + 1.0);
  EXPECT_NEAR(max_norm(s.v_mps), 1.5, 0.02 * 1.5);
  EXPECT_EQ(movement_peaks_mps(s).size(), 2u + 3u);
  for (const auto& p : s.p_m) ASSERT_NEAR(p.x(), 0.8, 0.021);
  const double moving_s = traj->duration_s() - 2.0;
  EXPECT_LT((traj->position_m(moving_s + 1.0) - traj->position_m(moving_s)).norm(), 1e-12);

  // Only a segment, or only an ellipse.
  params.ellipse_turns = 0;
  const auto segment_only = gaze::make_paper_trajectory(params);
  EXPECT_NEAR(max_norm(sample(*segment_only, segment_only->duration_s()).v_mps), 1.5, 0.03);
  params.ellipse_turns = 1;
  params.segment_passes = 0;
  const auto ellipse_only = gaze::make_paper_trajectory(params);
  EXPECT_NEAR(max_norm(sample(*ellipse_only, ellipse_only->duration_s()).v_mps), 1.5, 0.03);
}

TEST(Trajectory, PaperIsSmoothForAnyNumberOfTurnsAndPasses) {
  for (int turns = 0; turns <= 6; ++turns) {
    for (int passes = 0; passes <= 6; ++passes) {
      if (turns == 0 && passes == 0) continue;
      gaze::PaperTrajectoryParams params;
      params.ellipse_turns = turns;
      params.segment_passes = passes;
      params.rest_s = 1.0;
      const auto traj = gaze::make_paper_trajectory(params);
      const Sampled s = sample(*traj, traj->duration_s());
      double max_dv_mps = 0.0;
      for (std::size_t k = 0; k + 1 < s.v_mps.size(); ++k) {
        max_dv_mps = std::max(max_dv_mps, (s.v_mps[k + 1] - s.v_mps[k]).norm());
      }
      EXPECT_NEAR(max_norm(s.v_mps), params.peak_speed_mps, 0.02 * params.peak_speed_mps)
          << turns << " turns, " << passes << " passes";
      EXPECT_LT(max_dv_mps, 0.02) << turns << " turns, " << passes << " passes";
      EXPECT_LE(max_norm(s.a_mps2), 15.0) << turns << " turns, " << passes << " passes";
      EXPECT_EQ(movement_peaks_mps(s).size(), (turns > 0 ? 1u : 0u) + (passes > 0 ? 1u : 0u) +
                                                  static_cast<std::size_t>(passes))
          << turns << " turns, " << passes << " passes";
    }
  }
  // Neither turns nor passes: at rest at the start point.
  gaze::PaperTrajectoryParams still;
  still.ellipse_turns = 0;
  still.segment_passes = 0;
  const auto traj = gaze::make_paper_trajectory(still);
  EXPECT_EQ(traj->duration_s(), still.rest_s);
  EXPECT_EQ(traj->position_m(0.0), traj->position_m(3.0));
}

TEST(Trajectory, PaperIsDeterministicAndClamped) {
  const auto a = gaze::make_paper_trajectory();
  const auto b = gaze::make_paper_trajectory();
  for (double t_s = -1.0; t_s < a->duration_s() + 1.0; t_s += 0.0371) {
    ASSERT_EQ(a->position_m(t_s), b->position_m(t_s)) << "t=" << t_s;
    ASSERT_EQ(a->position_m(t_s), a->position_m(t_s));
  }
  EXPECT_EQ(a->position_m(-5.0), a->position_m(0.0));
  EXPECT_TRUE(a->position_m(std::numeric_limits<double>::quiet_NaN()).allFinite());
}

TEST(Trajectory, PaperRejectsInvalidParameters) {
  auto with = [](auto change) {
    gaze::PaperTrajectoryParams p;
    change(p);
    return p;
  };
  EXPECT_THROW(gaze::make_paper_trajectory(with([](auto& p) { p.ellipse_a_m = 0.0; })), std::invalid_argument);
  EXPECT_THROW(gaze::make_paper_trajectory(with([](auto& p) { p.ellipse_turns = -1; })), std::invalid_argument);
  EXPECT_THROW(gaze::make_paper_trajectory(with([](auto& p) { p.peak_speed_mps = 0.0; })), std::invalid_argument);
  EXPECT_THROW(gaze::make_paper_trajectory(with([](auto& p) { p.segment_length_m = -1.0; })),
               std::invalid_argument);
  EXPECT_THROW(gaze::make_paper_trajectory(with([](auto& p) { p.rest_s = std::nan(""); })), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// Static and step
// ---------------------------------------------------------------------------

TEST(Trajectory, StaticStaysPut) {
  const Eigen::Vector3d p(1.2, -0.3, 0.4);
  const auto traj = gaze::make_static_trajectory(p);
  EXPECT_EQ(traj->duration_s(), 0.0);
  EXPECT_EQ(traj->name(), "static");
  for (double t_s : {-1.0, 0.0, 0.5, 100.0}) EXPECT_EQ(traj->position_m(t_s), p);
}

TEST(Trajectory, StepJumpsAtStepTime) {
  const Eigen::Vector3d p0(1.0, 0.0, 0.1), p1(1.0, 0.3, 0.2);
  const auto traj = gaze::make_step_trajectory(p0, p1, 2.0, 5.0);
  EXPECT_EQ(traj->duration_s(), 5.0);
  EXPECT_EQ(traj->name(), "step");
  EXPECT_EQ(traj->position_m(-1.0), p0);
  EXPECT_EQ(traj->position_m(1.999), p0);
  EXPECT_EQ(traj->position_m(2.0), p1);
  EXPECT_EQ(traj->position_m(10.0), p1);
  EXPECT_THROW(gaze::make_step_trajectory(p0, p1, 3.0, 2.0), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------

TEST(Trajectory, CsvRoundTripInterpolatesAndClamps) {
  // Write a sampled paper trajectory and read it back.
  const auto paper = gaze::make_paper_trajectory();
  std::string content = "t,x,y,z\n";
  std::vector<double> times_s;
  for (double t_s = 0.0; t_s <= paper->duration_s(); t_s += 0.25) times_s.push_back(t_s);
  char row[128];
  for (double t_s : times_s) {
    const Eigen::Vector3d p = paper->position_m(t_s);
    std::snprintf(row, sizeof row, "%.17g,%.17g,%.17g,%.17g\n", t_s, p.x(), p.y(), p.z());
    content += row;
  }
  TempCsv file("roundtrip", content);
  const auto traj = gaze::load_csv_trajectory(file.path());
  EXPECT_EQ(traj->name(), "csv:" + file.path());
  EXPECT_EQ(traj->duration_s(), times_s.back());
  for (std::size_t i = 0; i < times_s.size(); ++i) {
    ASSERT_EQ(traj->position_m(times_s[i]), paper->position_m(times_s[i])) << "row " << i;
  }
  for (std::size_t i = 0; i + 1 < times_s.size(); ++i) {
    const double mid_s = 0.5 * (times_s[i] + times_s[i + 1]);
    const Eigen::Vector3d expected = 0.5 * (paper->position_m(times_s[i]) + paper->position_m(times_s[i + 1]));
    ASSERT_LT((traj->position_m(mid_s) - expected).norm(), 1e-12) << "between rows " << i << " and " << i + 1;
  }
  EXPECT_EQ(traj->position_m(-3.0), paper->position_m(0.0));
  EXPECT_EQ(traj->position_m(times_s.back() + 3.0), paper->position_m(times_s.back()));
}

TEST(Trajectory, CsvInterpolatesLinearly) {
  TempCsv file("linear", "t,x,y,z\n1.0,1.0,0.0,0.0\n3.0,2.0,-1.0,0.5\n4.0,2.0,-1.0,1.5\n");
  const auto traj = gaze::load_csv_trajectory(file.path());
  EXPECT_EQ(traj->duration_s(), 4.0);
  EXPECT_EQ(traj->position_m(0.0), Eigen::Vector3d(1.0, 0.0, 0.0));  // clamped before the first row
  EXPECT_TRUE(traj->position_m(2.0).isApprox(Eigen::Vector3d(1.5, -0.5, 0.25)));
  EXPECT_TRUE(traj->position_m(2.5).isApprox(Eigen::Vector3d(1.75, -0.75, 0.375)));
  EXPECT_EQ(traj->position_m(3.0), Eigen::Vector3d(2.0, -1.0, 0.5));
  EXPECT_TRUE(traj->position_m(3.5).isApprox(Eigen::Vector3d(2.0, -1.0, 1.0)));
  EXPECT_EQ(traj->position_m(9.0), Eigen::Vector3d(2.0, -1.0, 1.5));
}

TEST(Trajectory, CsvAcceptsCrlfCommentsBlankLinesAndSpaces) {
  TempCsv file("lenient",
               "# recorded target\r\n"
               "\r\n"
               "  t, x ,y,z  \r\n"
               "0, 1.1, +0.2, 1e-1\r\n"
               "# a comment between rows\r\n"
               "   \r\n"
               "\t0.5 ,1.1,-0.2,0.3\r\n");
  const auto traj = gaze::load_csv_trajectory(file.path());
  EXPECT_EQ(traj->duration_s(), 0.5);
  EXPECT_EQ(traj->position_m(0.0), Eigen::Vector3d(1.1, 0.2, 0.1));
  EXPECT_TRUE(traj->position_m(0.25).isApprox(Eigen::Vector3d(1.1, 0.0, 0.2)));
}

TEST(Trajectory, CsvLargeFileLookup) {
  std::string content = "t,x,y,z\n";
  constexpr int kRows = 20000;
  for (int i = 0; i < kRows; ++i) {
    // x = 1 m + 0.1 mm per row: in front of the head, within max range (check_target_position).
    content += std::to_string(i * 0.001) + "," + std::to_string(1.0 + i * 1e-4) + ",0,0\n";
  }
  TempCsv file("large", content);
  const auto traj = gaze::load_csv_trajectory(file.path());
  for (int i = 0; i + 1 < kRows; i += 997) {
    ASSERT_NEAR(traj->position_m((i + 0.25) * 0.001).x(), 1.0 + (i + 0.25) * 1e-4, 1e-9) << "row " << i;
  }
}

struct BadCsv {
  const char* tag;
  const char* content;
  int line;
  const char* message;
};

TEST(Trajectory, CsvErrorsNameFileAndLine) {
  const BadCsv cases[] = {
      {"columns", "t,x,y,z\n0,1,0,0\n1,1,0,0\n# comment\n2,1,0\n", 5, "expected 4 columns t,x,y,z, got 3"},
      {"extra_column", "t,x,y,z\n0,1,0,0,7\n1,1,0,0\n", 2, "expected 4 columns t,x,y,z, got 5"},
      {"not_number", "t,x,y,z\n0,1,0,0\n\n1,1,abc,0\n", 4, "'abc' is not a number (column y)"},
      {"trailing_garbage", "t,x,y,z\n0,1.5m,0,0\n1,1,0,0\n", 2, "'1.5m' is not a number (column x)"},
      {"empty_field", "t,x,y,z\n0,1,0,\n1,1,0,0\n", 2, "'' is not a number (column z)"},
      {"nan", "t,x,y,z\n0,1,0,0\n1,1,0,nan\n", 3, "non-finite value in column z"},
      {"inf", "t,x,y,z\n0,1,0,0\n1,-inf,0,0\n", 3, "non-finite value in column x"},
      {"overflow", "t,x,y,z\n0,1,0,0\n1,1,1e999,0\n", 3, "out of range (column y)"},
      {"time_order", "t,x,y,z\n0,1,0,0\n1.5,1,0,0\n1.2,1,0,0\n", 4, "time 1.2 s does not increase (previous 1.5 s)"},
      {"time_repeat", "t,x,y,z\r\n0,1,0,0\r\n0,1,0,0\r\n", 3, "time 0 s does not increase (previous 0 s)"},
      {"header", "# c\ntime,x,y,z\n0,1,0,0\n1,1,0,0\n", 2, "expected header 't,x,y,z'"},
      {"no_header", "0,1,0,0\n1,1,0,0\n", 1, "expected header 't,x,y,z'"},
  };
  for (const BadCsv& c : cases) {
    const std::string message = csv_error(c.tag, c.content);
    const std::string where =
        (fs::temp_directory_path() / ("gaze_trajectory_test_" + std::to_string(::getpid()) + "_" + c.tag + ".csv"))
            .string() +
        ":" + std::to_string(c.line) + ": ";
    EXPECT_NE(message.find(where), std::string::npos) << c.tag << ": '" << message << "' lacks '" << where << "'";
    EXPECT_NE(message.find(c.message), std::string::npos) << c.tag << ": '" << message << "'";
  }
}

TEST(Trajectory, CsvNeedsTwoRows) {
  EXPECT_NE(csv_error("one_row", "t,x,y,z\n0,1,0,0\n").find("needs at least 2 rows"), std::string::npos);
  EXPECT_NE(csv_error("header_only", "t,x,y,z\n").find("needs at least 2 rows"), std::string::npos);
  EXPECT_NE(csv_error("empty", "").find("expected header"), std::string::npos);
}

TEST(Trajectory, CsvMissingFile) {
  const std::string path = (fs::temp_directory_path() / "gaze_trajectory_test_does_not_exist.csv").string();
  try {
    gaze::load_csv_trajectory(path);
    FAIL() << "no exception";
  } catch (const gaze::TrajectoryError& e) {
    EXPECT_EQ(std::string(e.what()), "cannot open '" + path + "': No such file or directory");
  }
}

}  // namespace

namespace {

// One rule for target positions, used by trajectory files and the vision UDP
// path alike (issue 13: a file with the target behind the head, or in
// millimetres, was accepted silently while the UDP path refused both).
TEST(Trajectory, TargetPositionRule) {
  using gaze::TargetPositionFault;
  const double r = gaze::kDefaultMaxTargetRangeM;
  EXPECT_EQ(gaze::check_target_position({1.1, 0.2, 0.1}, r), TargetPositionFault::kNone);
  EXPECT_EQ(gaze::check_target_position({r, 0.0, 0.0}, r), TargetPositionFault::kNone);
  EXPECT_EQ(gaze::check_target_position({r + 1e-9, 0.0, 0.0}, r), TargetPositionFault::kOutOfRange);
  EXPECT_EQ(gaze::check_target_position({1100.0, 0.0, 150.0}, r), TargetPositionFault::kOutOfRange);  // millimetres
  EXPECT_EQ(gaze::check_target_position({0.0, 0.5, 0.0}, r), TargetPositionFault::kBehindHead);
  EXPECT_EQ(gaze::check_target_position({-1.0, 0.0, 0.0}, r), TargetPositionFault::kBehindHead);
  EXPECT_EQ(gaze::check_target_position({std::nan(""), 0.0, 0.0}, r), TargetPositionFault::kNotFinite);
  char buf[128];
  EXPECT_STREQ(gaze::describe_target_position_fault(TargetPositionFault::kBehindHead, {-1.0, 0.0, 0.0}, r, buf, sizeof buf),
               "expected x > 0 m (in front of the head), got -1 m");
  const std::string mm = gaze::describe_target_position_fault(TargetPositionFault::kOutOfRange, {1100.0, 0.0, 0.0}, r,
                                                              buf, sizeof buf);
  EXPECT_NE(mm.find("expected |p| <= 5 m, got 1100 m"), std::string::npos) << mm;
}

TEST(Trajectory, CsvRefusesTargetsBehindTheHeadOrInMillimetres) {
  const std::string behind = csv_error("behind", "t,x,y,z\n0,1.1,0,0.15\n1,-0.5,0,0.15\n");
  EXPECT_NE(behind.find("_behind.csv:3: target position expected x > 0 m (in front of the head), got -0.5 m"),
            std::string::npos)
      << behind;
  const std::string mm = csv_error("millimetres", "t,x,y,z\n0,1100,0,150\n1,1100,200,150\n");
  EXPECT_NE(mm.find("_millimetres.csv:2: target position expected |p| <= 5 m, got 1110.18 m (metres, not millimetres?)"), std::string::npos) << mm;
  // The limit is the caller's (gaze_sim and the launcher pass vision_gateway.max_range_m).
  TempCsv far("far", "t,x,y,z\n0,7,0,0\n1,7,1,0\n");
  EXPECT_THROW(gaze::load_csv_trajectory(far.path()), gaze::TrajectoryError);
  EXPECT_NO_THROW(gaze::load_csv_trajectory(far.path(), 10.0));
}

}  // namespace
