// The stereo calibration's files (gaze/stereo_camera.hpp): OpenCV
// FileStorage YAML and ROS camera_info YAML, read with yaml-cpp (no OpenCV
// here), written by hand to 17 significant digits so that a round trip is exact.
#include "gaze/stereo_camera.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

namespace gaze {

namespace {

/// |R^T R - I| (largest element) above which R is not a rotation. Files
/// carry 8 (ROS tools) to 17 (OpenCV) significant digits: 1e-4 accepts both
/// and refuses anything that is not a rotation.
constexpr double kRotationTolerance = 1e-4;
/// A baseline below this is no stereo pair [m].
constexpr double kMinBaselineM = 1e-6;

/// One parsed file and its name, for the messages.
struct Doc {
  std::string file;
  YAML::Node root;
};

[[noreturn]] void fail(const std::string& file, const std::string& key, const std::string& what) {
  throw CalibrationError(file + ": " + key + ": " + what);
}

/// Reads a YAML file; OpenCV's "%YAML:1.0" first line (not YAML 1.2) is dropped.
Doc read_yaml(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path, "(file)", "cannot be opened");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  if (text.rfind("%YAML", 0) == 0) {
    const size_t eol = text.find('\n');
    text = eol == std::string::npos ? std::string() : "#" + text.substr(0, eol) + text.substr(eol);
  }
  if (text.rfind("<?xml", 0) == 0) fail(path, "(file)", "OpenCV XML is not read here: write the calibration as YAML");
  Doc d{path, {}};
  try {
    d.root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail(path, "(file)", std::string("not YAML: ") + e.what());
  }
  if (!d.root.IsMap()) fail(path, "(file)", "not a YAML map of keys (empty or not a calibration file)");
  return d;
}

bool has(const Doc& d, const std::string& key) { return static_cast<bool>(d.root[key]); }

double to_double(const Doc& d, const std::string& key, const YAML::Node& n) {
  double v = 0.0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v)) fail(d.file, key, "not a number: '" + n.Scalar() + "'");
  if (!std::isfinite(v)) fail(d.file, key, "not finite");
  return v;
}

int read_int(const Doc& d, const std::string& key, const YAML::Node& n) {
  int v = 0;
  if (!n.IsScalar() || !YAML::convert<int>::decode(n, v)) fail(d.file, key, "not an integer: '" + n.Scalar() + "'");
  return v;
}

double read_scalar(const Doc& d, const std::string& key) {
  if (!has(d, key)) fail(d.file, key, "missing");
  return to_double(d, key, d.root[key]);
}

/// A matrix: OpenCV's !!opencv-matrix {rows, cols, dt, data} or ROS's
/// {rows, cols, data}. rows/cols < 0: any. Row-major.
Eigen::MatrixXd read_matrix(const Doc& d, const std::string& key, int rows, int cols) {
  const YAML::Node n = d.root[key];
  if (!n) fail(d.file, key, "missing");
  if (!n.IsMap()) fail(d.file, key, "not a matrix (a map with rows, cols, data)");
  for (const char* f : {"rows", "cols", "data"}) {
    if (!n[f]) fail(d.file, key, std::string("malformed matrix: no '") + f + "'");
  }
  const int r = read_int(d, key + ".rows", n["rows"]);
  const int c = read_int(d, key + ".cols", n["cols"]);
  if (n["dt"] && n["dt"].IsScalar() && n["dt"].Scalar() != "d" && n["dt"].Scalar() != "f") {
    fail(d.file, key, "element type dt '" + n["dt"].Scalar() + "': expected d or f");
  }
  if ((rows >= 0 && r != rows) || (cols >= 0 && c != cols) || r <= 0 || c <= 0) {
    fail(d.file, key,
         "expected " + (rows < 0 ? std::string("N") : std::to_string(rows)) + "x" +
             (cols < 0 ? std::string("N") : std::to_string(cols)) + ", got " + std::to_string(r) + "x" +
             std::to_string(c));
  }
  const YAML::Node data = n["data"];
  if (!data.IsSequence()) fail(d.file, key, "malformed matrix: data is not a list");
  if (data.size() != static_cast<size_t>(r) * static_cast<size_t>(c)) {
    fail(d.file, key,
         "malformed matrix: " + std::to_string(r) + "x" + std::to_string(c) + " needs " + std::to_string(r * c) +
             " numbers, data has " + std::to_string(data.size()));
  }
  Eigen::MatrixXd m(r, c);
  for (int i = 0; i < r; ++i) {
    for (int j = 0; j < c; ++j) m(i, j) = to_double(d, key, data[static_cast<size_t>(i * c + j)]);
  }
  return m;
}

/// A vector of n elements written as 1xn or nx1.
Eigen::VectorXd read_vector(const Doc& d, const std::string& key, int n) {
  Eigen::MatrixXd m = read_matrix(d, key, -1, -1);
  if (m.rows() != 1 && m.cols() != 1) fail(d.file, key, "expected a vector (1xN or Nx1), got a matrix");
  if (n >= 0 && m.size() != n) {
    fail(d.file, key, "expected " + std::to_string(n) + " elements, got " + std::to_string(m.size()));
  }
  return Eigen::Map<Eigen::VectorXd>(m.data(), m.size());
}

/// OpenCV's distortion, 4, 5, 8, 12 or 14 coefficients, to the core's five.
std::array<double, 5> read_distortion(const Doc& d, const std::string& key) {
  const Eigen::VectorXd v = read_vector(d, key, -1);
  const auto n = v.size();
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14) {
    fail(d.file, key, "expected 4, 5, 8, 12 or 14 distortion coefficients, got " + std::to_string(n));
  }
  for (Eigen::Index i = 5; i < n; ++i) {
    if (v(i) != 0.0) {
      fail(d.file, key,
           "coefficient " + std::to_string(i + 1) + " of " + std::to_string(n) + " (k4, k5, k6, s1..s4, tau) is " +
               std::to_string(v(i)) + ": only k1, k2, p1, p2, k3 are supported (calibrate without CALIB_RATIONAL_MODEL)");
    }
  }
  std::array<double, 5> out{};
  for (Eigen::Index i = 0; i < std::min<Eigen::Index>(n, 5); ++i) out[static_cast<size_t>(i)] = v(i);
  return out;
}

/// One camera from its K and distortion, checked against its image size.
CameraIntrinsics camera_from(const Doc& d, const std::string& key_k, const Eigen::MatrixXd& K,
                             const std::array<double, 5>& dist, int width_px, int height_px) {
  CameraIntrinsics c;
  c.width_px = width_px;
  c.height_px = height_px;
  c.fx_px = K(0, 0);
  c.fy_px = K(1, 1);
  c.cx_px = K(0, 2);
  c.cy_px = K(1, 2);
  c.dist = dist;
  if (!(c.fx_px > 0.0) || !(c.fy_px > 0.0)) {
    fail(d.file, key_k, "focal lengths fx " + std::to_string(c.fx_px) + ", fy " + std::to_string(c.fy_px) +
                            " px: expected > 0");
  }
  if (std::abs(K(0, 1)) > 1e-9 * c.fx_px) fail(d.file, key_k, "skew " + std::to_string(K(0, 1)) + ": expected 0");
  if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    fail(d.file, key_k, "not an intrinsic matrix [fx 0 cx; 0 fy cy; 0 0 1]");
  }
  if (c.cx_px < 0.0 || c.cx_px > width_px || c.cy_px < 0.0 || c.cy_px > height_px) {
    fail(d.file, key_k,
         "principal point (" + std::to_string(c.cx_px) + ", " + std::to_string(c.cy_px) + ") px outside the " +
             std::to_string(width_px) + "x" + std::to_string(height_px) + " image");
  }
  return c;
}

void check_rotation(const std::string& file, const std::string& key, const Eigen::Matrix3d& R) {
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (err > kRotationTolerance || R.determinant() < 0.0) {
    fail(file, key,
         "not a rotation (|R^T R - I| = " + std::to_string(err) + ", det " + std::to_string(R.determinant()) +
             "; tolerance " + std::to_string(kRotationTolerance) + ")");
  }
}

void check_translation(const std::string& file, const std::string& key, const Eigen::Vector3d& T) {
  if (T.norm() < kMinBaselineM) fail(file, key, "zero baseline (|T| < 1e-6 m)");
}

/// The image size: the file's (image_width/image_height, or imageSize [w, h])
/// or the caller's; both given must agree. `prefix` is "" or "right_".
std::pair<int, int> image_size(const Doc& d, const std::string& prefix, int width_px, int height_px) {
  int w = 0, h = 0;
  std::string key = prefix + "image_width";
  if (has(d, prefix + "image_width") || has(d, prefix + "image_height")) {
    if (!has(d, prefix + "image_height")) fail(d.file, prefix + "image_height", "missing (image_width is given)");
    if (!has(d, prefix + "image_width")) fail(d.file, prefix + "image_width", "missing (image_height is given)");
    w = read_int(d, prefix + "image_width", d.root[prefix + "image_width"]);
    h = read_int(d, prefix + "image_height", d.root[prefix + "image_height"]);
  } else if (prefix.empty() && has(d, "imageSize")) {
    key = "imageSize";
    const YAML::Node n = d.root["imageSize"];
    if (!n.IsSequence() || n.size() != 2) fail(d.file, key, "expected [width, height]");
    w = read_int(d, key, n[0]);
    h = read_int(d, key, n[1]);
  } else if (width_px > 0 && height_px > 0) {
    return {width_px, height_px};
  } else if (!prefix.empty()) {
    return {0, 0};  // no right-camera size: the left one's
  } else {
    fail(d.file, "image_width",
         "missing: the file has no image size (image_width, image_height); give it to the loader "
         "(gaze_calibrate and save_stereo_calibration write it)");
  }
  // ROS's camera_info has 0 x 0 for "unknown".
  if (w == 0 && h == 0 && width_px > 0 && height_px > 0) return {width_px, height_px};
  if (w <= 0 || h <= 0) fail(d.file, key, std::to_string(w) + "x" + std::to_string(h) + ": expected > 0");
  if (width_px > 0 && height_px > 0 && (w != width_px || h != height_px)) {
    fail(d.file, key,
         "the file's image size " + std::to_string(w) + "x" + std::to_string(h) + " is not the given " +
             std::to_string(width_px) + "x" + std::to_string(height_px));
  }
  return {w, h};
}

/// Both cameras from one OpenCV document holding M1, D1, M2, D2.
void read_opencv_cameras(const Doc& d, int width_px, int height_px, StereoCalibration& cal) {
  const auto [w, h] = image_size(d, "", width_px, height_px);
  auto [wr, hr] = image_size(d, "right_", 0, 0);
  if (wr == 0) {  // no right_image_width: one size for both
    wr = w;
    hr = h;
  }
  cal.left = camera_from(d, "M1", read_matrix(d, "M1", 3, 3), read_distortion(d, "D1"), w, h);
  cal.right = camera_from(d, "M2", read_matrix(d, "M2", 3, 3), read_distortion(d, "D2"), wr, hr);
}

void read_opencv_extrinsics(const Doc& d, StereoCalibration& cal) {
  cal.R = read_matrix(d, "R", 3, 3);
  check_rotation(d.file, "R", cal.R);
  cal.T_m = read_vector(d, "T", 3);
  check_translation(d.file, "T", cal.T_m);
  if (has(d, "rms")) cal.rms_px = read_scalar(d, "rms");
}

/// One ROS camera_info: the camera, its rectification and projection.
CameraIntrinsics read_ros_camera(const Doc& d, int width_px, int height_px, Eigen::Matrix3d& rect,
                                 Eigen::Matrix<double, 3, 4>& proj) {
  const auto [w, h] = image_size(d, "", width_px, height_px);
  if (has(d, "distortion_model")) {
    const std::string model = d.root["distortion_model"].Scalar();
    if (model != "plumb_bob" && model != "rational_polynomial") {
      fail(d.file, "distortion_model", "'" + model + "': expected plumb_bob (or rational_polynomial with k4..k6 = 0)");
    }
  }
  const CameraIntrinsics c = camera_from(d, "camera_matrix", read_matrix(d, "camera_matrix", 3, 3),
                                         read_distortion(d, "distortion_coefficients"), w, h);
  rect = read_matrix(d, "rectification_matrix", 3, 3);
  check_rotation(d.file, "rectification_matrix", rect);
  proj = read_matrix(d, "projection_matrix", 3, 4);
  if (!(proj(0, 0) > 0.0) || !(proj(1, 1) > 0.0)) fail(d.file, "projection_matrix", "focal lengths must be > 0");
  return c;
}

StereoCalibration load_ros_pair(const Doc& l, const Doc& r, int width_px, int height_px) {
  StereoCalibration cal;
  Eigen::Matrix3d R1, R2;
  Eigen::Matrix<double, 3, 4> P1, P2;
  cal.left = read_ros_camera(l, width_px, height_px, R1, P1);
  cal.right = read_ros_camera(r, width_px, height_px, R2, P2);
  // Rectified frames: R1 X_left = R2 X_right - (Tx, Ty, 0), X_right = R X_left + T.
  cal.R = R2.transpose() * R1;
  cal.T_m = R2.transpose() * Eigen::Vector3d(P2(0, 3) / P2(0, 0), P2(1, 3) / P2(1, 1), 0.0);
  check_translation(r.file, "projection_matrix", cal.T_m);
  return cal;
}

// ---- writing ----

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string data_list(const double* v, int n) {
  std::string s = "[ ";
  for (int i = 0; i < n; ++i) s += num(v[i]) + (i + 1 < n ? ", " : " ");
  return s + "]";
}

template <typename M>
std::string row_major(const M& m) {
  std::vector<double> v;
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) v.push_back(m(i, j));
  }
  return data_list(v.data(), static_cast<int>(v.size()));
}

Eigen::Matrix3d K_of(const CameraIntrinsics& c) {
  Eigen::Matrix3d K;
  K << c.fx_px, 0.0, c.cx_px, 0.0, c.fy_px, c.cy_px, 0.0, 0.0, 1.0;
  return K;
}

template <typename M>
std::string opencv_matrix(const std::string& key, const M& m) {
  return key + ": !!opencv-matrix\n   rows: " + std::to_string(m.rows()) + "\n   cols: " + std::to_string(m.cols()) +
         "\n   dt: d\n   data: " + row_major(m) + "\n";
}

template <typename M>
std::string ros_matrix(const std::string& key, const M& m) {
  return key + ":\n  rows: " + std::to_string(m.rows()) + "\n  cols: " + std::to_string(m.cols()) +
         "\n  data: " + row_major(m) + "\n";
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) fail(path, "(file)", "cannot be written");
  out << text;
  out.close();
  if (!out) fail(path, "(file)", "write failed");
}

std::string ros_camera_info(const CameraIntrinsics& c, const std::string& name, const Eigen::Matrix3d& rect,
                            const Eigen::Matrix<double, 3, 4>& proj) {
  const Eigen::Matrix<double, 1, 5> D = Eigen::Map<const Eigen::Matrix<double, 1, 5>>(c.dist.data());
  return "image_width: " + std::to_string(c.width_px) + "\nimage_height: " + std::to_string(c.height_px) +
         "\ncamera_name: " + name + "\n" + ros_matrix("camera_matrix", K_of(c)) +
         "distortion_model: plumb_bob\n" + ros_matrix("distortion_coefficients", D) +
         ros_matrix("rectification_matrix", rect) + ros_matrix("projection_matrix", proj);
}

}  // namespace

StereoCalibration load_stereo_calibration(const std::string& path, const std::string& path2, int width_px,
                                          int height_px) {
  if ((width_px > 0) != (height_px > 0) || width_px < 0 || height_px < 0) {
    fail(path, "(image size)", "the given size " + std::to_string(width_px) + "x" + std::to_string(height_px) +
                                   " must be both > 0 or both 0");
  }
  const Doc first = read_yaml(path);
  StereoCalibration cal;
  if (path2.empty()) {
    read_opencv_cameras(first, width_px, height_px, cal);
    read_opencv_extrinsics(first, cal);
    cal.source = path;
  } else {
    const Doc second = read_yaml(path2);
    if (has(first, "camera_matrix")) {
      cal = load_ros_pair(first, second, width_px, height_px);
    } else {
      read_opencv_cameras(first, width_px, height_px, cal);
      read_opencv_extrinsics(second, cal);
    }
    cal.source = path + " + " + path2;
  }
  return cal;
}

void save_stereo_calibration(const StereoCalibration& cal, const std::string& path) {
  const Eigen::Matrix<double, 1, 5> D1 = Eigen::Map<const Eigen::Matrix<double, 1, 5>>(cal.left.dist.data());
  const Eigen::Matrix<double, 1, 5> D2 = Eigen::Map<const Eigen::Matrix<double, 1, 5>>(cal.right.dist.data());
  std::string text = "%YAML:1.0\n---\n";
  text += "image_width: " + std::to_string(cal.left.width_px) + "\nimage_height: " + std::to_string(cal.left.height_px) +
          "\n";
  if (cal.right.width_px != cal.left.width_px || cal.right.height_px != cal.left.height_px) {
    text += "right_image_width: " + std::to_string(cal.right.width_px) +
            "\nright_image_height: " + std::to_string(cal.right.height_px) + "\n";
  }
  text += opencv_matrix("M1", K_of(cal.left)) + opencv_matrix("D1", D1) + opencv_matrix("M2", K_of(cal.right)) +
          opencv_matrix("D2", D2) + opencv_matrix("R", cal.R) + opencv_matrix("T", cal.T_m);
  text += "rms: " + num(cal.rms_px) + "\n";
  write_file(path, text);
}

StereoRectification stereo_rectification(const StereoCalibration& cal) {
  // cv::stereoRectify (Bouguet): half of R's rotation to each camera, then
  // the rotation that brings the baseline onto the x (or y) axis.
  const Eigen::AngleAxisd om(cal.R);
  const Eigen::Matrix3d r_r = Eigen::AngleAxisd(-0.5 * om.angle(), om.axis()).toRotationMatrix();
  const Eigen::Vector3d t = r_r * cal.T_m;
  const int idx = std::abs(t.x()) > std::abs(t.y()) ? 0 : 1;
  Eigen::Vector3d uu = Eigen::Vector3d::Zero();
  uu(idx) = t(idx) > 0.0 ? 1.0 : -1.0;
  const Eigen::Vector3d ww = t.cross(uu);
  const double nw = ww.norm();
  Eigen::Matrix3d wR = Eigen::Matrix3d::Identity();
  if (nw > 0.0) wR = Eigen::AngleAxisd(std::acos(std::abs(t(idx)) / t.norm()), ww / nw).toRotationMatrix();
  StereoRectification out;
  out.R1 = wR * r_r.transpose();
  out.R2 = wR * r_r;
  const Eigen::Vector3d t_rect = out.R2 * cal.T_m;
  const double f = std::min({cal.left.fx_px, cal.left.fy_px, cal.right.fx_px, cal.right.fy_px});
  const double cx = 0.5 * (cal.left.cx_px + cal.right.cx_px), cy = 0.5 * (cal.left.cy_px + cal.right.cy_px);
  out.P1 << f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0;
  out.P2 = out.P1;
  out.P2(idx, 3) = t_rect(idx) * f;
  return out;
}

void save_ros_camera_info(const StereoCalibration& cal, const std::string& left_path, const std::string& right_path,
                          const std::string& left_name, const std::string& right_name) {
  save_ros_camera_info(cal, stereo_rectification(cal), left_path, right_path, left_name, right_name);
}

void save_ros_camera_info(const StereoCalibration& cal, const StereoRectification& rect, const std::string& left_path,
                          const std::string& right_path, const std::string& left_name, const std::string& right_name) {
  write_file(left_path, ros_camera_info(cal.left, left_name, rect.R1, rect.P1));
  write_file(right_path, ros_camera_info(cal.right, right_name, rect.R2, rect.P2));
}

}  // namespace gaze
