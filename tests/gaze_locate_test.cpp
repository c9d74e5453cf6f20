// gaze_locate as a user runs it, on a sequence whose truth is known: a ball
// on a known path rendered by gaze::vision::StereoRenderer into both cameras
// (posed by StereoRig on config/armar3_head_6dof.urdf at a fixed posture, with
// a calibration that has lens distortion, unequal focal lengths and a tilted
// right camera), written as PNG into two folders; gaze_locate's CSV compared
// row by row with the ball's true centre in the left optical frame. Frames
// out of view, a corrupt PNG, a size mismatch and other bad input too.
#include "gaze/head_model.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_renderer.hpp"
#include "fuzz/image_inputs.hpp"
#include "support/command.hpp"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace {

namespace fs = std::filesystem;
using gaze::testing::CommandResult;

const std::string kSource = GAZE_SOURCE_DIR;
const std::string kConfig = kSource + "/config/gaze.yaml";
constexpr int kFrames = 40;

/// The calibration of the rendered pair: distortion on both cameras, the
/// right one a little longer in focal length and turned 0.6 deg about y.
gaze::StereoCalibration test_calibration() {
  gaze::StereoCalibration c = gaze::default_stereo_calibration();
  c.left.dist = {-0.08, 0.02, 0.0, 0.0, 0.0};
  c.right.fx_px = c.right.fy_px = 506.0;
  c.right.cx_px = 324.0;
  c.right.cy_px = 238.0;
  c.right.dist = {-0.06, 0.01, 0.0, 0.0, 0.0};
  c.R = Eigen::AngleAxisd(0.0105, Eigen::Vector3d::UnitY()).toRotationMatrix();
  c.T_m = Eigen::Vector3d(-0.093, 0.0008, 0.0005);
  return c;
}

/// The ball's true centre in the left optical frame at frame k, or none when
/// it is placed out of view (frames 18, 19 and the last 5).
std::optional<Eigen::Vector3d> truth(int k) {
  if (k == 18 || k == 19 || k >= kFrames - 5) return std::nullopt;
  const double t = k / static_cast<double>(kFrames - 6);
  return Eigen::Vector3d(-0.12 + 0.32 * t, 0.08 * std::sin(2.0 * M_PI * t), 0.6 + 0.9 * t);
}
/// Where the ball goes when it is out of view: far to the side of both cameras.
Eigen::Vector3d out_of_view(int k) { return Eigen::Vector3d(k % 2 ? 3.0 : -3.0, 0.0, 1.0); }

/// One parsed CSV row.
struct Row {
  int frame = -1;
  int target = -1;
  bool found = false;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), sigma = Eigen::Vector3d::Zero();
  std::string reject;
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  std::string x;
  while (std::getline(ss, x, ',')) f.push_back(x);
  if (!line.empty() && line.back() == ',') f.emplace_back();
  return f;
}

/// The rows of a CSV file; fails the test on a malformed line.
std::vector<Row> parse_csv(const std::string& path, std::string* header = nullptr) {
  std::ifstream in(path);
  std::string line;
  std::vector<Row> rows;
  if (!std::getline(in, line)) return rows;
  if (header) *header = line;
  while (std::getline(in, line)) {
    const std::vector<std::string> f = split(line);
    EXPECT_EQ(f.size(), 13u) << line;
    if (f.size() != 13u) continue;
    Row r;
    r.frame = std::stoi(f[0]);
    r.target = std::stoi(f[1]);
    r.found = !f[2].empty();
    if (r.found) {
      for (int i = 0; i < 3; ++i) {
        r.p(i) = std::stod(f[static_cast<size_t>(2 + i)]);
        r.sigma(i) = std::stod(f[static_cast<size_t>(5 + i)]);
      }
    } else {
      for (size_t i = 3; i < 12; ++i) EXPECT_TRUE(f[i].empty()) << line;
    }
    r.reject = f[12];
    rows.push_back(r);
  }
  return rows;
}

class GazeLocate : public ::testing::Test {
 protected:
  /// Renders the sequence once for every test: dir/left/NNN.png, dir/right/NNN.png, dir/calibration.yml.
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("gaze_locate_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "left");
    fs::create_directories(dir_ / "right");
    const gaze::StereoCalibration cal = test_calibration();
    gaze::save_stereo_calibration(cal, (dir_ / "calibration.yml").string());
    const gaze::HeadModel model =
        gaze::HeadModel::from_urdf_file(kSource + "/config/armar3_head_6dof.urdf", "head_base", "camera");
    const gaze::StereoRig rig(model, cal);
    gaze::VecJ q = gaze::VecJ::Zero(model.dof());
    const double qa[6] = {0.1, -0.05, 0.2, -0.1, 0.15, -0.1};
    for (int i = 0; i < model.dof() && i < 6; ++i) q(i) = qa[i];
    gaze::KinematicsData kin;
    gaze::vision::RenderInstant in;
    rig.poses(q, kin, in.poses);
    in.n_balls = 1;
    in.balls[0].radius_m = 0.03;
    in.balls[0].bgr = {30, 30, 220};  // red: target 0 of config/gaze.yaml
    gaze::vision::StereoRenderer renderer(cal, gaze::vision::RenderParams{3.0, 2.0, 1, 7});
    cv::Mat left, right;
    for (int k = 0; k < kFrames; ++k) {
      const Eigen::Vector3d p_left = truth(k).value_or(out_of_view(k));
      in.balls[0].centre_m = in.poses.T_base_left * p_left;
      ASSERT_TRUE(renderer.render(&in, 1, left, right));
      char name[32];
      std::snprintf(name, sizeof name, "%03d.png", k);
      ASSERT_TRUE(cv::imwrite((dir_ / "left" / name).string(), left));
      ASSERT_TRUE(cv::imwrite((dir_ / "right" / name).string(), right));
    }
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static std::string path(const std::string& name) { return (dir_ / name).string(); }
  /// Runs gaze_locate with the test configuration; stderr (and stdout if no --output) in `output`.
  static CommandResult locate(const std::string& args) {
    return gaze::testing::run_command(std::string(GAZE_LOCATE) + " --config " + kConfig + " " + args + " 2>&1");
  }
  /// A copy of the sequence's folders to spoil (dir/<name>/left, right).
  static std::string copy_sequence(const std::string& name) {
    const fs::path d = dir_ / name;
    fs::remove_all(d);
    fs::create_directories(d);
    fs::copy(dir_ / "left", d / "left");
    fs::copy(dir_ / "right", d / "right");
    return d.string();
  }
  static fs::path dir_;
};
fs::path GazeLocate::dir_;

TEST_F(GazeLocate, HelpAndVersion) {
  const CommandResult h = locate("--help");
  EXPECT_EQ(h.status, 0);
  for (const char* opt : {"--left", "--right", "--side-by-side", "--calibration", "--calibration-second", "--config",
                          "--target", "--output"}) {
    EXPECT_NE(h.output.find(opt), std::string::npos) << opt;
  }
  const CommandResult v = locate("--version");
  EXPECT_EQ(v.status, 0);
  EXPECT_EQ(v.output.rfind("gaze_locate (gaze_control) ", 0), 0u) << v.output;
}

// The accuracy bound: 3 sigma per axis, sigma from the row's own covariance.
// The detector propagates stereo.pixel_sigma_px = 0.3 px per image axis into
// the point; the real centroid error here is the renderer's noise (2 grey
// levels) and the bias of the silhouette centroid (a sphere's silhouette is
// not centred on the projection of its centre: up to ~0.4 px for a 3 cm ball
// off-axis at 0.5 m, tests/stereo_renderer_test.cpp, and nearly the same in
// both images, so that it mostly cancels in the disparity). Both scale with
// depth as sigma does (z^2 / (f b) per pixel of disparity), so a row outside
// 3 sigma means the calibration, the frame or the triangulation is wrong (the
// built-in calibration on these images is off by centimetres, below).
// Measured: mean, max and max |error| / sigma printed, docs/VISION.md "The offline locator".
TEST_F(GazeLocate, SequenceAgainstTheTruth) {
  const CommandResult r = locate("--calibration " + path("calibration.yml") + " --left " + path("left") + " --right " +
                                 path("right") + " --target 0 --output " + path("out.csv"));
  ASSERT_EQ(r.status, 0) << r.output;
  std::cout << r.output;
  std::string header;
  const std::vector<Row> rows = parse_csv(path("out.csv"), &header);
  EXPECT_EQ(header, "frame,target_id,x_m,y_m,z_m,sx_m,sy_m,sz_m,u_left_px,v_left_px,u_right_px,v_right_px,reject");
  ASSERT_EQ(rows.size(), static_cast<size_t>(kFrames));
  double sum_err = 0.0, max_err = 0.0, max_ratio = 0.0;
  int found = 0;
  for (int k = 0; k < kFrames; ++k) {
    const Row& row = rows[static_cast<size_t>(k)];
    EXPECT_EQ(row.frame, k);
    EXPECT_EQ(row.target, 0);
    const std::optional<Eigen::Vector3d> t = truth(k);
    if (!t) {
      EXPECT_FALSE(row.found) << "frame " << k << ": the ball is out of view";
      EXPECT_EQ(row.reject, "no_blob") << "frame " << k;
      continue;
    }
    ASSERT_TRUE(row.found) << "frame " << k << ": " << row.reject;
    EXPECT_EQ(row.reject, "");
    ++found;
    const Eigen::Vector3d e = row.p - *t;
    for (int i = 0; i < 3; ++i) {
      const double bound = 3.0 * row.sigma(i);
      EXPECT_LT(std::abs(e(i)), bound) << "frame " << k << " axis " << i << ": " << row.p.transpose() << " vs "
                                       << t->transpose() << " (sigma " << row.sigma.transpose() << ")";
      max_ratio = std::max(max_ratio, std::abs(e(i)) / row.sigma(i));
    }
    sum_err += e.norm();
    max_err = std::max(max_err, e.norm());
  }
  EXPECT_EQ(found, kFrames - 7);
  std::printf("gaze_locate accuracy: %d points, |error| mean %.2f mm, max %.2f mm, max |error|/sigma per axis %.2f\n",
              found, 1e3 * sum_err / found, 1e3 * max_err, max_ratio);
  EXPECT_NE(r.output.find(std::to_string(kFrames) + " frames"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("no_blob 7"), std::string::npos) << r.output;
}

// Every class of the configuration (red and green): one row per frame and
// class, in the configuration's order; green never found.
TEST_F(GazeLocate, OneRowPerFrameAndClass) {
  const CommandResult r = locate("--calibration " + path("calibration.yml") + " --left " + path("left") + " --right " +
                                 path("right") + " --output " + path("all.csv"));
  ASSERT_EQ(r.status, 0) << r.output;
  const std::vector<Row> rows = parse_csv(path("all.csv"));
  ASSERT_EQ(rows.size(), static_cast<size_t>(2 * kFrames));
  for (int k = 0; k < kFrames; ++k) {
    const Row& red = rows[static_cast<size_t>(2 * k)];
    const Row& green = rows[static_cast<size_t>(2 * k + 1)];
    EXPECT_EQ(red.frame, k);
    EXPECT_EQ(green.frame, k);
    EXPECT_EQ(red.target, 0);
    EXPECT_EQ(green.target, 1);
    EXPECT_EQ(red.found, truth(k).has_value()) << k;
    EXPECT_FALSE(green.found) << k;
    EXPECT_EQ(green.reject, "no_blob");
  }
}

// The same pairs side by side in one folder give the same rows.
TEST_F(GazeLocate, SideBySideFolder) {
  const fs::path sbs = dir_ / "sbs";
  fs::create_directories(sbs);
  for (const auto& e : fs::directory_iterator(dir_ / "left")) {
    const cv::Mat l = cv::imread(e.path().string()), rt = cv::imread((dir_ / "right" / e.path().filename()).string());
    cv::Mat both;
    cv::hconcat(l, rt, both);
    ASSERT_TRUE(cv::imwrite((sbs / e.path().filename()).string(), both));
  }
  ASSERT_EQ(locate("--calibration " + path("calibration.yml") + " --left " + path("left") + " --right " +
                   path("right") + " --target 0 --output " + path("two.csv")).status, 0);
  const CommandResult r =
      locate("--calibration " + path("calibration.yml") + " --side-by-side " + sbs.string() + " --target 0 --output " +
             path("sbs.csv"));
  ASSERT_EQ(r.status, 0) << r.output;
  const std::vector<Row> a = parse_csv(path("two.csv")), b = parse_csv(path("sbs.csv"));
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].found, b[i].found) << i;
    EXPECT_LT((a[i].p - b[i].p).norm(), 1e-9) << i;
  }
}

// Two video files (Motion-JPEG AVI, OpenCV's own writer and reader): the same
// frames are found, within the same bound (the JPEG quality 95 moves the
// centroids by well under the 0.3 px of the covariance). Skipped only if this
// OpenCV cannot write MJPG AVI at all.
TEST_F(GazeLocate, TwoVideoFiles) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir_ / "left")) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  for (const char* side : {"left", "right"}) {
    cv::VideoWriter w(path(std::string(side) + ".avi"), cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                      20.0, cv::Size(640, 480));
    if (!w.isOpened()) GTEST_SKIP() << "no MJPG AVI writer in this OpenCV";
    w.set(cv::VIDEOWRITER_PROP_QUALITY, 95);
    for (const std::string& n : names) w.write(cv::imread((dir_ / side / n).string()));
  }
  const CommandResult r = locate("--calibration " + path("calibration.yml") + " --left " + path("left.avi") +
                                 " --right " + path("right.avi") + " --target 0 --output " + path("video.csv"));
  ASSERT_EQ(r.status, 0) << r.output;
  const std::vector<Row> rows = parse_csv(path("video.csv"));
  ASSERT_EQ(rows.size(), static_cast<size_t>(kFrames)) << r.output;
  double max_ratio = 0.0;
  for (int k = 0; k < kFrames; ++k) {
    const Row& row = rows[static_cast<size_t>(k)];
    ASSERT_EQ(row.found, truth(k).has_value()) << "frame " << k << ": " << row.reject;
    if (!row.found) continue;
    for (int i = 0; i < 3; ++i) {
      const double e = std::abs(row.p(i) - (*truth(k))(i));
      EXPECT_LT(e, 3.0 * row.sigma(i)) << "frame " << k << " axis " << i;
      max_ratio = std::max(max_ratio, e / row.sigma(i));
    }
  }
  std::printf("gaze_locate on MJPG video: max |error|/sigma per axis %.2f\n", max_ratio);
}

// A truncated PNG and a PNG declaring 40000x40000 pixels in the middle: a
// blank row (bad_frame) each and a counted rejection; the frames after them
// are located as before.
TEST_F(GazeLocate, CorruptPngGivesABlankRowAndACountedRejection) {
  const std::string d = copy_sequence("corrupt");
  const std::string victim = d + "/left/010.png";
  const auto size = fs::file_size(victim);
  fs::resize_file(victim, size / 3);
  {  // and a right image whose header declares 40000x40000 (cv::imread throws)
    std::vector<uint8_t> png;
    cv::imencode(".png", cv::imread(d + "/right/012.png"), png);
    png = gaze::vision::fuzz::png_with_size(png, 40000, 40000);
    std::ofstream f(d + "/right/012.png", std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  }
  const CommandResult r = locate("--calibration " + path("calibration.yml") + " --left " + d + "/left --right " + d +
                                 "/right --target 0 --output " + d + "/out.csv");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::vector<Row> rows = parse_csv(d + "/out.csv");
  ASSERT_EQ(rows.size(), static_cast<size_t>(kFrames));
  EXPECT_FALSE(rows[10].found);
  EXPECT_EQ(rows[10].reject, "bad_frame");
  EXPECT_TRUE(rows[9].found);
  EXPECT_TRUE(rows[11].found);
  EXPECT_LT((rows[11].p - *truth(11)).norm(), 0.01);
  EXPECT_FALSE(rows[12].found);
  EXPECT_EQ(rows[12].reject, "bad_frame");
  EXPECT_TRUE(rows[13].found);
  EXPECT_NE(r.output.find("2 undecodable"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("bad_frame 2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("CV_IO_MAX_IMAGE_PIXELS"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("010.png"), std::string::npos) << r.output;
}

// Images of another size than the calibration's: exit 2, both sizes named.
TEST_F(GazeLocate, SizeMismatchExits2NamingBothSizes) {
  const fs::path d = dir_ / "small";
  fs::create_directories(d / "left");
  fs::create_directories(d / "right");
  const cv::Mat img(240, 320, CV_8UC3, cv::Scalar(90, 120, 140));
  ASSERT_TRUE(cv::imwrite((d / "left" / "000.png").string(), img));
  ASSERT_TRUE(cv::imwrite((d / "right" / "000.png").string(), img));
  const CommandResult r = locate("--calibration " + path("calibration.yml") + " --left " + (d / "left").string() +
                                 " --right " + (d / "right").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("320x240"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("640x480"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(path("calibration.yml")), std::string::npos) << r.output;
}

// Other bad input: exit 2 and the folder, file or key named.
TEST_F(GazeLocate, BadInputExits2NamingIt) {
  const std::string cal = " --calibration " + path("calibration.yml");
  CommandResult r = locate(cal + " --left " + path("nowhere") + " --right " + path("right"));
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(path("nowhere")), std::string::npos) << r.output;

  fs::create_directories(dir_ / "empty");
  r = locate(cal + " --left " + path("empty") + " --right " + path("right"));
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(path("empty")), std::string::npos) << r.output;

  const std::string d = copy_sequence("short");
  fs::remove(d + "/right/039.png");
  r = locate(cal + " --left " + d + "/left --right " + d + "/right");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("40 images"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("39"), std::string::npos) << r.output;

  {
    std::ofstream bad(path("bad_calibration.yml"));
    bad << "%YAML:1.0\nimage_width: 640\nimage_height: 480\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500, 0, 320, 0, 500, 240, 0, 0, 1 ]\n";
  }
  r = locate("--calibration " + path("bad_calibration.yml") + " --left " + path("left") + " --right " + path("right"));
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(path("bad_calibration.yml")), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("D1"), std::string::npos) << r.output;  // the first key missing

  r = locate("--left " + path("left"));
  EXPECT_EQ(r.status, 2) << r.output;
  r = locate("");
  EXPECT_EQ(r.status, 2) << r.output;
}

// The default calibration is the configuration's (built in: 640x480, no
// distortion): the sequence rendered with another calibration is located, but
// worse than with its own (the calibration is really used).
TEST_F(GazeLocate, DefaultCalibrationIsTheConfigurations) {
  const CommandResult r =
      locate("--left " + path("left") + " --right " + path("right") + " --target 0 --output " + path("default.csv"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("calibration (built in)"), std::string::npos) << r.output;
  const std::vector<Row> dflt = parse_csv(path("default.csv"));
  ASSERT_EQ(dflt.size(), static_cast<size_t>(kFrames));
  double err_dflt = 0.0;
  int n = 0;
  for (int k = 0; k < kFrames; ++k) {
    const Row& row = dflt[static_cast<size_t>(k)];
    if (!truth(k) || !row.found) continue;
    err_dflt += (row.p - *truth(k)).norm();
    ++n;
  }
  ASSERT_GT(n, 0);
  EXPECT_GT(err_dflt / n, 0.01) << "the built-in calibration should not fit this pair";
}

}  // namespace
