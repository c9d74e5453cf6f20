// gaze_calibrate: the stereo calibration of the head's camera pair from
// chessboard image pairs, as OpenCV's stereo_calib sample does it (corners,
// cv::stereoCalibrate, the epipolar check), with the distortion model of the
// core (k1, k2, p1, p2, k3: no rational model) and the board in metres.
// Writes (docs/VISION.md "Stereo calibration"):
//   stereo_calibration.yml   one OpenCV FileStorage file (M1 D1 M2 D2 R T,
//                            image size, rms): what load_stereo_calibration reads;
//   intrinsics.yml, extrinsics.yml   as OpenCV's sample (M1 D1 M2 D2; R T R1 R2 P1 P2 Q);
//   left.yaml, right.yaml    ROS camera_info with cv::stereoRectify's rectification.
// Exit: 0 done, 1 an output cannot be written, 2 bad input (no images,
// unreadable image, sizes that differ, too few pairs with the board found).
#include "gaze/stereo_camera.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <glob.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

namespace {

constexpr int kExitWrite = 1;
constexpr int kExitBadInput = 2;

/// Bad input: the message, then exit 2.
struct BadInput {
  std::string what;
};

struct Options {
  std::string list_path, left_glob, right_glob, output_dir = ".";
  int board_width = 9, board_height = 6;  ///< inner corners
  double square_size_m = 0.025;
  std::string model = "k1k2";
  int min_pairs = 5;
};

struct ImagePair {
  std::string left, right;
};

/// The distortion terms estimated, as cv::stereoCalibrate flags on top of the
/// sample's FIX_ASPECT_RATIO | USE_INTRINSIC_GUESS | SAME_FOCAL_LENGTH.
int model_flags(const std::string& model) {
  const int base = cv::CALIB_FIX_ASPECT_RATIO | cv::CALIB_USE_INTRINSIC_GUESS | cv::CALIB_SAME_FOCAL_LENGTH;
  if (model == "k1k2") return base | cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K3;  // the sample's, no rational terms
  if (model == "k1k2k3") return base | cv::CALIB_ZERO_TANGENT_DIST;
  return base;  // "full": k1, k2, p1, p2, k3
}

std::vector<std::string> glob_sorted(const std::string& pattern) {
  glob_t g{};
  std::vector<std::string> out;
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0) {
    for (size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  ::globfree(&g);
  std::sort(out.begin(), out.end());
  return out;
}

/// The sample's image list (stereo_calib.xml: the first top-level node, a
/// sequence left, right, left, right...); relative names are taken from the
/// list's folder.
std::vector<ImagePair> pairs_from_list(const std::string& path) {
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw BadInput{path + ": not an OpenCV image list: " + e.what()};
  }
  if (!fs.isOpened()) throw BadInput{path + ": cannot be opened"};
  const cv::FileNode n = fs.getFirstTopLevelNode();
  if (n.type() != cv::FileNode::SEQ) throw BadInput{path + ": the first node is not a sequence of image names"};
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  std::vector<std::string> names;
  for (const auto& item : n) {
    std::filesystem::path p(static_cast<std::string>(item));
    names.push_back(p.is_absolute() ? p.string() : (dir / p).string());
  }
  if (names.size() % 2 != 0) {
    throw BadInput{path + ": " + std::to_string(names.size()) + " names: expected pairs (left, right, ...)"};
  }
  std::vector<ImagePair> pairs;
  for (size_t i = 0; i + 1 < names.size(); i += 2) pairs.push_back({names[i], names[i + 1]});
  return pairs;
}

std::vector<ImagePair> pairs_from_globs(const std::string& left, const std::string& right) {
  const std::vector<std::string> l = glob_sorted(left), r = glob_sorted(right);
  if (l.empty()) throw BadInput{"--left '" + left + "' matches no file"};
  if (l.size() != r.size()) {
    throw BadInput{"--left '" + left + "' matches " + std::to_string(l.size()) + " files, --right '" + right +
                   "' " + std::to_string(r.size()) + ": expected as many"};
  }
  std::vector<ImagePair> pairs;
  for (size_t i = 0; i < l.size(); ++i) pairs.push_back({l[i], r[i]});
  return pairs;
}

/// The sample's corner search: the image, then twice its size; sub-pixel refinement.
bool find_corners(const cv::Mat& img, cv::Size board, std::vector<cv::Point2f>& corners) {
  bool found = false;
  for (int scale = 1; scale <= 2 && !found; ++scale) {
    cv::Mat timg = img;
    if (scale > 1) cv::resize(img, timg, cv::Size(), scale, scale, cv::INTER_LINEAR_EXACT);
    found = cv::findChessboardCorners(timg, board, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (found && scale > 1) {
      for (auto& c : corners) c *= 1.0f / static_cast<float>(scale);
    }
  }
  if (found) {
    cv::cornerSubPix(img, corners, cv::Size(11, 11), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01));
  }
  return found;
}

struct Detections {
  cv::Size image_size;
  std::vector<std::vector<cv::Point2f>> points[2];
};

Detections detect(const std::vector<ImagePair>& pairs, cv::Size board) {
  Detections d;
  for (const ImagePair& pair : pairs) {
    std::vector<cv::Point2f> corners[2];
    bool found = true;
    const std::string* names[2] = {&pair.left, &pair.right};
    for (int k = 0; k < 2; ++k) {
      const cv::Mat img = cv::imread(*names[k], cv::IMREAD_GRAYSCALE);
      if (img.empty()) throw BadInput{*names[k] + ": cannot be read as an image"};
      if (d.image_size.empty()) d.image_size = img.size();
      if (img.size() != d.image_size) {
        throw BadInput{*names[k] + ": " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                       " px, the first image " + std::to_string(d.image_size.width) + "x" +
                       std::to_string(d.image_size.height) + ": all images must have one size"};
      }
      found = found && find_corners(img, board, corners[k]);
    }
    std::cout << (found ? "  board found: " : "  board NOT found (pair skipped): ") << pair.left << " " << pair.right
              << "\n";
    if (!found) continue;
    for (int k = 0; k < 2; ++k) d.points[k].push_back(corners[k]);
  }
  return d;
}

struct Result {
  cv::Mat K[2], D[2], R, T, E, F;
  double rms_px = 0.0, epipolar_px = 0.0;
  cv::Mat R1, R2, P1, P2, Q;
};

/// The sample's quality check: the mean distance of each corner to the
/// epipolar line of its partner (undistorted points, both directions) [px].
double epipolar_error(const Detections& d, Result& r) {
  double err = 0.0;
  size_t n = 0;
  for (size_t i = 0; i < d.points[0].size(); ++i) {
    std::vector<cv::Point2f> und[2];
    std::vector<cv::Vec3f> lines[2];
    for (int k = 0; k < 2; ++k) {
      cv::undistortPoints(d.points[k][i], und[k], r.K[k], r.D[k], cv::noArray(), r.K[k]);
      cv::computeCorrespondEpilines(und[k], k + 1, r.F, lines[k]);
    }
    for (size_t j = 0; j < und[0].size(); ++j) {
      err += std::abs(und[0][j].x * lines[1][j][0] + und[0][j].y * lines[1][j][1] + lines[1][j][2]) +
             std::abs(und[1][j].x * lines[0][j][0] + und[1][j].y * lines[0][j][1] + lines[0][j][2]);
    }
    n += und[0].size();
  }
  return n > 0 ? err / static_cast<double>(n) : 0.0;
}

Result calibrate(const Detections& d, const Options& o) {
  std::vector<std::vector<cv::Point3f>> object(d.points[0].size());
  for (auto& view : object) {
    for (int j = 0; j < o.board_height; ++j) {
      for (int k = 0; k < o.board_width; ++k) {
        view.emplace_back(static_cast<float>(k * o.square_size_m), static_cast<float>(j * o.square_size_m), 0.0f);
      }
    }
  }
  Result r;
  for (int k = 0; k < 2; ++k) {
    r.K[k] = cv::initCameraMatrix2D(object, d.points[k], d.image_size, 0);
    r.D[k] = cv::Mat::zeros(1, 5, CV_64F);  // five coefficients: never the rational model
  }
  r.rms_px = cv::stereoCalibrate(object, d.points[0], d.points[1], r.K[0], r.D[0], r.K[1], r.D[1], d.image_size,
                                 r.R, r.T, r.E, r.F, model_flags(o.model),
                                 cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-5));
  r.epipolar_px = epipolar_error(d, r);
  // As the sample (alpha 1: every source pixel kept).
  cv::stereoRectify(r.K[0], r.D[0], r.K[1], r.D[1], d.image_size, r.R, r.T, r.R1, r.R2, r.P1, r.P2, r.Q,
                    cv::CALIB_ZERO_DISPARITY, 1, d.image_size);
  return r;
}

gaze::CameraIntrinsics camera_of(const cv::Mat& K, const cv::Mat& D, cv::Size size) {
  gaze::CameraIntrinsics c;
  c.width_px = size.width;
  c.height_px = size.height;
  c.fx_px = K.at<double>(0, 0);
  c.fy_px = K.at<double>(1, 1);
  c.cx_px = K.at<double>(0, 2);
  c.cy_px = K.at<double>(1, 2);
  for (int i = 0; i < 5; ++i) c.dist[static_cast<size_t>(i)] = D.at<double>(i);
  return c;
}

template <int Rows, int Cols>
Eigen::Matrix<double, Rows, Cols> eigen_of(const cv::Mat& m) {
  Eigen::Matrix<double, Rows, Cols> e;
  for (int i = 0; i < Rows; ++i) {
    for (int j = 0; j < Cols; ++j) e(i, j) = m.at<double>(i, j);
  }
  return e;
}

cv::FileStorage open_for_writing(const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw gaze::CalibrationError(path + ": (file): cannot be written");
  return fs;
}

void write_outputs(const Result& r, const Detections& d, const Options& o) {
  const std::filesystem::path dir(o.output_dir);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw gaze::CalibrationError(o.output_dir + ": (folder): cannot be made: " + ec.message());
  {
    cv::FileStorage fs = open_for_writing((dir / "stereo_calibration.yml").string());
    fs << "image_width" << d.image_size.width << "image_height" << d.image_size.height;
    fs << "M1" << r.K[0] << "D1" << r.D[0] << "M2" << r.K[1] << "D2" << r.D[1] << "R" << r.R << "T" << r.T;
    fs << "rms" << r.rms_px << "epipolar_error_px" << r.epipolar_px;
    fs << "pairs" << static_cast<int>(d.points[0].size()) << "board_width" << o.board_width << "board_height"
       << o.board_height << "square_size_m" << o.square_size_m << "distortion_model" << o.model;
  }
  {
    cv::FileStorage fs = open_for_writing((dir / "intrinsics.yml").string());
    fs << "M1" << r.K[0] << "D1" << r.D[0] << "M2" << r.K[1] << "D2" << r.D[1];
  }
  {
    cv::FileStorage fs = open_for_writing((dir / "extrinsics.yml").string());
    fs << "R" << r.R << "T" << r.T << "R1" << r.R1 << "R2" << r.R2 << "P1" << r.P1 << "P2" << r.P2 << "Q" << r.Q;
  }
  gaze::StereoCalibration cal;
  cal.left = camera_of(r.K[0], r.D[0], d.image_size);
  cal.right = camera_of(r.K[1], r.D[1], d.image_size);
  cal.R = eigen_of<3, 3>(r.R);
  cal.T_m = eigen_of<3, 1>(r.T);
  cal.rms_px = r.rms_px;
  gaze::StereoRectification rect;
  rect.R1 = eigen_of<3, 3>(r.R1);
  rect.R2 = eigen_of<3, 3>(r.R2);
  rect.P1 = eigen_of<3, 4>(r.P1);
  rect.P2 = eigen_of<3, 4>(r.P2);
  gaze::save_ros_camera_info(cal, rect, (dir / "left.yaml").string(), (dir / "right.yaml").string());
}

void report(const Result& r, const Detections& d) {
  const double baseline_m = cv::norm(r.T);
  std::cout << d.points[0].size() << " pairs used, image " << d.image_size.width << "x" << d.image_size.height
            << " px\n";
  std::cout << "RMS reprojection error = " << r.rms_px << " px\n";
  std::cout << "average epipolar err = " << r.epipolar_px << " px\n";
  std::cout << "left:  fx " << r.K[0].at<double>(0, 0) << " fy " << r.K[0].at<double>(1, 1) << " cx "
            << r.K[0].at<double>(0, 2) << " cy " << r.K[0].at<double>(1, 2) << " px, D " << r.D[0] << "\n";
  std::cout << "right: fx " << r.K[1].at<double>(0, 0) << " fy " << r.K[1].at<double>(1, 1) << " cx "
            << r.K[1].at<double>(0, 2) << " cy " << r.K[1].at<double>(1, 2) << " px, D " << r.D[1] << "\n";
  std::cout << "T = " << r.T.t() << " m, baseline " << baseline_m << " m\n";
}

int run(const Options& o) {
  const std::vector<ImagePair> pairs =
      o.list_path.empty() ? pairs_from_globs(o.left_glob, o.right_glob) : pairs_from_list(o.list_path);
  if (pairs.empty()) throw BadInput{"no image pairs given"};
  const cv::Size board(o.board_width, o.board_height);
  std::cout << pairs.size() << " image pairs, board " << o.board_width << "x" << o.board_height
            << " inner corners, square " << o.square_size_m << " m\n";
  const Detections d = detect(pairs, board);
  const int found = static_cast<int>(d.points[0].size());
  if (found < o.min_pairs) {
    throw BadInput{"the board was found in both images of " + std::to_string(found) + " of " +
                   std::to_string(pairs.size()) + " pairs: at least " + std::to_string(o.min_pairs) +
                   " needed (--min-pairs)"};
  }
  const Result r = calibrate(d, o);
  report(r, d);
  write_outputs(r, d, o);
  std::cout << "written: " << o.output_dir
            << "/{stereo_calibration.yml, intrinsics.yml, extrinsics.yml, left.yaml, right.yaml}\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gaze_calibrate: stereo calibration of the camera pair from chessboard image pairs (OpenCV)"};
  app.set_version_flag("--version", gaze::version_line("gaze_calibrate"));
  Options o;
  auto* list = app.add_option("--list", o.list_path,
                              "OpenCV image list (as the sample's stereo_calib.xml: left, right, left, right...; "
                              "relative names from the list's folder)");
  auto* left = app.add_option("--left", o.left_glob, "glob of the left images (sorted by name, paired with --right)");
  auto* right = app.add_option("--right", o.right_glob, "glob of the right images");
  list->excludes(left)->excludes(right);
  left->needs(right);
  right->needs(left);
  app.add_option("--board-width", o.board_width, "inner corners along the board's rows")
      ->capture_default_str()->check(CLI::Range(2, 100));
  app.add_option("--board-height", o.board_height, "inner corners along the board's columns")
      ->capture_default_str()->check(CLI::Range(2, 100));
  app.add_option("--square-size-m", o.square_size_m, "side of one board square [m] (T comes out in metres)")
      ->capture_default_str()
      ->check(CLI::Range(1e-4, 10.0));
  app.add_option("--model", o.model,
                 "distortion estimated: k1k2 (the sample's, default; p1 = p2 = k3 = 0), k1k2k3, full (k1 k2 p1 p2 k3)")
      ->capture_default_str()
      ->check(CLI::IsMember({"k1k2", "k1k2k3", "full"}));
  app.add_option("--min-pairs", o.min_pairs, "fewest pairs with the board found in both images")
      ->capture_default_str()
      ->check(CLI::Range(2, 1000));
  app.add_option("--output-dir", o.output_dir, "folder of the files written (made if it does not exist)")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version: 0; an option CLI11 refuses is bad input too.
    return app.exit(e) == 0 ? 0 : kExitBadInput;
  }
  if (o.list_path.empty() && o.left_glob.empty()) {
    std::cerr << "gaze_calibrate: give --list FILE or --left GLOB --right GLOB (--help)\n";
    return kExitBadInput;
  }
  try {
    return run(o);
  } catch (const BadInput& e) {
    std::cerr << "gaze_calibrate: bad input: " << e.what << "\n";
    return kExitBadInput;
  } catch (const gaze::CalibrationError& e) {
    std::cerr << "gaze_calibrate: " << e.what() << "\n";
    return kExitWrite;
  } catch (const cv::Exception& e) {
    std::cerr << "gaze_calibrate: OpenCV: " << e.what() << "\n";
    return kExitWrite;
  }
}
