// The vision gateway's stereo pipeline without DDS (docs/VISION.md "Frames"):
// the joint history that poses the cameras at the exposure instant, and the
// whole chain render -> detect -> triangulate -> B against the true ball
// centre, with the head turned, and with a joint state that does not cover
// the exposure.
//
// Catches: interpolation at the wrong instant or between the wrong samples,
// a stale joint state accepted, cameras posed at the wrong posture (the point
// lands where the ball would be seen from another head pose), a covariance
// not carried into B; with the wide-angle pair: a target outside the narrow
// field not acquired, the wide pair's point preferred to the narrow one's,
// a wide camera posed without its mount offset, a handover that makes the
// narrow cameras search the whole frame instead of where the wide pair saw it.
#include "frame_sources.hpp"
#include "joint_history.hpp"
#include "stereo_pipeline.hpp"

#include "gaze/config.hpp"
#include "gaze/vision/stereo_renderer.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <thread>
#include <unistd.h>

namespace {

using gaze::VecJ;
using gaze::vision::JointHistory;
using gaze::vision::JointLookup;

constexpr int64_t kMs = 1000000;

TEST(JointHistory, InterpolatesBetweenTheSamplesAroundTheInstant) {
  JointHistory h(2);
  VecJ q;
  EXPECT_EQ(h.at(0, 20 * kMs, q), JointLookup::kEmpty);
  for (int k = 0; k < 10; ++k) {  // q0 = k * 0.01 rad every 5 ms, velocity 2 rad/s
    const double p[2] = {0.01 * k, -0.02 * k}, v[2] = {2.0, -4.0};
    ASSERT_TRUE(h.add(1000 * kMs + k * 5 * kMs, p, v, 2));
  }
  ASSERT_EQ(h.at(1000 * kMs + 12 * kMs, 20 * kMs, q), JointLookup::kOk);  // between k = 2 and 3
  EXPECT_NEAR(q[0], 0.024, 1e-12);
  EXPECT_NEAR(q[1], -0.048, 1e-12);
  // Past the newest (k = 9 at 1045 ms) by 3 ms: advanced by its velocity.
  ASSERT_EQ(h.at(1048 * kMs, 20 * kMs, q), JointLookup::kOk);
  EXPECT_NEAR(q[0], 0.09 + 2.0 * 0.003, 1e-12);
  EXPECT_EQ(h.at(1070 * kMs, 20 * kMs, q), JointLookup::kNotYet) << "25 ms past the newest sample";
  EXPECT_EQ(h.at(900 * kMs, 20 * kMs, q), JointLookup::kTooOld) << "before the history";
  const double p[2] = {0, 0};
  EXPECT_FALSE(h.add(1045 * kMs, p, nullptr, 2)) << "not newer than the newest";
  EXPECT_FALSE(h.add(2000 * kMs, p, nullptr, 1)) << "fewer joints than the head";
}

TEST(JointHistory, AGapWiderThanTheLimitIsRefused) {
  JointHistory h(1);
  const double a = 0.0, b = 1.0;
  ASSERT_TRUE(h.add(0, &a, nullptr, 1));
  ASSERT_TRUE(h.add(100 * kMs, &b, nullptr, 1));  // 100 ms without joint state
  VecJ q;
  EXPECT_EQ(h.at(50 * kMs, 20 * kMs, q), JointLookup::kTooOld);
  ASSERT_EQ(h.at(50 * kMs, 60 * kMs, q), JointLookup::kOk);
  EXPECT_NEAR(q[0], 0.5, 1e-12);
}

// A servo computer whose clock steps back (or a restarted gateway with an
// older clock): a small step back is an out-of-order sample, refused; one of
// more than 0.5 s restarts the history, else every frame would be refused
// until the clock caught up.
TEST(JointHistory, AClockStepBackRestartsTheHistory) {
  JointHistory h(1);
  const double a = 1.0, b = 2.0, c = 3.0;
  ASSERT_TRUE(h.add(10000 * kMs, &a, nullptr, 1));
  EXPECT_FALSE(h.add(10000 * kMs - 100 * kMs, &b, nullptr, 1)) << "100 ms back: out of order";
  EXPECT_EQ(h.size(), 1);
  ASSERT_TRUE(h.add(10000 * kMs - 3000 * kMs, &b, nullptr, 1)) << "3 s back: a clock step";
  EXPECT_EQ(h.size(), 1);
  ASSERT_TRUE(h.add(10000 * kMs - 2995 * kMs, &c, nullptr, 1));
  VecJ q;
  ASSERT_EQ(h.at(10000 * kMs - 2997 * kMs, 20 * kMs, q), JointLookup::kOk);
  EXPECT_NEAR(q[0], 2.6, 1e-12);  // 3 ms of 5 between 2 and 3
  EXPECT_EQ(h.at(10000 * kMs, 20 * kMs, q), JointLookup::kNotYet) << "the old time line is gone";
}

TEST(JointHistory, KeepsTheNewestWhenFull) {
  JointHistory h(1);
  for (int k = 0; k < JointHistory::kCapacity + 100; ++k) {
    const double p = k;
    ASSERT_TRUE(h.add(k * 5 * kMs, &p, nullptr, 1));
  }
  EXPECT_EQ(h.size(), JointHistory::kCapacity);
  VecJ q;
  EXPECT_EQ(h.at(50 * 5 * kMs, 20 * kMs, q), JointLookup::kTooOld) << "overwritten";
  ASSERT_EQ(h.at((JointHistory::kCapacity + 50) * 5 * kMs + 2 * kMs, 20 * kMs, q), JointLookup::kOk);
  EXPECT_NEAR(q[0], JointHistory::kCapacity + 50 + 0.4, 1e-9);
}

class StereoPipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    config_ = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
    rig_ = std::make_unique<gaze::StereoRig>(*config_.head, config_.stereo.cal);
    history_ = std::make_unique<JointHistory>(config_.head->dof());
  }
  /// A pair of the red ball at p_b (B) seen with the head at q.
  gaze::vision::StereoFrame render(const VecJ& q, const Eigen::Vector3d& p_b, int64_t stamp_ns) {
    gaze::vision::RenderParams rp;
    rp.noise_sigma_dn = 2.0;
    gaze::vision::StereoRenderer r(config_.stereo.cal, rp);
    gaze::vision::RenderInstant in;
    gaze::KinematicsData k;
    rig_->poses(q, k, in.poses);
    in.n_balls = 1;
    in.balls[0].centre_m = p_b;
    in.balls[0].radius_m = 0.03;
    gaze::vision::StereoFrame f;
    EXPECT_TRUE(r.render(&in, 1, f.left, f.right));
    f.exposure_mid_ns = stamp_ns;
    f.seq = 1;
    return f;
  }
  /// The same with the wide-angle pair (stereo.wide's built-in calibration
  /// and offset), exposed at the same instant.
  gaze::vision::StereoFrame render_both(const VecJ& q, const Eigen::Vector3d& p_b, int64_t stamp_ns) {
    gaze::vision::StereoFrame f = render(q, p_b, stamp_ns);
    gaze::vision::RenderParams rp;
    rp.noise_sigma_dn = 2.0;
    rp.seed = 7;
    gaze::vision::StereoRenderer r(config_.stereo.wide_cal, rp);
    gaze::vision::RenderInstant in;
    gaze::KinematicsData k;
    wide_rig().poses(q, k, in.poses);
    in.n_balls = 1;
    in.balls[0].centre_m = p_b;
    in.balls[0].radius_m = 0.03;
    EXPECT_TRUE(r.render(&in, 1, f.wide_left, f.wide_right));
    f.has_wide = true;
    return f;
  }
  const gaze::StereoRig& wide_rig() {
    if (!wide_rig_) {
      wide_rig_ = std::make_unique<gaze::StereoRig>(*config_.head, config_.stereo.wide_cal, config_.stereo.wide_offset_m);
    }
    return *wide_rig_;
  }
  /// A point `deg` to the left of the camera axis at q = 0, `range_m` away (B).
  Eigen::Vector3d at_azimuth(double deg, double range_m) {
    gaze::KinematicsData k;
    gaze::forward_kinematics(*config_.head, VecJ::Zero(config_.head->dof()), k);
    const double a = deg * M_PI / 180.0;
    return k.T_base_cam * Eigen::Vector3d(range_m * std::cos(a), range_m * std::sin(a), 0.0);
  }
  void feed(const VecJ& q, int64_t from_ns, int64_t to_ns) {
    for (int64_t t = from_ns; t <= to_ns; t += 5 * kMs) history_->add(t, q.data(), nullptr, static_cast<uint32_t>(q.size()));
  }
  gaze::GazeConfig config_;
  std::unique_ptr<gaze::StereoRig> rig_, wide_rig_;
  std::unique_ptr<JointHistory> history_;
};

TEST_F(StereoPipelineTest, ThePointInBIsTheTrueBallWithTheHeadTurned) {
  VecJ q = VecJ::Zero(config_.head->dof());
  q[0] = 0.25;  // the neck turned: the cameras look elsewhere
  q[q.size() - 1] = -0.15;
  gaze::KinematicsData k;
  gaze::forward_kinematics(*config_.head, q, k);
  // A ball 1.2 m along the camera's axis, a little off it.
  const Eigen::Vector3d p_b = k.T_base_cam * Eigen::Vector3d(1.2, 0.05, -0.03);
  feed(q, 0, 200 * kMs);
  gaze::vision::StereoPipeline pipe(config_, *rig_, *history_);
  std::array<gaze::vision::StereoObservation, gaze::vision::StereoPipeline::kMaxTargets> obs{};
  int n = 0;
  for (int i = 0; i < 3; ++i) n = pipe.process(render(q, p_b, 100 * kMs), obs);  // ROI after the first
  ASSERT_EQ(n, 1) << pipe.summary();
  const Eigen::Vector3d got(obs[0].position_m[0], obs[0].position_m[1], obs[0].position_m[2]);
  // Depth error of stereo at 1.2 m, f 500 px, b 0.093 m: z^2 / (f b) per pixel
  // of disparity = 31 mm/px; the centroid is good to ~0.1 px: ~5 mm.
  EXPECT_LT((got - p_b).norm(), 0.012) << got.transpose() << " vs " << p_b.transpose();
  // The covariance in B: its largest axis is along the line of sight.
  const Eigen::Matrix3d c = gaze::covariance_from_upper(obs[0].covariance_m2);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(c);
  const Eigen::Vector3d major = es.eigenvectors().col(2);
  const Eigen::Vector3d sight = (p_b - k.T_base_cam.translation()).normalized();
  EXPECT_GT(std::abs(major.dot(sight)), 0.98) << "the depth axis";
  EXPECT_GT(es.eigenvalues()[2], 10.0 * es.eigenvalues()[1]);
  // Posed at the wrong posture (q = 0): the point lands far from the ball.
  JointHistory wrong(config_.head->dof());
  const VecJ q0 = VecJ::Zero(config_.head->dof());
  for (int64_t t = 0; t <= 200 * kMs; t += 5 * kMs) wrong.add(t, q0.data(), nullptr, static_cast<uint32_t>(q0.size()));
  gaze::vision::StereoPipeline bad(config_, *rig_, wrong);
  ASSERT_EQ(bad.process(render(q, p_b, 100 * kMs), obs), 1);
  EXPECT_GT((Eigen::Vector3d(obs[0].position_m[0], obs[0].position_m[1], obs[0].position_m[2]) - p_b).norm(), 0.2);
}

TEST_F(StereoPipelineTest, AFrameWhoseExposureTheJointStateDoesNotCoverIsRefused) {
  const VecJ q = VecJ::Zero(config_.head->dof());
  feed(q, 0, 50 * kMs);
  gaze::KinematicsData k;
  gaze::forward_kinematics(*config_.head, q, k);
  const Eigen::Vector3d p_b = k.T_base_cam * Eigen::Vector3d(1.0, 0.0, 0.0);
  gaze::vision::StereoPipeline pipe(config_, *rig_, *history_);
  std::array<gaze::vision::StereoObservation, gaze::vision::StereoPipeline::kMaxTargets> obs{};
  EXPECT_EQ(pipe.process(render(q, p_b, 200 * kMs), obs), 0) << "150 ms after the last joint state";
  EXPECT_EQ(pipe.counters().no_joint_state, 1U);
  EXPECT_EQ(pipe.process(render(q, p_b, 40 * kMs), obs), 1) << pipe.summary();
  EXPECT_NE(pipe.summary().find("no joint state 1"), std::string::npos) << pipe.summary();
}

// The wide-angle pair (docs/VISION.md "The wide-angle pair"): a ball 45 deg
// to the left is outside the narrow cameras' field (32.6 deg half-width) and
// inside the wide ones' (59 deg): only the wide pair gives it, where it is.
// At 10 deg both see it and the narrow pair's point is the one published
// (its covariance is the smaller), the wide pair not even searched.
TEST_F(StereoPipelineTest, TheWidePairAcquiresWhatTheNarrowPairCannotSee) {
  const VecJ q = VecJ::Zero(config_.head->dof());
  feed(q, 0, 1000 * kMs);
  std::array<gaze::vision::StereoObservation, gaze::vision::StereoPipeline::kMaxTargets> obs{};
  const Eigen::Vector3d far_b = at_azimuth(45.0, 1.4);
  gaze::vision::StereoPipeline narrow_only(config_, *rig_, *history_);
  EXPECT_EQ(narrow_only.process(render_both(q, far_b, 100 * kMs), obs), 0)
      << "the narrow pair sees a ball 45 deg off its axis: " << narrow_only.summary();

  gaze::vision::StereoPipeline pipe(config_, *rig_, *history_, VecJ(), &wide_rig());
  int n = 0;
  for (int i = 0; i < 3; ++i) n = pipe.process(render_both(q, far_b, (100 + 50 * i) * kMs), obs);
  ASSERT_EQ(n, 1) << pipe.summary();
  EXPECT_TRUE(obs[0].wide);
  const Eigen::Vector3d got(obs[0].position_m[0], obs[0].position_m[1], obs[0].position_m[2]);
  // f 260 px, b 0.093 m at 1.4 m: z^2 / (f b) = 81 mm per pixel of disparity;
  // the direction is good to a fraction of a degree.
  EXPECT_LT((got - far_b).norm(), 0.06) << got.transpose() << " vs " << far_b.transpose();
  gaze::KinematicsData k;
  gaze::forward_kinematics(*config_.head, q, k);
  const Eigen::Vector3d c = k.T_base_cam.translation();
  EXPECT_LT(std::acos(std::clamp((got - c).normalized().dot((far_b - c).normalized()), -1.0, 1.0)) * 180.0 / M_PI, 0.5)
      << "direction error [deg]";
  EXPECT_EQ(pipe.counters().wide_points, 3U);
  EXPECT_EQ(pipe.counters().acquisitions, 1U);

  // Inside both fields: the narrow pair's point, more precise. With the
  // default two colour classes the wide pair looks for the green one only.
  const Eigen::Vector3d near_b = at_azimuth(10.0, 1.4);
  gaze::vision::StereoPipeline both(config_, *rig_, *history_, VecJ(), &wide_rig());
  ASSERT_EQ(both.process(render_both(q, near_b, 100 * kMs), obs), 1) << both.summary();
  EXPECT_FALSE(obs[0].wide);
  EXPECT_EQ(both.wide_detector()->counters().points, 0U) << "the wide pair searched for the red ball too";
  EXPECT_EQ(both.wide_detector()->counters().rejected[0], 1U) << "one class searched (green: no blob)";
  gaze::GazeConfig red_only = config_;
  red_only.stereo.target_hsv.resize(6);
  gaze::vision::StereoPipeline one(red_only, *rig_, *history_, VecJ(), &wide_rig());
  ASSERT_EQ(one.process(render_both(q, near_b, 100 * kMs), obs), 1) << one.summary();
  EXPECT_FALSE(obs[0].wide);
  EXPECT_EQ(one.wide_detector()->counters().frames, 0U) << "the wide pair searched though the narrow one saw all";
  const double narrow_var = gaze::covariance_from_upper(obs[0].covariance_m2).trace();
  // The wide pair alone on the same ball: a larger covariance.
  gaze::vision::StereoDetector wide_det(config_.stereo.wide_cal, gaze::vision::detector_params(config_.stereo));
  gaze::vision::StereoPoint wp;
  const gaze::vision::StereoFrame f = render_both(q, near_b, 100 * kMs);
  gaze::StereoPoses wposes;
  gaze::KinematicsData kw;
  wide_rig().poses(q, kw, wposes);
  ASSERT_EQ(wide_det.detect(f.wide_left, f.wide_right, wposes.R, wposes.T_m, &wp, 1), 1);
  EXPECT_GT(wp.cov_left_m2.trace(), 2.0 * narrow_var) << "the wide pair is not the less precise one";
  // The wide camera's mount: its point, carried into B, is the ball.
  EXPECT_LT((wposes.T_base_left * wp.p_left_m - near_b).norm(), 0.05) << "the wide cameras posed at the wrong place";
}

// The handover: while the wide pair has the target, the narrow cameras search
// only where it saw it; a point outside their image is not searched at all
// (no full-frame search every frame), and when the target comes into their
// field they find it in that region of interest and take over.
TEST_F(StereoPipelineTest, TheWidePairHandsTheTargetOverToTheNarrowPair) {
  const VecJ q = VecJ::Zero(config_.head->dof());
  feed(q, 0, 2000 * kMs);
  std::array<gaze::vision::StereoObservation, gaze::vision::StereoPipeline::kMaxTargets> obs{};
  gaze::GazeConfig red_only = config_;  // the green class would be searched in full every frame
  red_only.stereo.target_hsv.resize(6);
  gaze::vision::StereoPipeline pipe(red_only, *rig_, *history_, VecJ(), &wide_rig());
  const double az[] = {45.0, 40.0, 22.0, 22.0, 22.0};
  const bool wide[] = {true, true, true, false, false};
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(pipe.process(render_both(q, at_azimuth(az[i], 1.4), (100 + 50 * i) * kMs), obs), 1)
        << "frame " << i << ": " << pipe.summary();
    EXPECT_EQ(obs[0].wide, wide[i]) << "frame " << i << " at " << az[i] << " deg";
  }
  // Frame 0: the narrow pair knew nothing (one full search); frames 1 and 2:
  // the wide pair's point was outside its image (not searched); frame 3: it
  // found the ball where the wide pair saw it.
  EXPECT_EQ(pipe.detector().counters().full_searches, 1U) << pipe.summary();
  EXPECT_EQ(pipe.counters().handovers, 1U);
  EXPECT_EQ(pipe.counters().acquisitions, 1U);
  EXPECT_EQ(pipe.counters().wide_points, 3U);
  EXPECT_NE(pipe.summary().find("wide pair: 3 points, 1 acquisitions, 1 handovers"), std::string::npos)
      << pipe.summary();
}

// Real wide cameras (--source camera --wide): four image folders of a fixed
// rig, the ball 45 deg to the left (outside the narrow field), played by
// FourCameraSource. The narrow pairs come with the wide pairs exposed within
// a frame period; the pipeline's point is the wide pair's, at the ball.
TEST_F(StereoPipelineTest, FourCameraFoldersGiveTheWidePairsPoint) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("four_cameras_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const VecJ q = VecJ::Zero(config_.head->dof());
  const Eigen::Vector3d ball = at_azimuth(45.0, 1.4);
  const gaze::vision::StereoFrame f = render_both(q, ball, 0);
  const char* names[] = {"left", "right", "wide_left", "wide_right"};
  const cv::Mat* images[] = {&f.left, &f.right, &f.wide_left, &f.wide_right};
  for (int c = 0; c < 4; ++c) {
    fs::create_directories(dir / names[c]);
    for (int i = 0; i < 12; ++i) {
      char file[32];
      std::snprintf(file, sizeof file, "/f_%02d.png", i);
      ASSERT_TRUE(cv::imwrite((dir / names[c]).string() + file, *images[c]));
    }
  }
  gaze::StereoParams p = config_.stereo;
  p.wide = true;
  p.left_source = (dir / "left").string();
  p.right_source = (dir / "right").string();
  p.frame_rate_hz = 50.0;
  // The wide pair's keys are named when they are missing or wrong.
  try {
    gaze::vision::FourCameraSource none(p);
    ADD_FAILURE() << "opened without stereo.wide_left_source";
  } catch (const gaze::vision::FrameSourceError& e) {
    EXPECT_NE(std::string(e.what()).find("stereo.wide_left_source"), std::string::npos) << e.what();
  }
  p.wide_left_source = (dir / "wide_left").string();
  p.wide_right_source = (dir / "missing").string();
  try {
    gaze::vision::FourCameraSource missing(p);
    ADD_FAILURE() << "opened a missing wide right folder";
  } catch (const gaze::vision::FrameSourceError& e) {
    EXPECT_NE(std::string(e.what()).find("wide pair: "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find((dir / "missing").string()), std::string::npos) << e.what();
  }
  p.wide_right_source = (dir / "wide_right").string();
  gaze::vision::FourCameraSource src(p);
  gaze::vision::StereoPipeline pipe(config_, *rig_, *history_, q, &wide_rig());  // a fixed rig at q = 0
  src.start(0);
  std::array<gaze::vision::StereoObservation, gaze::vision::StereoPipeline::kMaxTargets> obs{};
  int frames = 0, with_wide = 0, wide_points = 0;
  double worst_m = 0.0, worst_stamp_ms = 0.0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  gaze::vision::StereoFrame got;
  while (std::chrono::steady_clock::now() < until && !src.status().ended) {
    if (!src.poll(0, got)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      continue;
    }
    ++frames;
    if (!got.has_wide) continue;
    ++with_wide;
    worst_stamp_ms = std::max(worst_stamp_ms, std::abs(static_cast<double>(got.wide_exposure_mid_ns - got.exposure_mid_ns)) * 1e-6);
    const int n = pipe.process(got, obs);
    for (int i = 0; i < n; ++i) {
      EXPECT_TRUE(obs[static_cast<size_t>(i)].wide) << "the narrow pair saw a ball 45 deg off its axis";
      EXPECT_EQ(obs[static_cast<size_t>(i)].capture_ns, got.wide_exposure_mid_ns) << "stamped with the narrow pair's exposure";
      ++wide_points;
      worst_m = std::max(worst_m, (Eigen::Map<const Eigen::Vector3d>(obs[static_cast<size_t>(i)].position_m.data()) - ball).norm());
    }
  }
  fs::remove_all(dir);
  EXPECT_GE(frames, 8) << "of 12 pairs";
  EXPECT_GE(with_wide, frames / 2) << "narrow pairs delivered with a wide pair";
  EXPECT_EQ(wide_points, with_wide) << pipe.summary();
  EXPECT_LE(worst_stamp_ms, 1000.0 / 50.0) << "a wide pair more than a frame period from its narrow pair";
  EXPECT_LT(worst_m, 0.06) << "the wide pair's point vs the ball [m]";
  EXPECT_NE(src.describe().find("wide camera"), std::string::npos) << src.describe();
}

}  // namespace
