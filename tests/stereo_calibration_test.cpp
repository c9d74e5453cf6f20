// The stereo calibration files of the core (gaze/stereo_camera.hpp): round
// trips (OpenCV FileStorage YAML exact, ROS camera_info within 1e-9), what
// OpenCV's own cv::FileStorage reads of our files and we of its, the
// rectification against cv::stereoRectify, and bad files named by file and key.
#include "gaze/stereo_camera.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;
using gaze::CalibrationError;
using gaze::StereoCalibration;

StereoCalibration sample_calibration() {
  StereoCalibration c;
  c.left.width_px = 640;
  c.left.height_px = 480;
  c.left.fx_px = 534.20924721377014;
  c.left.fy_px = 528.92992966536201;
  c.left.cx_px = 328.52230749729051;
  c.left.cy_px = 236.79390787779576;
  c.left.dist = {-0.28055065432444226, 0.05011207757766354, 0.0012, -0.0007, 0.0123456789};
  c.right = c.left;
  c.right.cx_px = 313.97580404893552;
  c.right.cy_px = 241.83018584773549;
  c.right.fx_px = 530.1;
  c.right.dist = {-0.28094438849231235, 0.096237855733657729, 0.0, 0.0, 0.0};
  c.R = Eigen::AngleAxisd(0.0127, Eigen::Vector3d(0.8, -0.4, 0.35).normalized()).toRotationMatrix();
  c.T_m = Eigen::Vector3d(-0.083559076119716386, 0.0011731093481854755, 2.3582312020008567e-05);
  c.rms_px = 0.63410555412247183;
  return c;
}

cv::Mat cv_of(const Eigen::MatrixXd& m) {
  cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
  for (int i = 0; i < out.rows; ++i) {
    for (int j = 0; j < out.cols; ++j) out.at<double>(i, j) = m(i, j);
  }
  return out;
}

Eigen::Matrix3d K_of(const gaze::CameraIntrinsics& c) {
  Eigen::Matrix3d K;
  K << c.fx_px, 0, c.cx_px, 0, c.fy_px, c.cy_px, 0, 0, 1;
  return K;
}

cv::Mat dist_of(const gaze::CameraIntrinsics& c, int n = 5) {
  cv::Mat d = cv::Mat::zeros(1, n, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(i) = c.dist[static_cast<size_t>(i)];
  return d;
}

Eigen::MatrixXd eigen_of(const cv::Mat& m) {
  Eigen::MatrixXd e(m.rows, m.cols);
  for (int i = 0; i < m.rows; ++i) {
    for (int j = 0; j < m.cols; ++j) e(i, j) = m.at<double>(i, j);
  }
  return e;
}

void expect_camera_near(const gaze::CameraIntrinsics& a, const gaze::CameraIntrinsics& b, double tol) {
  EXPECT_EQ(a.width_px, b.width_px);
  EXPECT_EQ(a.height_px, b.height_px);
  EXPECT_NEAR(a.fx_px, b.fx_px, tol);
  EXPECT_NEAR(a.fy_px, b.fy_px, tol);
  EXPECT_NEAR(a.cx_px, b.cx_px, tol);
  EXPECT_NEAR(a.cy_px, b.cy_px, tol);
  for (size_t i = 0; i < 5; ++i) EXPECT_NEAR(a.dist[i], b.dist[i], tol) << "dist " << i;
}

class StereoCalibrationIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stereo_calibration_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string read(const std::string& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  static void write(const std::string& p, const std::string& text) { std::ofstream(p) << text; }
  /// Our saved file with `from` replaced by `to` (which must be there).
  std::string mutated(const std::string& from, const std::string& to, const std::string& name = "bad.yml") {
    const std::string good = path("good.yml");
    gaze::save_stereo_calibration(sample_calibration(), good);
    std::string text = read(good);
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from << " not in\n" << text;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    write(path(name), text);
    return path(name);
  }
  /// The message of the CalibrationError that loading throws ("" if none).
  static std::string error_of(const std::string& p, const std::string& p2 = "", int w = 0, int h = 0) {
    try {
      gaze::load_stereo_calibration(p, p2, w, h);
    } catch (const CalibrationError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

#define EXPECT_MESSAGE(msg, prefix, what)                                            \
  do {                                                                               \
    const std::string m_ = (msg);                                                    \
    EXPECT_EQ(m_.rfind(prefix, 0), 0u) << "message: '" << m_ << "', expected prefix '" << (prefix) << "'"; \
    EXPECT_NE(m_.find(what), std::string::npos) << "message: '" << m_ << "', expected '" << (what) << "'"; \
  } while (0)

TEST_F(StereoCalibrationIo, SaveThenLoadIsExact) {
  StereoCalibration c = sample_calibration();
  c.right.width_px = 800;  // a right camera of another size: right_image_width/height
  c.right.height_px = 600;
  gaze::save_stereo_calibration(c, path("cal.yml"));
  const StereoCalibration l = gaze::load_stereo_calibration(path("cal.yml"));
  expect_camera_near(l.left, c.left, 0.0);
  expect_camera_near(l.right, c.right, 0.0);
  EXPECT_EQ(l.R, c.R);
  EXPECT_EQ(l.T_m, c.T_m);
  EXPECT_EQ(l.rms_px, c.rms_px);
  EXPECT_EQ(l.source, path("cal.yml"));
}

TEST_F(StereoCalibrationIo, OpenCvFileStorageReadsOurFile) {
  const StereoCalibration c = sample_calibration();
  gaze::save_stereo_calibration(c, path("cal.yml"));
  cv::FileStorage f(path("cal.yml"), cv::FileStorage::READ);
  ASSERT_TRUE(f.isOpened());
  cv::Mat M1, D1, M2, D2, R, T;
  f["M1"] >> M1;
  f["D1"] >> D1;
  f["M2"] >> M2;
  f["D2"] >> D2;
  f["R"] >> R;
  f["T"] >> T;
  EXPECT_EQ(static_cast<int>(f["image_width"]), 640);
  EXPECT_EQ(static_cast<int>(f["image_height"]), 480);
  EXPECT_NEAR(static_cast<double>(f["rms"]), c.rms_px, 1e-15);
  ASSERT_EQ(D1.total(), 5u);
  EXPECT_LT((eigen_of(M1) - K_of(c.left)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((eigen_of(M2) - K_of(c.right)).cwiseAbs().maxCoeff(), 1e-12);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(D1.at<double>(i), c.left.dist[static_cast<size_t>(i)], 1e-16);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(D2.at<double>(i), c.right.dist[static_cast<size_t>(i)], 1e-16);
  EXPECT_LT((eigen_of(R) - c.R).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((eigen_of(T) - c.T_m).cwiseAbs().maxCoeff(), 1e-16);
}

TEST_F(StereoCalibrationIo, LoadsWhatCvFileStorageWrites) {
  // gaze_calibrate's stereo_calibration.yml: cv::FileStorage, extra keys.
  const StereoCalibration c = sample_calibration();
  {
    cv::FileStorage f(path("cv.yml"), cv::FileStorage::WRITE);
    f << "image_width" << 640 << "image_height" << 480 << "M1" << cv_of(K_of(c.left)) << "D1" << dist_of(c.left)
      << "M2" << cv_of(K_of(c.right)) << "D2" << dist_of(c.right) << "R" << cv_of(c.R) << "T" << cv_of(c.T_m)
      << "rms" << c.rms_px << "pairs" << 13 << "distortion_model" << "k1k2";
  }
  const StereoCalibration l = gaze::load_stereo_calibration(path("cv.yml"));
  expect_camera_near(l.left, c.left, 1e-12);
  expect_camera_near(l.right, c.right, 1e-12);
  EXPECT_LT((l.R - c.R).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((l.T_m - c.T_m).cwiseAbs().maxCoeff(), 1e-16);
  EXPECT_NEAR(l.rms_px, c.rms_px, 1e-15);
}

/// The stereo_calib sample's pair of files (no image size; D of 8 or 14).
void write_sample_pair(const std::string& intr, const std::string& extr, const StereoCalibration& c, int n_dist,
                       double k6) {
  cv::Mat D1 = dist_of(c.left, n_dist), D2 = dist_of(c.right, n_dist);
  if (n_dist >= 8) D1.at<double>(7) = k6;
  {
    cv::FileStorage f(intr, cv::FileStorage::WRITE);
    f << "M1" << cv_of(K_of(c.left)) << "D1" << D1 << "M2" << cv_of(K_of(c.right)) << "D2" << D2;
  }
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(cv_of(K_of(c.left)), D1, cv_of(K_of(c.right)), D2, cv::Size(640, 480), cv_of(c.R),
                    cv_of(c.T_m), R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 1);
  cv::FileStorage f(extr, cv::FileStorage::WRITE);
  f << "R" << cv_of(c.R) << "T" << cv_of(c.T_m) << "R1" << R1 << "R2" << R2 << "P1" << P1 << "P2" << P2 << "Q" << Q;
}

TEST_F(StereoCalibrationIo, SamplePairNeedsTheImageSizeAndFiveCoefficients) {
  const StereoCalibration c = sample_calibration();
  const std::string intr = path("intrinsics.yml"), extr = path("extrinsics.yml");
  write_sample_pair(intr, extr, c, 14, 0.0);
  // No image size in the sample's files: refused unless given.
  EXPECT_MESSAGE(error_of(intr, extr), intr + ": image_width: ", "no image size");
  const StereoCalibration l = gaze::load_stereo_calibration(intr, extr, 640, 480);
  expect_camera_near(l.left, c.left, 1e-12);
  expect_camera_near(l.right, c.right, 1e-12);
  EXPECT_LT((l.R - c.R).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((l.T_m - c.T_m).cwiseAbs().maxCoeff(), 1e-16);
  EXPECT_EQ(l.source, intr + " + " + extr);
  // 8 coefficients with k4..k6 = 0: the first five.
  write_sample_pair(intr, extr, c, 8, 0.0);
  EXPECT_NEAR(gaze::load_stereo_calibration(intr, extr, 640, 480).left.dist[4], c.left.dist[4], 1e-16);
  // The rational model's k6 (what the sample estimates) cannot be represented.
  write_sample_pair(intr, extr, c, 8, -0.39963614436558076);
  EXPECT_MESSAGE(error_of(intr, extr, 640, 480), intr + ": D1: ", "coefficient 8 of 8");
  // 4 coefficients: k3 = 0.
  {
    cv::FileStorage f(intr, cv::FileStorage::WRITE);
    f << "M1" << cv_of(K_of(c.left)) << "D1" << dist_of(c.left).colRange(0, 4) << "M2" << cv_of(K_of(c.right))
      << "D2" << dist_of(c.right).colRange(0, 4);
  }
  const StereoCalibration l4 = gaze::load_stereo_calibration(intr, extr, 640, 480);
  EXPECT_EQ(l4.left.dist[3], c.left.dist[3]);
  EXPECT_EQ(l4.left.dist[4], 0.0);
}

TEST_F(StereoCalibrationIo, GivenImageSizeMustAgreeWithTheFile) {
  gaze::save_stereo_calibration(sample_calibration(), path("cal.yml"));
  EXPECT_NO_THROW(gaze::load_stereo_calibration(path("cal.yml"), "", 640, 480));
  EXPECT_MESSAGE(error_of(path("cal.yml"), "", 1280, 720), path("cal.yml") + ": image_width: ", "1280x720");
  EXPECT_MESSAGE(error_of(path("cal.yml"), "", 1280, 720), path("cal.yml") + ": image_width: ", "640x480");
  EXPECT_MESSAGE(error_of(path("cal.yml"), "", 640, 0), path("cal.yml") + ": (image size): ", "640x0");
}

TEST_F(StereoCalibrationIo, RectificationIsOpenCvs) {
  for (const Eigen::Vector3d& T : {Eigen::Vector3d(-0.0836, 0.0012, 0.0001), Eigen::Vector3d(0.002, -0.09, 0.001)}) {
    StereoCalibration c = sample_calibration();
    c.T_m = T;
    const gaze::StereoRectification r = gaze::stereo_rectification(c);
    cv::Mat R1, R2, P1, P2, Q;
    cv::stereoRectify(cv_of(K_of(c.left)), dist_of(c.left), cv_of(K_of(c.right)), dist_of(c.right),
                      cv::Size(640, 480), cv_of(c.R), cv_of(c.T_m), R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 0);
    EXPECT_LT((r.R1 - eigen_of(R1)).cwiseAbs().maxCoeff(), 1e-12) << "T " << T.transpose();
    EXPECT_LT((r.R2 - eigen_of(R2)).cwiseAbs().maxCoeff(), 1e-12) << "T " << T.transpose();
    const int idx = std::abs(T.x()) > std::abs(T.y()) ? 0 : 1;
    // The baseline term over the focal length: the rectified translation [m].
    EXPECT_NEAR(r.P2(idx, 3) / r.P2(0, 0), P2.at<double>(idx, 3) / P2.at<double>(0, 0), 1e-12);
    EXPECT_EQ(r.P2(1 - idx, 3), 0.0);
    EXPECT_LT((r.R2 * c.R - r.R1).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST_F(StereoCalibrationIo, RosCameraInfoRoundTrip) {
  for (const Eigen::Vector3d& T : {Eigen::Vector3d(-0.0836, 0.0012, 0.0001), Eigen::Vector3d(0.002, -0.09, 0.001)}) {
    StereoCalibration c = sample_calibration();
    c.T_m = T;
    gaze::save_ros_camera_info(c, path("left.yaml"), path("right.yaml"), "narrow_left", "narrow_right");
    EXPECT_NE(read(path("left.yaml")).find("camera_name: narrow_left\n"), std::string::npos);
    EXPECT_NE(read(path("right.yaml")).find("distortion_model: plumb_bob\n"), std::string::npos);
    const StereoCalibration l = gaze::load_stereo_calibration(path("left.yaml"), path("right.yaml"));
    expect_camera_near(l.left, c.left, 1e-9);
    expect_camera_near(l.right, c.right, 1e-9);
    EXPECT_LT((l.R - c.R).cwiseAbs().maxCoeff(), 1e-9) << "T " << T.transpose();
    EXPECT_LT((l.T_m - c.T_m).cwiseAbs().maxCoeff(), 1e-9) << "T " << T.transpose();
  }
}

TEST_F(StereoCalibrationIo, RosCameraInfoWithOpenCvsRectification) {
  // gaze_calibrate's left.yaml/right.yaml: cv::stereoRectify's R1 R2 P1 P2 (alpha 1).
  const StereoCalibration c = sample_calibration();
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(cv_of(K_of(c.left)), dist_of(c.left), cv_of(K_of(c.right)), dist_of(c.right), cv::Size(640, 480),
                    cv_of(c.R), cv_of(c.T_m), R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 1);
  gaze::StereoRectification r;
  r.R1 = eigen_of(R1);
  r.R2 = eigen_of(R2);
  r.P1 = eigen_of(P1);
  r.P2 = eigen_of(P2);
  gaze::save_ros_camera_info(c, r, path("left.yaml"), path("right.yaml"));
  const StereoCalibration l = gaze::load_stereo_calibration(path("left.yaml"), path("right.yaml"));
  EXPECT_LT((l.R - c.R).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((l.T_m - c.T_m).cwiseAbs().maxCoeff(), 1e-9);
  expect_camera_near(l.left, c.left, 1e-9);
}

TEST_F(StereoCalibrationIo, BadFilesNameTheFileAndTheKey) {
  const std::string bad = path("bad.yml");
  EXPECT_MESSAGE(error_of(mutated("M2: !!opencv-matrix", "M9: !!opencv-matrix")), bad + ": M2: ", "missing");
  EXPECT_MESSAGE(error_of(mutated("   rows: 3\n   cols: 1\n   dt: d\n   data: [ ", "   rows: 4\n   cols: 1\n   dt: d\n   data: [ 0, ")),
                 bad + ": T: ",
                 "expected 3 elements, got 4");
  EXPECT_MESSAGE(error_of(mutated("R: !!opencv-matrix\n   rows: 3\n   cols: 3", "R: !!opencv-matrix\n   rows: 3\n   cols: 2")),
                 bad + ": R: ", "expected 3x3, got 3x2");
  EXPECT_MESSAGE(error_of(mutated("M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ ",
                                  "M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1, ")),
                 bad + ": M1: ", "malformed matrix: 3x3 needs 9 numbers, data has 10");
  EXPECT_MESSAGE(error_of(mutated("M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n", "M1: !!opencv-matrix\n   cols: 3\n")),
                 bad + ": M1: ", "malformed matrix: no 'rows'");
  EXPECT_MESSAGE(error_of(mutated("data: [ -0.28055065432444226", "data: [ .nan")), bad + ": D1: ", "not finite");
  EXPECT_MESSAGE(error_of(mutated("data: [ -0.28055065432444226", "data: [ abc")), bad + ": D1: ",
                 "not a number: 'abc'");
  EXPECT_MESSAGE(error_of(mutated("data: [ 534.20924721377014", "data: [ -534.2")), bad + ": M1: ",
                 "focal lengths fx -534.2");
  EXPECT_MESSAGE(error_of(mutated("image_width: 640", "image_width: 300")), bad + ": M1: ",
                 "principal point (328.522307, 236.793908) px outside the 300x480 image");
  EXPECT_MESSAGE(error_of(mutated("image_width: 640", "image_width: -640")), bad + ": image_width: ",
                 "-640x480: expected > 0");
  EXPECT_MESSAGE(error_of(mutated("image_height: 480\n", "")), bad + ": image_height: ", "missing");
  EXPECT_MESSAGE(error_of(mutated("rows: 1\n   cols: 5\n   dt: d\n   data: [ ", "rows: 1\n   cols: 6\n   dt: d\n   data: [ 0, ")),
                 bad + ": D1: ",
                 "expected 4, 5, 8, 12 or 14 distortion coefficients, got 6");
  EXPECT_MESSAGE(error_of(mutated("rms: ", "rms: [1, 2]\nx: ")), bad + ": rms: ", "not a number");
}

TEST_F(StereoCalibrationIo, BadGeometryIsRefused) {
  StereoCalibration c = sample_calibration();
  c.R(0, 0) += 1e-3;  // not a rotation
  gaze::save_stereo_calibration(c, path("r.yml"));
  EXPECT_MESSAGE(error_of(path("r.yml")), path("r.yml") + ": R: ", "not a rotation");
  c = sample_calibration();
  c.R = -c.R;  // a reflection: R^T R = I, det -1
  gaze::save_stereo_calibration(c, path("r.yml"));
  EXPECT_MESSAGE(error_of(path("r.yml")), path("r.yml") + ": R: ", "det -1");
  c = sample_calibration();
  c.R(0, 0) += 5e-7;  // 17 digits of a nearly orthonormal R: accepted
  gaze::save_stereo_calibration(c, path("r.yml"));
  EXPECT_EQ(error_of(path("r.yml")), "");
  c = sample_calibration();
  c.T_m.setZero();
  gaze::save_stereo_calibration(c, path("t.yml"));
  EXPECT_MESSAGE(error_of(path("t.yml")), path("t.yml") + ": T: ", "zero baseline");
}

TEST_F(StereoCalibrationIo, UnreadableFiles) {
  EXPECT_MESSAGE(error_of(path("none.yml")), path("none.yml") + ": (file): ", "cannot be opened");
  write(path("empty.yml"), "");
  EXPECT_MESSAGE(error_of(path("empty.yml")), path("empty.yml") + ": (file): ", "not a YAML map");
  write(path("broken.yml"), "%YAML:1.0\n---\nM1: [1, 2\n");
  EXPECT_MESSAGE(error_of(path("broken.yml")), path("broken.yml") + ": (file): ", "not YAML");
  write(path("x.xml"), "<?xml version=\"1.0\"?>\n<opencv_storage>\n</opencv_storage>\n");
  EXPECT_MESSAGE(error_of(path("x.xml")), path("x.xml") + ": (file): ", "XML");
  // A ROS file with a model the core has not.
  gaze::save_ros_camera_info(sample_calibration(), path("l.yaml"), path("r.yaml"));
  std::string text = read(path("r.yaml"));
  text.replace(text.find("plumb_bob"), 9, "equidistant");
  write(path("r.yaml"), text);
  EXPECT_MESSAGE(error_of(path("l.yaml"), path("r.yaml")), path("r.yaml") + ": distortion_model: ", "equidistant");
  text = read(path("l.yaml"));
  text.replace(text.find("rectification_matrix"), 20, "rectification_matrik");
  write(path("l.yaml"), text);
  EXPECT_MESSAGE(error_of(path("l.yaml"), path("r.yaml")), path("l.yaml") + ": rectification_matrix: ", "missing");
}

}  // namespace
