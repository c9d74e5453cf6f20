// Egomotion compensation (docs/CORE.md "Egomotion compensation"): the maths
// of the moving base (identities, finite differences), the CSV of base poses,
// the intake gate's refusals, the controller's fallback when the stream
// stops, and the closed loop with a moving base. Each test says which broken
// build it catches. Fixed seeds.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "gaze/egomotion.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/make_trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>

namespace {

using gaze::BaseMotion;
using gaze::BaseMotionVerdict;
using gaze::EgomotionState;

std::mt19937_64& rng() {
  static std::mt19937_64 r(12345);
  return r;
}
double uni(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng()); }
Eigen::Vector3d uni3(double lo, double hi) { return {uni(lo, hi), uni(lo, hi), uni(lo, hi)}; }

BaseMotion random_base() {
  BaseMotion b;
  b.t_s = uni(0.0, 10.0);
  Eigen::Quaterniond q(uni(-1, 1), uni(-1, 1), uni(-1, 1), uni(-1, 1));
  b.R_wb = q.normalized().toRotationMatrix();
  b.p_wb_m = uni3(-1.0, 1.0);
  b.omega_w_radps = uni3(-2.0, 2.0);
  b.v_w_mps = uni3(-1.0, 1.0);
  return b;
}

// Catches: a sign error of the omega x (p - p_base) term, omega taken in B
// instead of W, the base's own velocity left out, R instead of R^T.
TEST(EgomotionMaths, RelativeVelocityMatchesFiniteDifferencesOnRandomBaseMotions) {
  for (int trial = 0; trial < 200; ++trial) {
    const BaseMotion b = random_base();
    const Eigen::Vector3d p_w = uni3(-2.0, 2.0), v_w = uni3(-2.0, 2.0);
    const double h = 1e-6;
    // The target's position in B over time, with the base moving at its velocities.
    auto p_b = [&](double dt) { return gaze::to_base(gaze::extrapolate(b, b.t_s + dt), p_w + v_w * dt); };
    const Eigen::Vector3d fd = (p_b(h) - p_b(-h)) / (2.0 * h);
    EXPECT_LT((gaze::relative_velocity_b(b, p_w, v_w) - fd).norm(), 1e-6) << "trial " << trial;
  }
}

// Catches: to_base not the inverse of to_world, world_velocity not the
// inverse of relative_velocity_b, interpolation not hitting its ends,
// extrapolation by zero time changing the pose.
TEST(EgomotionMaths, WorldBaseMappingIdentities) {
  for (int trial = 0; trial < 100; ++trial) {
    const BaseMotion b = random_base();
    const Eigen::Vector3d p = uni3(-2.0, 2.0), v = uni3(-2.0, 2.0);
    EXPECT_LT((gaze::to_base(b, gaze::to_world(b, p)) - p).norm(), 1e-12);
    EXPECT_LT((gaze::to_world(b, gaze::to_base(b, p)) - p).norm(), 1e-12);
    EXPECT_LT((gaze::relative_velocity_b(b, gaze::to_world(b, p), gaze::world_velocity(b, p, v)) - v).norm(), 1e-12);
    const BaseMotion same = gaze::extrapolate(b, b.t_s);
    EXPECT_LT((same.R_wb - b.R_wb).norm(), 1e-12);
    BaseMotion b2 = random_base();
    b2.t_s = b.t_s + 0.01;
    const BaseMotion i0 = gaze::interpolate(b, b2, b.t_s), i1 = gaze::interpolate(b, b2, b2.t_s);
    EXPECT_LT((i0.R_wb - b.R_wb).norm(), 1e-9);
    EXPECT_LT((i1.R_wb - b2.R_wb).norm(), 1e-9);
    EXPECT_LT((i0.p_wb_m - b.p_wb_m).norm(), 1e-12);
    EXPECT_LT((i1.omega_w_radps - b2.omega_w_radps).norm(), 1e-12);
    const BaseMotion mid = gaze::interpolate(b, b2, b.t_s + 0.005);
    EXPECT_LT((mid.R_wb.transpose() * mid.R_wb - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  }
}

// The simulator's base motions: their velocities are the derivatives of
// their poses (omega in W: R(t+h) = exp([omega] 2h) R(t-h)). Catches a
// generator whose reported motion is not the motion it makes (the IMU would
// then lie to the controller), and the wrong amplitudes.
TEST(EgomotionMaths, GeneratorsVelocitiesAreTheDerivativesOfTheirPoses) {
  const auto yaw = gaze::make_torso_yaw_motion();
  const auto walk = gaze::make_walk_motion();
  for (const gaze::BaseMotionSource* src : {yaw.get(), walk.get()}) {
    for (double t = 0.013; t < 4.0; t += 0.137) {
      const double h = 1e-5;
      const BaseMotion a = src->at(t - h), b = src->at(t + h), c = src->at(t);
      const Eigen::AngleAxisd d(b.R_wb * a.R_wb.transpose());
      EXPECT_LT((d.angle() * d.axis() / (2.0 * h) - c.omega_w_radps).norm(), 1e-6) << src->name() << " t " << t;
      EXPECT_LT(((b.p_wb_m - a.p_wb_m) / (2.0 * h) - c.v_w_mps).norm(), 1e-6) << src->name() << " t " << t;
    }
  }
  // torso-yaw: +-20 deg at 0.5 Hz (a quarter period in: the full amplitude).
  const BaseMotion q = yaw->at(0.5);
  EXPECT_NEAR(std::atan2(q.R_wb(1, 0), q.R_wb(0, 0)), 20.0 * M_PI / 180.0, 1e-9);
  // walk: 2 cm up a quarter step in.
  EXPECT_NEAR(walk->at(0.125).p_wb_m.z(), 0.02, 1e-9);
}

class CsvFile {
 public:
  explicit CsvFile(const std::string& text) {
    static int n = 0;
    path_ = (std::filesystem::temp_directory_path() / ("egomotion_test_" + std::to_string(::getpid()) + "_" +
                                                       std::to_string(n++) + ".csv"))
                .string();
    std::ofstream(path_) << text;
  }
  ~CsvFile() { std::filesystem::remove(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::string load_error(const std::string& text) {
  CsvFile f(text);
  try {
    gaze::load_base_motion_csv(f.path());
  } catch (const gaze::BaseMotionError& e) {
    const std::string m = e.what();
    // Every message names the file.
    EXPECT_NE(m.find(f.path()), std::string::npos) << m;
    return m.substr(f.path().size());
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return "";
}

constexpr const char* kHeader = "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n";

// Catches a loader that accepts a bad file silently (degrees for radians,
// millimetres, a time going back) or names neither the line nor the column.
TEST(EgomotionCsv, ErrorsNameTheFileLineAndColumn) {
  EXPECT_NE(load_error("t,x,y,z\n0,0,0,0\n").find(":1: expected header 't_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad'"),
            std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,0,0,0,0,0\n").find(":2: expected 7 columns"), std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,0,0,0,0,0,0\n0.1,0,0,0,abc,0,0\n").find(":3: 'abc' is not a number (column roll_rad)"),
            std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,0,0,nan,0,0,0\n0.1,0,0,0,0,0,0\n").find(":2: non-finite value in column z_m"),
            std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,0,0,0,0,0,0\n0,0,0,0,0,0,0\n").find(":3: time 0 s does not increase"),
            std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,0,0,0,0,0,20\n0.1,0,0,0,0,0,0\n").find("(column yaw_rad)"), std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,0,0,0,0,0,20\n0.1,0,0,0,0,0,0\n").find(":2: expected an angle"), std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,1200,0,0,0,0,0\n0.1,0,0,0,0,0,0\n").find(":2: expected |x_m| <= 100 m"),
            std::string::npos);
  EXPECT_NE(load_error(std::string(kHeader) + "0,0,0,0,0,0,0\n").find("needs at least 2 rows, got 1"), std::string::npos);
  EXPECT_NE(load_error("").find("empty file"), std::string::npos);
  EXPECT_THROW(gaze::load_base_motion_csv("/nonexistent/base.csv"), gaze::BaseMotionError);
  EXPECT_THROW(gaze::make_base_motion("spin"), gaze::BaseMotionError);
}

// A good file: the pose between rows, the velocities from the differences.
// Catches a wrong Euler order, rows read into the wrong columns, velocities
// that are not the rows' differences.
TEST(EgomotionCsv, PosesAndVelocitiesFromTheRows) {
  CsvFile f(std::string(kHeader) + "# a yaw ramp at 0.5 rad/s and a climb at 0.1 m/s\n0,0,0,0,0,0,0\n1,0,0,0.1,0,0,0.5\n2,0,0,0.2,0,0,1.0\n");
  const auto src = gaze::load_base_motion_csv(f.path());
  const BaseMotion m = src->at(1.5);
  EXPECT_NEAR(std::atan2(m.R_wb(1, 0), m.R_wb(0, 0)), 0.75, 1e-9);
  EXPECT_NEAR(m.p_wb_m.z(), 0.15, 1e-12);
  EXPECT_NEAR(m.omega_w_radps.z(), 0.5, 1e-9);
  EXPECT_NEAR(m.v_w_mps.z(), 0.1, 1e-12);
  EXPECT_EQ(src->at(5.0).omega_w_radps.norm(), 0.0);  // held after the last row
  CsvFile g(std::string(kHeader) + "0,0,0,0,0.1,0.2,0.3\n1,0,0,0,0.1,0.2,0.3\n");
  const Eigen::Matrix3d R = gaze::load_base_motion_csv(g.path())->at(0.0).R_wb;
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()))
                                       .toRotationMatrix();
  EXPECT_LT((R - expected).norm(), 1e-12);
}

BaseMotion sample(double t, uint64_t seq = 0) {
  BaseMotion b = gaze::make_torso_yaw_motion()->at(t);
  b.seq = seq;
  return b;
}

// Bad input at the gate: each kind refused with its own reason and counted,
// nothing of it kept. Catches a gate that lets NaN, a scaled or mirrored
// rotation, an absurd rate, or a stamp going back into the compensation.
TEST(EgomotionGate, RefusesAndCountsBadSamples) {
  gaze::EgomotionParams p;
  gaze::BaseMotionGate g(p);
  EXPECT_EQ(g.offer(sample(1.0, 1), 1.005), BaseMotionVerdict::kAccepted);
  BaseMotion bad = sample(1.01);
  bad.omega_w_radps.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(g.offer(bad, 1.015), BaseMotionVerdict::kNotFinite);
  bad = sample(1.01);
  bad.R_wb *= 1.01;
  EXPECT_EQ(g.offer(bad, 1.015), BaseMotionVerdict::kNotOrthonormal);
  bad = sample(1.01);
  bad.R_wb.col(0) *= -1.0;  // a reflection: orthogonal, det -1
  EXPECT_EQ(g.offer(bad, 1.015), BaseMotionVerdict::kNotOrthonormal);
  bad = sample(1.01);
  bad.omega_w_radps = Eigen::Vector3d(0.0, 0.0, 11.0);
  EXPECT_EQ(g.offer(bad, 1.015), BaseMotionVerdict::kRateTooHigh);
  bad = sample(1.01);
  bad.v_w_mps = Eigen::Vector3d(6.0, 0.0, 0.0);
  EXPECT_EQ(g.offer(bad, 1.015), BaseMotionVerdict::kSpeedTooHigh);
  EXPECT_EQ(g.offer(sample(0.99), 1.015), BaseMotionVerdict::kStampBack);
  EXPECT_EQ(g.offer(sample(1.0), 1.015), BaseMotionVerdict::kDuplicate);
  EXPECT_EQ(g.offer(sample(1.5), 1.015), BaseMotionVerdict::kFuture);
  EXPECT_EQ(g.offer(sample(1.01, 2), 1.015), BaseMotionVerdict::kAccepted);
  const gaze::BaseMotionCounters& c = g.counters();
  EXPECT_EQ(c.accepted(), 2U);
  EXPECT_EQ(c.rejected(), 8U);
  EXPECT_EQ(c.count(BaseMotionVerdict::kNotOrthonormal), 2U);
  EXPECT_EQ(c.count(BaseMotionVerdict::kStampBack), 1U);
  // Between the two accepted samples: their interpolation, no trace of the bad ones.
  BaseMotion at;
  g.pose_at(1.005, at);
  EXPECT_TRUE(at.R_wb.allFinite());
  EXPECT_LT((at.R_wb - sample(1.005).R_wb).norm(), 1e-5);
  EXPECT_TRUE(g.fresh(1.06));
  EXPECT_FALSE(g.fresh(1.066));  // max_age_s 0.05 after the arrival at 1.015
}

gaze::GazeConfig shipped() { return gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml"); }

// A stream that stops: the controller falls back to no compensation (status
// STALE, an EGOMOTION_LOST event, counted), keeps commanding finite
// velocities within the limits, and compensates again when the stream comes
// back (EGOMOTION_RESUMED) after a re-acquisition of at most one frame.
// Catches a controller that keeps extrapolating a stale base, never falls
// back, never comes back, or does not track again after the resumption.
TEST(EgomotionController, StoppedStreamFallsBackAndResumes) {
  gaze::GazeConfig c = shipped();
  gaze::apply_variant(gaze::Variant::kFull, c.controller);
  gaze::GazeController ctl(*c.head, c.controller);
  const auto base = gaze::make_torso_yaw_motion();
  const Eigen::Vector3d target_w(1.1, 0.2, 0.25);
  gaze::CycleInput in;
  in.q_rad = c.head->centre();
  const double T = c.controller.control.period_s;
  double next_frame = 0.007, next_imu = 0.0;
  uint64_t seq = 0;
  int lost = 0, resumed = 0, stale_cycles = 0, waiting_cycles = 0;
  for (int k = 0; k < 400; ++k) {  // 12 s
    const double t = k * T;
    while (next_imu <= t) {
      if (!(next_imu > 4.0 && next_imu < 6.0)) ctl.add_base_motion(base->at(next_imu), t);  // the injected outage
      next_imu += 0.005;
    }
    while (next_frame + 0.04 <= t) {
      gaze::Measurement m;
      m.capture_time_s = next_frame;
      m.seq = ++seq;
      m.p_m = gaze::to_base(base->at(next_frame), target_w);
      ctl.add_measurement(m, t);
      next_frame += 0.05;
    }
    in.t_s = t;
    const gaze::CycleOutput& out = ctl.step(in);
    ASSERT_TRUE(out.qd_cmd_radps.allFinite()) << "t " << t;
    for (int i = 0; i < c.head->dof(); ++i) {
      ASSERT_LE(std::abs(out.qd_cmd_radps[i]), c.head->joint(i).qd_max_radps + 1e-9) << "joint " << i << " t " << t;
    }
    if (t > 4.1 && t < 5.9) {
      EXPECT_EQ(out.egomotion, EgomotionState::kStale) << "t " << t;
      ++stale_cycles;
    }
    if ((t > 1.0 && t < 3.9) || t > 6.1) {
      EXPECT_EQ(out.egomotion, EgomotionState::kCompensating) << "t " << t;
    }
    // The fallback does not interrupt the tracking; at the resumption the
    // filters restart: WAITING (a zero command) for at most one frame plus
    // its latency.
    if (t > 0.5 && out.status != gaze::GazeStatus::kTracking) {
      EXPECT_EQ(out.status, gaze::GazeStatus::kWaitingForTarget) << "t " << t;
      EXPECT_EQ(out.qd_cmd_radps.norm(), 0.0) << "t " << t;
      ++waiting_cycles;
    }
    gaze::GazeEvent e;
    while (ctl.events().pop(e)) {
      lost += e.type == gaze::GazeEventType::kEgomotionLost ? 1 : 0;
      resumed += e.type == gaze::GazeEventType::kEgomotionResumed ? 1 : 0;
    }
    in.q_rad += out.qd_cmd_radps * T;
  }
  EXPECT_GT(stale_cycles, 50);
  EXPECT_LE(waiting_cycles, 3);  // 90 ms at 30 ms
  EXPECT_EQ(lost, 1);
  EXPECT_EQ(resumed, 2);  // first samples, then back after the outage
  EXPECT_EQ(ctl.egomotion_fallbacks(), 1U);
  EXPECT_STREQ(gaze::to_string(EgomotionState::kStale), "STALE");
}

// With compensation off the controller ignores base motion entirely.
// Catches egomotion.compensation: false not being honoured.
TEST(EgomotionController, CompensationOffIgnoresBaseMotion) {
  gaze::GazeConfig c = shipped();
  c.controller.egomotion.compensation = false;
  gaze::GazeController ctl(*c.head, c.controller);
  EXPECT_EQ(ctl.add_base_motion(sample(0.0), 0.001), BaseMotionVerdict::kDisabled);
  gaze::CycleInput in;
  in.q_rad = c.head->centre();
  in.t_s = 0.01;
  EXPECT_EQ(ctl.step(in).egomotion, EgomotionState::kOff);
  EXPECT_EQ(ctl.base_motion_counters().accepted(), 0U);
}

gaze::SimSummary run(const std::string& trajectory, const std::string& base, bool compensation, double duration_s = 0.0,
                     const gaze::SimImuParams* imu = nullptr) {
  gaze::GazeConfig c = shipped();
  gaze::apply_variant(gaze::Variant::kFull, c.controller);
  c.camera.seed = 1;
  c.sim.duration_s = duration_s;
  c.controller.egomotion.compensation = compensation;
  const auto traj = gaze::make_trajectory(trajectory, c);
  gaze::ClosedLoopSim sim(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
  std::unique_ptr<gaze::BaseMotionSource> src;
  if (!base.empty()) {
    src = gaze::make_base_motion(base);
    sim.set_base_motion(*src, imu != nullptr ? *imu : c.sim_imu);
  }
  return sim.run("full");
}

// The goal: a static target while the torso yaws +-20 deg at 0.5 Hz:
// at least 5 times lower rms with compensation on. Catches: the compensation
// sign flipped (scripts/mutation-checks.sh EGOMOTION_SIGN: on 2.4 deg rms, worse than
// off... see docs/MUTATIONS.md), observations mapped with the pose at
// arrival instead of capture, the feedforward left without the base's part.
TEST(EgomotionClosedLoop, StaticTargetTorsoYawFiveTimesLowerRms) {
  const gaze::SimSummary on = run("static", "torso-yaw", true, 20.0);
  const gaze::SimSummary off = run("static", "torso-yaw", false, 20.0);
  std::printf("static, torso-yaw: on %.2f / %.2f / %.2f, off %.2f / %.2f / %.2f deg (rms / p95 / max)\n",
              on.pointing_error_deg.rms, on.pointing_error_deg.p95, on.pointing_error_deg.max, off.pointing_error_deg.rms,
              off.pointing_error_deg.p95, off.pointing_error_deg.max);
  EXPECT_GE(off.pointing_error_deg.rms, 5.0 * on.pointing_error_deg.rms);
  EXPECT_TRUE(on.base_moving && on.egomotion_compensation);
  EXPECT_DOUBLE_EQ(on.compensating_fraction, 1.0);
  EXPECT_EQ(on.base_samples_rejected, 0U);
  EXPECT_EQ(on.joint_limit_violations, 0);
  EXPECT_EQ(on.velocity_limit_violations, 0);
  EXPECT_EQ(off.base_samples_accepted, 0U);
}

// Walking: bobbing 4 cm at 2 Hz and rolling +-3 deg at 1 Hz. Catches a
// compensation of the rotation only (the bobbing is a translation of B).
TEST(EgomotionClosedLoop, StaticTargetWalkFiveTimesLowerRms) {
  const gaze::SimSummary on = run("static", "walk", true, 20.0);
  const gaze::SimSummary off = run("static", "walk", false, 20.0);
  std::printf("static, walk: on %.2f / %.2f / %.2f, off %.2f / %.2f / %.2f deg\n", on.pointing_error_deg.rms,
              on.pointing_error_deg.p95, on.pointing_error_deg.max, off.pointing_error_deg.rms, off.pointing_error_deg.p95,
              off.pointing_error_deg.max);
  EXPECT_GE(off.pointing_error_deg.rms, 5.0 * on.pointing_error_deg.rms);
}

// The paper's trajectory on a moving base: compensation lowers the rms
// (the peaks come where the eyes reach their pan limits: docs/QUALITY.md).
// Catches the compensation making a moving target worse.
TEST(EgomotionClosedLoop, PaperTrajectoryWithBaseMotionOnBeatsOff) {
  for (const char* base : {"torso-yaw", "walk"}) {
    const gaze::SimSummary on = run("paper", base, true);
    const gaze::SimSummary off = run("paper", base, false);
    std::printf("paper, %s: on %.2f / %.2f / %.2f, off %.2f / %.2f / %.2f deg\n", base, on.pointing_error_deg.rms,
                on.pointing_error_deg.p95, on.pointing_error_deg.max, off.pointing_error_deg.rms, off.pointing_error_deg.p95,
                off.pointing_error_deg.max);
    EXPECT_LT(on.pointing_error_deg.rms, 0.85 * off.pointing_error_deg.rms) << base;
    EXPECT_EQ(on.velocity_limit_violations, 0) << base;
  }
}

// A base at rest, reported: the same tracking as no base motion at all (to
// rounding). Catches a mapping W <-> B or a feedforward that is wrong even
// when the base does not move (an extra offset, a lead that moves a still base).
TEST(EgomotionClosedLoop, BaseAtRestTracksAsWithoutBase) {
  gaze::WalkParams still;
  still.bob_m = still.roll_rad = still.surge_m = 0.0;
  gaze::GazeConfig c = shipped();
  gaze::apply_variant(gaze::Variant::kFull, c.controller);
  c.camera.seed = 1;
  const auto traj = gaze::make_trajectory("paper", c);
  gaze::ClosedLoopSim plain(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
  const gaze::SimSummary a = plain.run("full");
  gaze::ClosedLoopSim moving(*c.head, c.controller, c.sim_head, c.camera, *traj, c.sim);
  const auto rest = gaze::make_walk_motion(still);
  moving.set_base_motion(*rest, c.sim_imu);
  const gaze::SimSummary b = moving.run("full");
  EXPECT_NEAR(a.pointing_error_deg.rms, b.pointing_error_deg.rms, 0.02);
  EXPECT_NEAR(a.pointing_error_deg.max, b.pointing_error_deg.max, 0.3);
  EXPECT_TRUE(b.target_stopped);  // the target's own stop is judged in W
}

// The stream stops for 2 s in the closed loop: one fallback, events, no
// limit hit, and the error while stale no worse than without compensation.
// Catches an unsafe command at the fallback or the resumption.
TEST(EgomotionClosedLoop, StreamOutageFallsBackSafely) {
  gaze::GazeConfig c = shipped();
  gaze::SimImuParams imu = c.sim_imu;
  imu.outage_from_s = 6.0;
  imu.outage_to_s = 8.0;
  const gaze::SimSummary s = run("static", "torso-yaw", true, 14.0, &imu);
  const gaze::SimSummary off = run("static", "torso-yaw", false, 14.0);
  EXPECT_EQ(s.egomotion_fallbacks, 1U);
  EXPECT_EQ(s.joint_limit_violations, 0);
  EXPECT_EQ(s.velocity_limit_violations, 0);
  EXPECT_LT(s.compensating_fraction, 0.9);
  EXPECT_GT(s.compensating_fraction, 0.7);
  EXPECT_LT(s.pointing_error_deg.max, off.pointing_error_deg.max + 1.0);
  // The fallback hands the base's motion at its newest sample to the filters
  // as target velocity (and the steady model's share to the manoeuvring
  // one): peak 4.03 deg at 6.18 s, max 4.07 over the run, against 6.78 with
  // no hand-over (5.30 with the velocity alone), the filter finding the
  // apparent motion again over the next frames; uncompensated 4.83.
  EXPECT_LT(s.pointing_error_deg.max, 4.8);
  int lost = 0, resumed = 0;
  for (const gaze::GazeEvent& e : s.events) {
    lost += e.type == gaze::GazeEventType::kEgomotionLost ? 1 : 0;
    resumed += e.type == gaze::GazeEventType::kEgomotionResumed ? 1 : 0;
  }
  EXPECT_EQ(lost, 1);
  EXPECT_EQ(resumed, 2);
  std::printf("outage 6-8 s: %.2f / %.2f / %.2f deg, off %.2f / %.2f / %.2f\n", s.pointing_error_deg.rms, s.pointing_error_deg.p95,
              s.pointing_error_deg.max, off.pointing_error_deg.rms, off.pointing_error_deg.p95, off.pointing_error_deg.max);
}

// IMU noise and delay cost a little, not the compensation.
TEST(EgomotionClosedLoop, ImuNoiseAndDelayKeepMostOfTheGain) {
  gaze::GazeConfig c = shipped();
  gaze::SimImuParams imu = c.sim_imu;
  imu.delay_s = 0.005;
  imu.gyro_noise_radps = 0.01;
  imu.orientation_noise_rad = 0.002;
  const gaze::SimSummary noisy = run("static", "torso-yaw", true, 20.0, &imu);
  const gaze::SimSummary off = run("static", "torso-yaw", false, 20.0);
  std::printf("static, torso-yaw, IMU noise 0.01 rad/s + 0.002 rad, 5 ms: on %.2f / %.2f / %.2f deg\n",
              noisy.pointing_error_deg.rms, noisy.pointing_error_deg.p95, noisy.pointing_error_deg.max);
  EXPECT_GE(off.pointing_error_deg.rms, 3.0 * noisy.pointing_error_deg.rms);
}

}  // namespace

namespace {

std::string config_error(const std::string& yaml) {
  try {
    gaze::load_config_string(yaml, "test.yaml", std::string(GAZE_SOURCE_DIR) + "/config");
  } catch (const gaze::ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << yaml;
  return "";
}

// The keys are validated at start-up in the project's style. Catches a key
// read without a range, or a typo that is silently ignored.
TEST(EgomotionConfig, KeysValidatedWithFileKeyAndRange) {
  EXPECT_NE(config_error("egomotion:\n  max_age_s: 0\n").find("test.yaml: egomotion.max_age_s: expected a number in"),
            std::string::npos);
  EXPECT_NE(config_error("egomotion:\n  max_rate_rad_s: -1\n").find("egomotion.max_rate_rad_s: expected a number in"),
            std::string::npos);
  EXPECT_NE(config_error("egomotion:\n  compensation: maybe\n").find("egomotion.compensation: expected true or false"),
            std::string::npos);
  EXPECT_NE(config_error("egomotion:\n  compensate: true\n").find("egomotion.compensate: unknown key"), std::string::npos);
  EXPECT_NE(config_error("sim_imu:\n  delay_s: 2\n").find("sim_imu.delay_s: expected a number in"), std::string::npos);
  const gaze::GazeConfig c = gaze::load_config_string("egomotion:\n  compensation: false\n  max_age_s: 0.1\nsim_imu:\n  gyro_noise_radps: 0.02\n",
                                                      "test.yaml", std::string(GAZE_SOURCE_DIR) + "/config");
  EXPECT_FALSE(c.controller.egomotion.compensation);
  EXPECT_DOUBLE_EQ(c.controller.egomotion.max_age_s, 0.1);
  EXPECT_DOUBLE_EQ(c.sim_imu.gyro_noise_radps, 0.02);
  // The shipped file: compensation on by default.
  EXPECT_TRUE(shipped().controller.egomotion.compensation);
}

}  // namespace
