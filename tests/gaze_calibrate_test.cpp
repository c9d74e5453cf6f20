// gaze_calibrate as a user runs it, on real images nobody here made: the
// 13 stereo pairs of Debian's opencv-doc (left01..right14, 9x6 inner
// corners), next to OpenCV's own stereo_calib sample built from opencv-doc's
// source; every file it writes read back by the core and by OpenCV; bad
// input ends with exit 2 and the reason.
#include "gaze/stereo_camera.hpp"
#include "support/command.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <fstream>
#include <regex>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;
using gaze::testing::CommandResult;

const std::string kData = OPENCV_DATA;
const std::string kList = kData + "/stereo_calib.xml";

/// The number after `label` in the output (NaN if absent).
double number_after(const std::string& out, const std::string& label) {
  const size_t at = out.find(label);
  if (at == std::string::npos) return std::nan("");
  return std::stod(out.substr(at + label.size()));
}

class GazeCalibrate : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("gaze_calibrate_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  CommandResult calibrate(const std::string& args) const {
    return gaze::testing::run_command(std::string(GAZE_CALIBRATE) + " " + args + " 2>&1");
  }
  /// An OpenCV image list (as stereo_calib.xml) of the given names.
  void write_list(const std::string& p, const std::vector<std::string>& names) const {
    cv::FileStorage f(p, cv::FileStorage::WRITE);
    f << "imagelist" << "[";
    for (const auto& n : names) f << n;
    f << "]";
  }
  /// The sample's list with absolute names (it opens them from its working folder).
  std::vector<std::string> sample_names() const {
    cv::FileStorage f(kList, cv::FileStorage::READ);
    std::vector<std::string> names;
    for (const auto& n : f.getFirstTopLevelNode()) names.push_back(kData + "/" + static_cast<std::string>(n));
    return names;
  }
  fs::path dir_;
};

TEST_F(GazeCalibrate, HelpAndVersion) {
  const CommandResult h = calibrate("--help");
  EXPECT_EQ(h.status, 0);
  for (const char* opt : {"--list", "--left", "--right", "--board-width", "--board-height", "--square-size-m",
                          "--model", "--min-pairs", "--output-dir"}) {
    EXPECT_NE(h.output.find(opt), std::string::npos) << opt;
  }
  const CommandResult v = calibrate("--version");
  EXPECT_EQ(v.status, 0);
  EXPECT_EQ(v.output.rfind("gaze_calibrate (gaze_control) ", 0), 0u) << v.output;
}

TEST_F(GazeCalibrate, OpenCvDocPairs) {
  const CommandResult r = calibrate("--list " + kList + " --board-width 9 --board-height 6 --square-size-m 0.025 " +
                                    "--output-dir " + dir_.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::cout << r.output;
  EXPECT_NE(r.output.find("13 pairs used, image 640x480 px"), std::string::npos) << r.output;
  const double rms = number_after(r.output, "RMS reprojection error = ");
  EXPECT_GT(rms, 0.1);  // real corners are never exact
  EXPECT_LT(rms, 1.0);
  EXPECT_LT(number_after(r.output, "average epipolar err = "), 1.0);

  const gaze::StereoCalibration c = gaze::load_stereo_calibration(path("stereo_calibration.yml"));
  EXPECT_NEAR(c.rms_px, rms, 1e-5 * rms);
  // 640x480 images from a webcam-like pair: f about 530 px, principal point near the centre,
  // the right camera about 3.3 squares to the right (x), nearly parallel.
  for (const gaze::CameraIntrinsics* cam : {&c.left, &c.right}) {
    EXPECT_GT(cam->fx_px, 450.0);
    EXPECT_LT(cam->fx_px, 650.0);
    EXPECT_NEAR(cam->fy_px / cam->fx_px, 1.0, 0.05);
    EXPECT_NEAR(cam->cx_px, 320.0, 40.0);
    EXPECT_NEAR(cam->cy_px, 240.0, 40.0);
    EXPECT_EQ(cam->dist[2], 0.0);  // --model k1k2: p1 = p2 = k3 = 0
    EXPECT_EQ(cam->dist[4], 0.0);
  }
  EXPECT_GT(c.baseline_m() / 0.025, 2.5);
  EXPECT_LT(c.baseline_m() / 0.025, 4.5);
  EXPECT_LT(c.T_m.x(), 0.0);
  EXPECT_LT(std::abs(c.T_m.y()) + std::abs(c.T_m.z()), 0.1 * c.baseline_m());
  EXPECT_LT(Eigen::AngleAxisd(c.R).angle(), 0.05);

  // The other files say the same.
  const gaze::StereoCalibration pair =
      gaze::load_stereo_calibration(path("intrinsics.yml"), path("extrinsics.yml"), 640, 480);
  EXPECT_LT((pair.R - c.R).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((pair.T_m - c.T_m).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_DOUBLE_EQ(pair.left.fx_px, c.left.fx_px);
  EXPECT_DOUBLE_EQ(pair.right.cx_px, c.right.cx_px);
  const gaze::StereoCalibration ros = gaze::load_stereo_calibration(path("left.yaml"), path("right.yaml"));
  EXPECT_LT((ros.R - c.R).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((ros.T_m - c.T_m).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(ros.left.fx_px, c.left.fx_px, 1e-9);
  EXPECT_NEAR(ros.right.dist[0], c.right.dist[0], 1e-12);
  // Genuine OpenCV: cv::FileStorage reads it.
  cv::FileStorage f(path("stereo_calibration.yml"), cv::FileStorage::READ);
  cv::Mat M1, T;
  f["M1"] >> M1;
  f["T"] >> T;
  EXPECT_DOUBLE_EQ(M1.at<double>(0, 0), c.left.fx_px);
  EXPECT_DOUBLE_EQ(T.at<double>(0), c.T_m.x());
  EXPECT_EQ(static_cast<int>(f["pairs"]), 13);
}

/// The board's corners as the tool finds them (OpenCV's sample's search), or empty.
std::vector<cv::Point2f> corners_of(const std::string& image) {
  const cv::Mat img = cv::imread(image, cv::IMREAD_GRAYSCALE);
  std::vector<cv::Point2f> c;
  if (!cv::findChessboardCorners(img, cv::Size(9, 6), c, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return {};
  }
  cv::cornerSubPix(img, c, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01));
  return c;
}

TEST_F(GazeCalibrate, TheCoreReprojectsTheCornersIntoTheRightImage) {
  // What the calibration means to the core: the board's pose from the left
  // image alone (cv::solvePnP), carried to the right camera by X_right = R
  // X_left + T and projected with the core's CameraIntrinsics::project, lands
  // on the corners detected in the right image.
  const CommandResult r = calibrate("--list " + kList + " --square-size-m 0.025 --output-dir " + dir_.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const gaze::StereoCalibration c = gaze::load_stereo_calibration(path("stereo_calibration.yml"));
  cv::FileStorage f(path("stereo_calibration.yml"), cv::FileStorage::READ);
  cv::Mat M1, D1;
  f["M1"] >> M1;
  f["D1"] >> D1;
  std::vector<cv::Point3f> board;
  for (int j = 0; j < 6; ++j) {
    for (int k = 0; k < 9; ++k) board.emplace_back(0.025f * static_cast<float>(k), 0.025f * static_cast<float>(j), 0.0f);
  }
  double sq_right = 0.0, max_model_px = 0.0;
  int n = 0;
  for (const char* id : {"01", "05", "09", "13"}) {
    const auto left = corners_of(kData + "/left" + id + ".jpg"), right = corners_of(kData + "/right" + id + ".jpg");
    ASSERT_EQ(left.size(), 54u) << id;
    ASSERT_EQ(right.size(), 54u) << id;
    cv::Mat rvec, tvec, Rb;
    ASSERT_TRUE(cv::solvePnP(board, left, M1, D1, rvec, tvec));
    cv::Rodrigues(rvec, Rb);
    std::vector<cv::Point2f> cv_left;
    cv::projectPoints(board, rvec, tvec, M1, D1, cv_left);
    for (size_t i = 0; i < board.size(); ++i) {
      Eigen::Vector3d p_left(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
      for (int a = 0; a < 3; ++a) {
        p_left(a) += Rb.at<double>(a, 0) * board[i].x + Rb.at<double>(a, 1) * board[i].y;
      }
      // The core's distortion model is OpenCV's.
      const Eigen::Vector2d u_left = c.left.project(p_left);
      max_model_px = std::max(max_model_px, (u_left - Eigen::Vector2d(cv_left[i].x, cv_left[i].y)).norm());
      const Eigen::Vector2d u_right = c.right.project(c.R * p_left + c.T_m);
      sq_right += (u_right - Eigen::Vector2d(right[i].x, right[i].y)).squaredNorm();
      ++n;
    }
  }
  const double rms_right = std::sqrt(sq_right / n);
  std::cout << "right-image corners from the left pose and [R|T]: rms " << rms_right << " px over " << n
            << " corners; core vs cv::projectPoints " << max_model_px << " px\n";
  EXPECT_LT(max_model_px, 1e-3);  // float corners in cv::projectPoints' output
  EXPECT_LT(rms_right, 2.0);
}

TEST_F(GazeCalibrate, GlobsPairTheSameImagesAsTheList) {
  const CommandResult l = calibrate("--list " + kList + " --output-dir " + dir_.string());
  const CommandResult g = calibrate("--left '" + kData + "/left[0-9][0-9].jpg' --right '" + kData +
                                    "/right[0-9][0-9].jpg' --output-dir " + dir_.string());
  ASSERT_EQ(l.status, 0) << l.output;
  ASSERT_EQ(g.status, 0) << g.output;
  EXPECT_NE(g.output.find("13 pairs used"), std::string::npos) << g.output;
  EXPECT_EQ(number_after(g.output, "RMS reprojection error = "), number_after(l.output, "RMS reprojection error = "));
}

TEST_F(GazeCalibrate, ComparedWithOpenCvsSample) {
  // OpenCV's sample, run as it ships (-nr: no window), the square in metres as ours.
  write_list(path("list.xml"), sample_names());
  const CommandResult s = gaze::testing::run_command("cd " + dir_.string() + " && " + OPENCV_STEREO_CALIB_SAMPLE +
                                                     " -w=9 -h=6 -s=0.025 -nr list.xml 2>&1");
  ASSERT_EQ(s.status, 0) << s.output;
  ASSERT_NE(s.output.find("13 pairs have been successfully detected"), std::string::npos) << s.output;
  const double sample_rms = number_after(s.output, "done with RMS error=");
  const double sample_epi = number_after(s.output, "average epipolar err = ");
  fs::create_directories(dir_ / "ours");
  const CommandResult o = calibrate("--list " + kList + " --output-dir " + (dir_ / "ours").string());
  ASSERT_EQ(o.status, 0) << o.output;
  const double rms = number_after(o.output, "RMS reprojection error = ");
  const double epi = number_after(o.output, "average epipolar err = ");
  std::cout << "RMS reprojection error [px]: gaze_calibrate (k1 k2) " << rms << ", OpenCV's stereo_calib (rational, k1 k2 k6) "
            << sample_rms << "\naverage epipolar error [px]: gaze_calibrate " << epi << ", OpenCV's sample " << sample_epi
            << "\n";
  ASSERT_GT(sample_rms, 0.0);
  EXPECT_LT(rms, 1.5 * sample_rms);
  EXPECT_LT(epi, 1.5 * sample_epi);

  // The sample's files: k6 of its rational model is not zero, so the core refuses them, naming D1.
  const std::string intr = path("intrinsics.yml"), extr = path("extrinsics.yml");
  try {
    gaze::load_stereo_calibration(intr, extr, 640, 480);
    ADD_FAILURE() << "the sample's rational distortion was accepted";
  } catch (const gaze::CalibrationError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(intr + ": D1: coefficient 8 of 14", 0), 0u) << e.what();
  }
  // Its M1, M2, R, T as the core reads them = as OpenCV reads them (D cut to 5 by OpenCV).
  cv::FileStorage fi(intr, cv::FileStorage::READ), fe(extr, cv::FileStorage::READ);
  cv::Mat M1, D1, M2, D2, R, T;
  fi["M1"] >> M1;
  fi["D1"] >> D1;
  fi["M2"] >> M2;
  fi["D2"] >> D2;
  fe["R"] >> R;
  fe["T"] >> T;
  {
    cv::FileStorage f(path("intrinsics5.yml"), cv::FileStorage::WRITE);
    f << "M1" << M1 << "D1" << D1.colRange(0, 5) << "M2" << M2 << "D2" << D2.colRange(0, 5);
  }
  const gaze::StereoCalibration c = gaze::load_stereo_calibration(path("intrinsics5.yml"), extr, 640, 480);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(c.R(i, j), R.at<double>(i, j), 1e-15);
    EXPECT_NEAR(c.T_m(i), T.at<double>(i), 1e-15);
  }
  EXPECT_NEAR(c.left.fx_px, M1.at<double>(0, 0), 1e-12);
  EXPECT_NEAR(c.left.cy_px, M1.at<double>(1, 2), 1e-12);
  EXPECT_NEAR(c.right.cx_px, M2.at<double>(0, 2), 1e-12);
  EXPECT_NEAR(c.right.dist[1], D2.at<double>(1), 1e-15);
  // The same pairs, the same board: the same cameras to within a percent.
  const gaze::StereoCalibration ours = gaze::load_stereo_calibration((dir_ / "ours" / "stereo_calibration.yml").string());
  std::cout << "focal length [px]: ours " << ours.left.fx_px << ", sample " << c.left.fx_px << "; baseline [m]: ours "
            << ours.baseline_m() << ", sample " << c.baseline_m() << "\n";
  EXPECT_NEAR(ours.left.fx_px, c.left.fx_px, 0.01 * c.left.fx_px);
  EXPECT_NEAR(ours.baseline_m(), c.baseline_m(), 0.01 * c.baseline_m());
}

TEST_F(GazeCalibrate, BadInputExitsTwoWithTheReason) {
  std::vector<std::string> names = sample_names();
  // An image that is not there.
  std::vector<std::string> missing(names.begin(), names.begin() + 4);
  missing[3] = path("right99.jpg");
  write_list(path("missing.xml"), missing);
  CommandResult r = calibrate("--list " + path("missing.xml") + " --output-dir " + dir_.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(path("right99.jpg") + ": cannot be read as an image"), std::string::npos) << r.output;
  // A pair of another size.
  cv::Mat small;
  cv::resize(cv::imread(names[2]), small, cv::Size(320, 240));
  cv::imwrite(path("small.png"), small);
  std::vector<std::string> sizes(names.begin(), names.begin() + 4);
  sizes[3] = path("small.png");
  write_list(path("sizes.xml"), sizes);
  r = calibrate("--list " + path("sizes.xml") + " --output-dir " + dir_.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(path("small.png") + ": 320x240 px, the first image 640x480"), std::string::npos) << r.output;
  // Too few pairs with the board in both images (one blank pair).
  cv::imwrite(path("blank.png"), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  std::vector<std::string> few(names.begin(), names.begin() + 4);
  few.push_back(path("blank.png"));
  few.push_back(names[5]);
  write_list(path("few.xml"), few);
  r = calibrate("--list " + path("few.xml") + " --min-pairs 3 --output-dir " + dir_.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("board NOT found (pair skipped): " + path("blank.png")), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("found in both images of 2 of 3 pairs: at least 3 needed"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "stereo_calibration.yml"));
  // An odd list, globs that match unequal counts, no input at all.
  write_list(path("odd.xml"), std::vector<std::string>(names.begin(), names.begin() + 3));
  r = calibrate("--list " + path("odd.xml"));
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("3 names: expected pairs"), std::string::npos) << r.output;
  r = calibrate("--left '" + kData + "/left0*.jpg' --right '" + kData + "/right*.jpg'");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("matches 9 files"), std::string::npos) << r.output;
  r = calibrate("--left '" + path("none*.png") + "' --right '" + path("none*.png") + "'");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("none*.png' matches no file"), std::string::npos) << r.output;
  r = calibrate("--list " + kList + " --board-width 1");  // refused by the option's range
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--board-width"), std::string::npos) << r.output;
  r = calibrate("");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("give --list FILE or --left GLOB --right GLOB"), std::string::npos) << r.output;
}

}  // namespace
