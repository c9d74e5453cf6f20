// The stereo front end across the services (issue 20; docs/VISION.md):
// deploy/launch.sh --camera render runs the whole system with the vision
// gateway rendering the target as a red ball into both cameras' images,
// posed from the head's joint state at each exposure instant, then finding it
// by colour and triangulating it. On DDS domain 73, each run bounded in time,
// every process checked gone.
//
// Judged against the true target (gaze/target_truth, the trajectory itself,
// recorded by the monitor), not against what the vision gateway says.
//
// Catches: cameras posed without the head's motion (points that move with the
// head: the loop chases itself), a triangulation in the wrong frame or scale,
// stamps that are not the exposure (a lagging loop), a stalled camera that
// is not reported or after which tracking does not come back.
#include "support/launcher.hpp"
#include "support/process.hpp"
#include "support/recording_db.hpp"

#include "gaze/config.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_renderer.hpp"

#include <opencv2/imgcodecs.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

namespace {

using namespace std::chrono_literals;
using gaze::testing::launch;
using gaze::testing::LaunchResult;
using gaze::testing::ProcessGroup;
using gaze::testing::RecordingDb;

constexpr int kDomain = 73;

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  if (!f) return nlohmann::json();
  return nlohmann::json::parse(f);
}

std::vector<std::string> render_args(const std::string& out) {
  return {"--camera", "render", "--out", out, "--overwrite", "--domain", std::to_string(kDomain), "--no-realtime",
          "--prometheus", "off", "--web", "off"};
}

class StereoSystem : public ::testing::Test {
 protected:
  void SetUp() override {
    gaze::testing::use_loopback_domain(kDomain);
    dir_ = std::string(GAZE_BINARY_DIR) + "/stereo_system_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    EXPECT_TRUE(gaze::testing::wait_none_left(kDomain, 5000ms).empty()) << "the launcher left processes behind";
  }
  std::string dir_;
};

// The paper's trajectory (Sect. IV) through pixels: the pointing error against
// the true target stays within what the 3-D noise camera gives (in-process
// reference, 1.4-1.7 deg rms), every frame gives a point, and no frame waits
// for a joint state.
TEST_F(StereoSystem, TheRenderedLoopTracksThePaperTrajectory) {
  const LaunchResult r = launch(render_args(dir_ + "/run"), dir_ + "/launch.log", 150s);
  ASSERT_EQ(r.status, 0) << r.log;
  const nlohmann::json j = read_json(dir_ + "/run/summary.json");
  ASSERT_TRUE(j["pointing_error_deg"]["rms"].is_number()) << r.log;
  const double rms = j["pointing_error_deg"]["rms"], max = j["pointing_error_deg"]["max"];
  EXPECT_LT(rms, 2.0) << r.log;
  EXPECT_LT(max, 8.0) << r.log;
  EXPECT_EQ(j["joint_limit_violations"], 0);
  EXPECT_EQ(j["velocity_limit_violations"], 0);
  // The recorded observations against the truth at their capture instants:
  // the triangulated points are where the ball was (B, metres).
  RecordingDb db(dir_ + "/run/recording.sqlite");
  ASSERT_TRUE(db.ok());
  const auto err = db.rows(
      "SELECT AVG(d), MAX(d), COUNT(*) FROM (SELECT sqrt((o.x_m - t.x_m) * (o.x_m - t.x_m) + (o.y_m - t.y_m) * "
      "(o.y_m - t.y_m) + (o.z_m - t.z_m) * (o.z_m - t.z_m)) AS d FROM observations o JOIN truth t ON t.id = (SELECT "
      "id FROM truth WHERE stamp_ns <= o.capture_time_ns ORDER BY stamp_ns DESC LIMIT 1))");
  ASSERT_EQ(err.size(), 1U);
  // 544 frames in the 27.2 s run (one every 50 ms, each with the ball in
  // view); a frame is lost only when the joint state around its exposure
  // has a gap beyond stereo.joint_state_max_gap_s (50 ms: a stall of the
  // servo gateway or of this machine).
  EXPECT_GE(err[0][2], 530) << "observations matched with the truth (of 544 frames)";
  // Measured 3.7 mm mean, 14 mm max (stereo depth noise at 1.1-1.7 m); the
  // cameras posed at the newest joint state instead of the exposure's (40 ms
  // later, the head turning at up to 1.8 rad/s: POSE_AT_NEWEST) are off by cm.
  EXPECT_LT(err[0][0], 0.008) << "mean distance of the triangulated point from the true target [m]";
  EXPECT_LT(err[0][1], 0.040) << "max distance [m]";
  const std::string vg = ProcessGroup::read_file(dir_ + "/run/logs/vision_gateway.log");
  EXPECT_NE(vg.find("render 1 ball(s)"), std::string::npos) << vg;
  // The monitor saw the camera's end in its last health state (", stopped"
  // survives the 63-character field), not only the launcher's signal (it
  // then counted the shutdown's deadline misses as the run's: 21-41).
  const auto meta = db.rows("SELECT COUNT(*) FROM meta WHERE key = 'run_end_ns'");
  ASSERT_EQ(meta.size(), 1U);
  EXPECT_EQ(meta[0][0], 1) << "the recording has no run_end_ns: the vision gateway's end was not seen";
}

// Two image folders of a fixed stereo rig (--camera camera --fixed-cameras),
// as a user with recorded cameras runs it: a red ball 13 deg off the head's
// initial gaze, rendered by the test into 120 PNG pairs (6 s at 20 Hz). The
// head turns to it: its pointing direction from the recorded joint angles
// (forward kinematics here, not the controller's report) ends on the ball.
TEST_F(StereoSystem, FoldersOfAFixedRigSteerTheHeadOntoTheBall) {
  const gaze::GazeConfig config = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
  const gaze::StereoRig rig(*config.head, config.stereo.cal);
  const gaze::VecJ q0 = config.sim_head.q_initial_rad;
  gaze::KinematicsData k;
  gaze::forward_kinematics(*config.head, q0, k);
  const Eigen::Vector3d ball = k.T_base_cam * Eigen::Vector3d(1.2, 0.25, 0.1);
  const double initial_deg = gaze::angle_between(k.n, ball - k.p_m) * 180.0 / M_PI;
  gaze::vision::StereoRenderer renderer(config.stereo.cal, gaze::vision::RenderParams{});
  gaze::vision::RenderInstant in;
  rig.poses(q0, k, in.poses);
  in.n_balls = 1;
  in.balls[0].centre_m = ball;
  in.balls[0].radius_m = config.stereo.ball_radius_m;
  cv::Mat l, r;
  for (const char* side : {"left", "right"}) std::filesystem::create_directories(dir_ + "/" + side);
  for (int i = 0; i < 120; ++i) {
    ASSERT_TRUE(renderer.render(&in, 1, l, r));
    char name[32];
    std::snprintf(name, sizeof name, "/frame_%04d.png", i);
    ASSERT_TRUE(cv::imwrite(dir_ + "/left" + name, l));
    ASSERT_TRUE(cv::imwrite(dir_ + "/right" + name, r));
  }
  std::vector<std::string> args = {"--camera", "camera", "--left", dir_ + "/left", "--right", dir_ + "/right",
                                   "--fixed-cameras", "--duration", "7", "--out", dir_ + "/run", "--overwrite",
                                   "--domain", std::to_string(kDomain), "--no-realtime", "--prometheus", "off",
                                   "--web", "off"};
  const LaunchResult res = launch(args, dir_ + "/launch.log", 120s);
  ASSERT_EQ(res.status, 0) << res.log;
  RecordingDb db(dir_ + "/run/recording.sqlite");
  ASSERT_TRUE(db.ok());
  const auto obs = db.rows("SELECT COUNT(*), AVG(x_m), AVG(y_m), AVG(z_m), MIN(capture_time_ns), MIN(source), "
                           "MAX(source) FROM observations");
  ASSERT_EQ(obs.size(), 1U);
  EXPECT_GE(obs[0][0], 110) << "observations of the 120 pairs";
  EXPECT_EQ(obs[0][5], 3) << "SOURCE_CAMERA";
  EXPECT_EQ(obs[0][6], 3);
  EXPECT_LT((Eigen::Vector3d(obs[0][1], obs[0][2], obs[0][3]) - ball).norm(), 0.01) << "mean observed point vs the ball";
  // 3 to 5.5 s after the first frame: the head on the ball.
  const int64_t t0 = static_cast<int64_t>(obs[0][4]);
  std::string cols;
  for (int j = 1; j <= config.head->dof(); ++j) cols += (j > 1 ? ", q" : "q") + std::to_string(j) + "_rad";
  const auto cyc = db.rows("SELECT " + cols + " FROM cycles WHERE cycle_time_ns > " + std::to_string(t0 + 3000000000LL) +
                           " AND cycle_time_ns < " + std::to_string(t0 + 5500000000LL));
  ASSERT_GE(cyc.size(), 60U) << res.log;
  double worst_deg = 0.0;
  for (const auto& row : cyc) {
    gaze::VecJ q(config.head->dof());
    for (int j = 0; j < q.size(); ++j) q[j] = row[static_cast<size_t>(j)];
    gaze::forward_kinematics(*config.head, q, k);
    worst_deg = std::max(worst_deg, gaze::angle_between(k.n, ball - k.p_m) * 180.0 / M_PI);
  }
  EXPECT_GT(initial_deg, 10.0);
  EXPECT_LT(worst_deg, 1.0) << "the head's pointing error 3-5.5 s after the first frame (from " << initial_deg << " deg)";
}

// A camera that stalls for 2 s (--camera-stall 6:2): the gateway reports it,
// no observation is published in the window, the controller coasts then
// reports TARGET_LOST, and tracks again within 0.5 s of the frames' return.
TEST_F(StereoSystem, AStalledCameraCoastsLosesTheTargetAndTracksAgain) {
  std::vector<std::string> args = render_args(dir_ + "/run");
  args.insert(args.end(), {"--camera-stall", "6:2", "--duration", "13"});
  const LaunchResult r = launch(args, dir_ + "/launch.log", 120s);
  ASSERT_EQ(r.status, 0) << r.log;
  RecordingDb db(dir_ + "/run/recording.sqlite");
  ASSERT_TRUE(db.ok());
  // The gap in the observations' capture stamps: the stall (2 s) plus one
  // frame, and the frames after it in which the ball, which went on moving
  // (up to 2 m/s) while the head held its gaze, is outside both images (seen:
  // 2 frames, 0.1 s).
  const auto gap = db.rows(
      "SELECT a.capture_time_ns, b.capture_time_ns FROM observations a JOIN observations b ON b.id = a.id + 1 "
      "ORDER BY b.capture_time_ns - a.capture_time_ns DESC LIMIT 1");
  ASSERT_EQ(gap.size(), 1U);
  const double t0 = gap[0][0], t1 = gap[0][1];
  EXPECT_GE((t1 - t0) * 1e-9, 2.0) << "the longest gap between observations [s]";
  EXPECT_LE((t1 - t0) * 1e-9, 2.5) << "the longest gap between observations [s]";
  // The controller's status over the gap, in cycle order.
  const auto coast = db.rows("SELECT MIN(cycle_time_ns) FROM cycles WHERE status_name = 'COASTING' AND cycle_time_ns > " +
                             std::to_string(static_cast<int64_t>(t0)));
  const auto lost = db.rows("SELECT MIN(cycle_time_ns) FROM cycles WHERE status_name = 'TARGET_LOST' AND cycle_time_ns > " +
                            std::to_string(static_cast<int64_t>(t0)));
  const auto back = db.rows("SELECT MIN(cycle_time_ns) FROM cycles WHERE status_name = 'TRACKING' AND cycle_time_ns > " +
                            std::to_string(static_cast<int64_t>(t1)));
  ASSERT_TRUE(std::isfinite(coast[0][0]) && std::isfinite(lost[0][0]) && std::isfinite(back[0][0])) << r.log;
  EXPECT_LT(coast[0][0], lost[0][0]);
  EXPECT_LT(lost[0][0], t1) << "TARGET_LOST during the stall";
  EXPECT_LT((back[0][0] - t1) * 1e-9, 0.5) << "TRACKING again after the frames return [s]";
  // Tracking is good again 2 s after the return (the true target).
  const auto after = db.rows("SELECT MAX(pointing_error_deg) FROM cycles WHERE cycle_time_ns > " +
                             std::to_string(static_cast<int64_t>(t1 + 2e9)) + " AND cycle_time_ns < " +
                             std::to_string(static_cast<int64_t>(t1 + 4e9)));
  ASSERT_EQ(after.size(), 1U);
  EXPECT_LT(after[0][0], 4.0) << "pointing error 2-4 s after the frames return [deg]";
  const std::string vg = ProcessGroup::read_file(dir_ + "/run/logs/vision_gateway.log");
  EXPECT_NE(vg.find("cameras silent"), std::string::npos) << "the gateway did not report the stall: " << vg;
  EXPECT_NE(vg.find("frames again"), std::string::npos) << vg;
}

// ARMAR-III's wide-angle pair (docs/VISION.md "The wide-angle pair"): the
// ball, held straight ahead, jumps 50 deg to the left at 1.4 m, outside the
// narrow cameras' field (32.6 deg half-width). With --wide the wide pair sees
// it in the next frame, the head turns to it, and the narrow pair takes it
// over; without, nothing sees it and the head never turns. Judged from the
// recording against the true ball: the head's pointing direction from the
// recorded joint angles (forward kinematics here), the observations' sources.
class WidePairAcquisition : public StereoSystem {
 protected:
  struct Run {
    double jump_ns = NAN;        ///< the true ball's jump (truth)
    double first_wide_s = NAN;   ///< first wide-pair observation after it (capture stamp)
    double first_narrow_s = NAN; ///< first narrow-pair observation after it
    double on_target_s = NAN;    ///< first cycle with the pointing error below 2 deg
    double settled_deg = NAN;    ///< worst pointing error 3-4 s after the jump
    double wide_err_m = NAN, narrow_err_m = NAN;  ///< mean distance of the observations from the ball, after the jump
    std::string log;
  };
  Run run(bool wide) {
    const gaze::GazeConfig config = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
    gaze::KinematicsData k;
    gaze::forward_kinematics(*config.head, config.sim_head.q_initial_rad, k);
    const Eigen::Vector3d front = k.T_base_cam * Eigen::Vector3d(1.4, 0.0, 0.0);
    const double a = 50.0 * M_PI / 180.0;
    const Eigen::Vector3d side = k.T_base_cam * Eigen::Vector3d(1.4 * std::cos(a), 1.4 * std::sin(a), 0.0);
    const std::string csv = dir_ + (wide ? "/jump_wide.csv" : "/jump_narrow.csv");
    {
      std::ofstream f(csv);
      f << "t,x,y,z\n";
      f << "0," << front.x() << "," << front.y() << "," << front.z() << "\n";
      f << "3.0," << front.x() << "," << front.y() << "," << front.z() << "\n";
      f << "3.001," << side.x() << "," << side.y() << "," << side.z() << "\n";
      f << "7.0," << side.x() << "," << side.y() << "," << side.z() << "\n";
    }
    const std::string out = dir_ + (wide ? "/run_wide" : "/run_narrow");
    std::vector<std::string> args = render_args(out);
    args.insert(args.end(), {"--trajectory", csv, "--duration", "9.5"});
    if (wide) args.push_back("--wide");
    const LaunchResult r = launch(args, dir_ + (wide ? "/launch_wide.log" : "/launch_narrow.log"), 120s);
    Run res;
    res.log = r.log;
    EXPECT_EQ(r.status, 0) << r.log;
    RecordingDb db(out + "/recording.sqlite");
    if (!db.ok()) return res;
    const auto jump = db.rows("SELECT MIN(stamp_ns) FROM truth WHERE y_m > " + std::to_string(0.5 * side.y()));
    if (jump.empty() || !std::isfinite(jump[0][0])) return res;
    res.jump_ns = jump[0][0];
    const std::string after = std::to_string(static_cast<int64_t>(res.jump_ns));
    auto first = [&](int source) {
      const auto f = db.rows("SELECT MIN(capture_time_ns) FROM observations WHERE source = " + std::to_string(source) +
                             " AND capture_time_ns >= " + after);
      return f.empty() ? NAN : (f[0][0] - res.jump_ns) * 1e-9;
    };
    auto mean_err = [&](int source) {
      const auto f = db.rows("SELECT AVG(sqrt((x_m - " + std::to_string(side.x()) + ") * (x_m - " +
                             std::to_string(side.x()) + ") + (y_m - " + std::to_string(side.y()) + ") * (y_m - " +
                             std::to_string(side.y()) + ") + (z_m - " + std::to_string(side.z()) + ") * (z_m - " +
                             std::to_string(side.z()) + "))) FROM observations WHERE source = " +
                             std::to_string(source) + " AND capture_time_ns > " + after);
      return f.empty() ? NAN : f[0][0];
    };
    res.first_wide_s = first(6);    // SOURCE_RENDER_WIDE
    res.first_narrow_s = first(4);  // SOURCE_RENDER
    res.wide_err_m = mean_err(6);
    res.narrow_err_m = mean_err(4);
    std::string cols;
    for (int j = 1; j <= config.head->dof(); ++j) cols += (j > 1 ? ", q" : "q") + std::to_string(j) + "_rad";
    const auto cyc = db.rows("SELECT cycle_time_ns, " + cols + " FROM cycles WHERE cycle_time_ns > " + after +
                             " ORDER BY cycle_time_ns");
    double worst = 0.0;
    for (const auto& row : cyc) {
      gaze::VecJ q(config.head->dof());
      for (int j = 0; j < q.size(); ++j) q[j] = row[static_cast<size_t>(j) + 1];
      gaze::forward_kinematics(*config.head, q, k);
      const double err_deg = gaze::angle_between(k.n, side - k.p_m) * 180.0 / M_PI;
      const double t_s = (row[0] - res.jump_ns) * 1e-9;
      if (std::isnan(res.on_target_s) && err_deg < 2.0) res.on_target_s = t_s;
      if (t_s > 3.0 && t_s < 4.0) worst = std::max(worst, err_deg);
    }
    res.settled_deg = worst;
    return res;
  }
};

TEST_F(WidePairAcquisition, AcquiresABallOutsideTheNarrowFieldAndHandsItOver) {
  const Run w = run(true);
  ASSERT_TRUE(std::isfinite(w.jump_ns)) << "no jump in the recorded truth: " << w.log;
  std::printf("wide pair: first wide observation %.3f s after the jump, head within 2 deg at %.3f s, first narrow "
              "observation %.3f s; 3-4 s after: %.2f deg; observation error wide %.1f mm, narrow %.1f mm\n",
              w.first_wide_s, w.on_target_s, w.first_narrow_s, w.settled_deg, w.wide_err_m * 1e3,
              w.narrow_err_m * 1e3);
  // The next frame after the jump (frames every 50 ms) is the wide pair's.
  EXPECT_LE(w.first_wide_s, 0.06) << w.log;
  EXPECT_LT(w.on_target_s, 1.5) << "the head turned onto the ball [s after the jump]";
  EXPECT_GT(w.first_narrow_s, w.first_wide_s) << "the narrow pair saw a ball outside its field";
  EXPECT_LT(w.first_narrow_s, w.on_target_s + 0.2) << "no handover to the narrow pair";
  EXPECT_LT(w.settled_deg, 1.0) << "pointing error 3-4 s after the jump [deg]";
  EXPECT_LT(w.narrow_err_m, 0.015) << "narrow pair's points [m]";
  EXPECT_LT(w.wide_err_m, 0.08) << "wide pair's points [m]";
  const std::string vg = ProcessGroup::read_file(dir_ + "/run_wide/logs/vision_gateway.log");
  EXPECT_NE(vg.find("narrow and wide pairs"), std::string::npos) << vg;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(vg, m, std::regex("wide pair: (\\d+) points, (\\d+) acquisitions, (\\d+) handovers")))
      << vg;
  EXPECT_GE(std::stoi(m[2]), 1) << m[0];
  EXPECT_GE(std::stoi(m[3]), 1) << m[0];

  // The reference: the narrow pair alone never sees it; the head stays put.
  const Run n = run(false);
  ASSERT_TRUE(std::isfinite(n.jump_ns)) << n.log;
  std::printf("narrow pair only: first observation after the jump %.3f s, 3-4 s after: %.2f deg\n", n.first_narrow_s,
              n.settled_deg);
  EXPECT_TRUE(std::isnan(n.first_narrow_s)) << "the narrow pair saw the ball 50 deg off its axis";
  EXPECT_TRUE(std::isnan(n.first_wide_s));
  EXPECT_GT(n.settled_deg, 40.0) << "the head found the ball without the wide pair";
}

}  // namespace
