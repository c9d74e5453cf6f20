#include "gaze/vision/stereo_detector.hpp"

#include "gaze/vision/detail/blob_ops.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace gaze::vision {

using detail::Component;

const char* to_string(DetectReject r) {
  switch (r) {
    case DetectReject::kNoBlob: return "no blob";
    case DetectReject::kAmbiguous: return "ambiguous";
    case DetectReject::kEpipolar: return "epipolar";
    case DetectReject::kDisparity: return "disparity";
    case DetectReject::kBadFrame: return "bad frame";
    case DetectReject::kBorder: return "cut by the border";
    case DetectReject::kCount: break;
  }
  return "?";
}

namespace {

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

[[noreturn]] void bad(const std::string& field, const std::string& expected, double got) {
  throw std::invalid_argument("detector params: " + field + ": expected " + expected + ", got " + num(got));
}

void check_range(const std::string& field, double v, double lo, double hi) {
  if (!std::isfinite(v) || v < lo || v > hi) bad(field, num(lo) + " .. " + num(hi), v);
}

void validate_class(const ColourClass& c, size_t k) {
  const std::string f = "classes[" + std::to_string(k) + "] (" + c.name + ").";
  check_range(f + "h_lo", c.h_lo, 0, 179);
  check_range(f + "h_hi", c.h_hi, 0, 179);
  check_range(f + "s_lo", c.s_lo, 0, 255);
  check_range(f + "s_hi", c.s_hi, c.s_lo, 255);
  check_range(f + "v_lo", c.v_lo, 0, 255);
  check_range(f + "v_hi", c.v_hi, c.v_lo, 255);
}

}  // namespace

void validate(const DetectorParams& p) {
  if (p.classes.empty() || p.classes.size() > static_cast<size_t>(detail::kMaxClasses)) {
    bad("classes (count)", "1 .. " + std::to_string(detail::kMaxClasses), static_cast<double>(p.classes.size()));
  }
  for (size_t k = 0; k < p.classes.size(); ++k) {
    validate_class(p.classes[k], k);
    for (size_t j = 0; j < k; ++j) {
      if (p.classes[j].target_id == p.classes[k].target_id) {
        bad("classes[" + std::to_string(k) + "].target_id", "distinct from classes[" + std::to_string(j) + "]'s",
            p.classes[k].target_id);
      }
    }
  }
  check_range("open_px", p.open_px, 0, detail::kMaxMorphPx);
  check_range("close_px", p.close_px, 0, detail::kMaxMorphPx);
  check_range("min_area_px", p.min_area_px, 1.0, 1e7);
  check_range("max_area_px", p.max_area_px, p.min_area_px, 1e7);
  check_range("min_circularity", p.min_circularity, 0.0, 1.0);
  check_range("max_epipolar_px", p.max_epipolar_px, 1e-3, 1e3);
  check_range("min_disparity_px", p.min_disparity_px, 0.0, 1e4);
  check_range("max_disparity_px", p.max_disparity_px, p.min_disparity_px + 1e-9, 1e4);
  check_range("pixel_sigma_px", p.pixel_sigma_px, 1e-6, 100.0);
  check_range("roi_half_px", p.roi_half_px, 8, 4096);
  check_range("lost_after_frames", p.lost_after_frames, 0, 1000000);
  check_range("ambiguous_area_ratio", p.ambiguous_area_ratio, 0.0, 0.999);
}

cv::Mat camera_matrix(const CameraIntrinsics& c) {
  return (cv::Mat_<double>(3, 3) << c.fx_px, 0.0, c.cx_px, 0.0, c.fy_px, c.cy_px, 0.0, 0.0, 1.0);
}

cv::Mat distortion(const CameraIntrinsics& c) {
  return (cv::Mat_<double>(1, 5) << c.dist[0], c.dist[1], c.dist[2], c.dist[3], c.dist[4]);
}

// ---------------------------------------------------------------- triangulation

namespace {

/// cvTriangulatePoints on normalized points: the null vector of the 4x4 DLT
/// matrix. False when the point is at infinity or behind either camera.
bool dlt(const Eigen::Vector2d& xl, const Eigen::Vector2d& xr, const Eigen::Matrix3d& R, const Eigen::Vector3d& T,
         Eigen::Vector3d& p) {
  Eigen::Matrix<double, 3, 4> P2;
  P2.leftCols<3>() = R;
  P2.col(3) = T;
  Eigen::Matrix4d A;
  A << -1.0, 0.0, xl.x(), 0.0,  //
      0.0, -1.0, xl.y(), 0.0,   //
      xr.x() * P2.row(2) - P2.row(0), xr.y() * P2.row(2) - P2.row(1);
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (std::abs(X(3)) < 1e-12 * X.head<3>().norm()) return false;
  p = X.head<3>() / X(3);
  return p.z() > 0.0 && (R * p + T).z() > 0.0;
}

bool triangulate_px(const StereoCalibration& cal, const Eigen::Matrix3d& R, const Eigen::Vector3d& T,
                    const Eigen::Vector4d& uv, Eigen::Vector3d& p) {
  return dlt(cal.left.undistort(uv.head<2>()), cal.right.undistort(uv.tail<2>()), R, T, p);
}

/// The same rows with X4 = 1, solved by least squares (3 x 3 normal
/// equations): the DLT's point to second order in the residual, so the same
/// first derivatives, for a fraction of an SVD. Used for the Jacobian only.
Eigen::Vector3d linear_px(const StereoCalibration& cal, const Eigen::Matrix3d& R, const Eigen::Vector3d& T,
                          const Eigen::Vector4d& uv) {
  const Eigen::Vector2d xl = cal.left.undistort(uv.head<2>()), xr = cal.right.undistort(uv.tail<2>());
  Eigen::Matrix<double, 4, 3> A;
  Eigen::Vector4d b;
  A << -1.0, 0.0, xl.x(), 0.0, -1.0, xl.y(), xr.x() * R.row(2) - R.row(0), xr.y() * R.row(2) - R.row(1);
  b << 0.0, 0.0, -(xr.x() * T.z() - T.x()), -(xr.y() * T.z() - T.y());
  return (A.transpose() * A).ldlt().solve(A.transpose() * b);
}

Eigen::Matrix3d skew(const Eigen::Vector3d& t) {
  Eigen::Matrix3d s;
  s << 0.0, -t.z(), t.y(), t.z(), 0.0, -t.x(), -t.y(), t.x(), 0.0;
  return s;
}

}  // namespace

bool triangulate(const StereoCalibration& cal, const Eigen::Matrix3d& R, const Eigen::Vector3d& T_m,
                 const Eigen::Vector2d& uv_left_px, const Eigen::Vector2d& uv_right_px, double pixel_sigma_px,
                 Eigen::Vector3d& p_left_m, Eigen::Matrix3d& cov_left_m2) {
  Eigen::Vector4d uv;
  uv << uv_left_px, uv_right_px;
  if (!triangulate_px(cal, R, T_m, uv, p_left_m)) return false;
  // Central differences: the solution is smooth in the pixels; h well above
  // the undistortion's convergence (1e-12) and well below the noise.
  constexpr double h = 1e-3;
  Eigen::Matrix<double, 3, 4> J;
  for (int i = 0; i < 4; ++i) {
    Eigen::Vector4d a = uv, b = uv;
    a(i) += h;
    b(i) -= h;
    J.col(i) = (linear_px(cal, R, T_m, a) - linear_px(cal, R, T_m, b)) / (2.0 * h);
  }
  cov_left_m2 = pixel_sigma_px * pixel_sigma_px * (J * J.transpose());
  return true;
}

// ---------------------------------------------------------------- the detector

namespace {

constexpr int kMaxBlobs = 64;    ///< accepted-size blobs kept per image and class
constexpr int kMaxWindows = 24;  ///< coarse candidates before the full search works on the whole frame
constexpr int kGrowIterations = 6;

struct Blob {
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  double area_px = 0.0;
  double circularity = 0.0;
  bool border = false;
  int first_x = 0, first_y = 0;
};

/// One class's track: its last detections (pixels, both images) and misses.
struct Track {
  bool have = false, have_prev = false;
  uint64_t f_last = 0, f_prev = 0;
  // Eigen's vectors are not zeroed by {}: say it.
  std::array<Eigen::Vector2d, 2> uv_last{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  std::array<Eigen::Vector2d, 2> uv_prev{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  std::array<double, 2> radius_px{};
  int misses = 0;
  bool external = false;
  Eigen::Vector3d p_external = Eigen::Vector3d::Zero();
  DetectReject last = DetectReject::kNoBlob;
};

cv::Rect clip(const cv::Rect& r, const cv::Size& s) { return r & cv::Rect(0, 0, s.width, s.height); }

}  // namespace

struct StereoDetector::Impl {
  Impl(const StereoCalibration& cal, const DetectorParams& p);

  /// Blobs of class k found in `rect` of `img` (grown until no blob is cut by a window edge).
  void process_window(const cv::Mat& img, int side, size_t k, cv::Rect rect);
  /// Blobs of class k in r: a coarse pass on every second pixel and row, then
  /// the full resolution in a window around each coarse candidate.
  void search(const cv::Mat& img, int side, size_t k, const cv::Rect& r, bool whole);
  bool select(const Eigen::Vector2d* pred, Blob& out, DetectReject& why) const;
  const cv::Mat& pipeline(const cv::Mat& img, int side, size_t k, const cv::Rect& rect);
  bool incomplete(const Component& c, const cv::Rect& rect, const cv::Size& img) const;
  bool predict(size_t k, int side, uint64_t frame, const Eigen::Matrix3d& R, const Eigen::Vector3d& T,
               Eigen::Vector2d& uv, double& half_px) const;

  DetectReject detect_class(size_t k, const cv::Mat* img, const Eigen::Matrix3d& R, const Eigen::Vector3d& T,
                            uint64_t frame, StereoPoint& pt, bool& full);
  DetectReject pair(const Blob* b, const Eigen::Matrix3d& R, const Eigen::Vector3d& T, StereoPoint& pt) const;
  void update_track(size_t k, uint64_t frame, const StereoPoint* pt, DetectReject why);

  StereoCalibration cal;  // copies: the detector may be moved
  DetectorParams params;
  int margin_px;  ///< how far the morphology reaches from a window edge [px]
  cv::Mat mask, tmp_a, tmp_b;
  detail::CoarseLut lut;
  std::array<cv::Mat, 2> coarse;  ///< class bits of every second pixel and row, per image
  std::array<bool, 2> coarse_ready{};
  std::array<cv::Mat, 2> fine_bits;  ///< exact class bits of the whole image, once a frame needs them
  std::array<bool, 2> fine_ready{};
  cv::Mat coarse_mask;
  detail::Morph open, close;
  detail::Labeler fine, coarse_labels;
  std::array<Blob, kMaxBlobs> blobs{};
  int n_blobs = 0;
  std::vector<Track> tracks;
};

StereoDetector::Impl::Impl(const StereoCalibration& c, const DetectorParams& p)
    : cal(c), params(p), margin_px(2 * p.open_px + 2 * p.close_px + 1), tracks(p.classes.size()) {
  const cv::Size big(std::max(c.left.width_px, c.right.width_px), std::max(c.left.height_px, c.right.height_px));
  mask.create(big, CV_8UC1);
  tmp_a.create(big, CV_8UC1);
  tmp_b.create(big, CV_8UC1);
  const cv::Size small((big.width + 1) / 2, (big.height + 1) / 2);
  for (auto& m : coarse) m.create(small, CV_8UC1);
  fine_bits[0].create(c.left.height_px, c.left.width_px, CV_8UC1);
  fine_bits[1].create(c.right.height_px, c.right.width_px, CV_8UC1);
  lut.init(p.classes.data(), static_cast<int>(p.classes.size()));
  coarse_mask.create(small, CV_8UC1);
  open.init(p.open_px, big);
  close.init(p.close_px, big);
  fine.init(big);
  coarse_labels.init(small);
}

const cv::Mat& StereoDetector::Impl::pipeline(const cv::Mat& img, int side, size_t k, const cv::Rect& rect) {
  if (fine_ready[static_cast<size_t>(side)]) {
    detail::bit_mask(fine_bits[static_cast<size_t>(side)], static_cast<int>(k), rect, mask);
  } else {
    detail::threshold(img, params.classes[k], lut, static_cast<int>(k), rect, mask);
  }
  cv::Mat* cur = &mask;
  if (open.radius() > 0) {
    open.erode(*cur, tmp_a, rect);
    open.dilate(tmp_a, tmp_b, rect);
    cur = &tmp_b;
  }
  if (close.radius() > 0) {
    close.dilate(*cur, tmp_a, rect);
    close.erode(tmp_a, *cur, rect);
  }
  fine.label(*cur, rect);
  return *cur;
}

bool StereoDetector::Impl::incomplete(const Component& c, const cv::Rect& r, const cv::Size& img) const {
  const int m = margin_px;
  return (r.x > 0 && c.x0 - r.x < m) || (r.y > 0 && c.y0 - r.y < m) ||
         (r.x + r.width < img.width && r.x + r.width - 1 - c.x1 < m) ||
         (r.y + r.height < img.height && r.y + r.height - 1 - c.y1 < m);
}

void StereoDetector::Impl::process_window(const cv::Mat& img, int side, size_t cls, cv::Rect rect) {
  const cv::Size size = img.size();
  const int grow_trigger = std::max(1, static_cast<int>(params.min_area_px / 4.0));
  const cv::Mat* final_mask = nullptr;
  for (int it = 0;; ++it) {
    final_mask = &pipeline(img, side, cls, rect);
    cv::Rect grown = rect;
    for (int k = 1; k <= fine.count(); ++k) {
      const Component& c = fine.component(k);
      if (c.area < grow_trigger || !incomplete(c, rect, size)) continue;
      // Cut by the window: widen around it by its own size (a blob larger than
      // the window is held after a few rounds), at least by the margin.
      const int w = c.x1 - c.x0 + 1, h = c.y1 - c.y0 + 1;
      const int m = std::max(margin_px + 2, std::max(w, h));
      grown |= clip(cv::Rect(c.x0 - m, c.y0 - m, w + 2 * m, h + 2 * m), size);
    }
    if (grown == rect || it + 1 >= kGrowIterations) break;
    rect = grown;
  }
  for (int k = 1; k <= fine.count(); ++k) {
    const Component& c = fine.component(k);
    if (c.area < params.min_area_px || c.area > params.max_area_px || incomplete(c, rect, size)) continue;
    bool seen = false;
    for (int i = 0; i < n_blobs && !seen; ++i) seen = blobs[static_cast<size_t>(i)].first_x == c.first_x &&
                                                     blobs[static_cast<size_t>(i)].first_y == c.first_y;
    if (seen || n_blobs >= kMaxBlobs) continue;
    Blob& b = blobs[static_cast<size_t>(n_blobs++)];
    b.uv = Eigen::Vector2d(static_cast<double>(c.sum_x) / c.area, static_cast<double>(c.sum_y) / c.area);
    b.area_px = c.area;
    b.first_x = c.first_x;
    b.first_y = c.first_y;
    b.border = c.x0 == 0 || c.y0 == 0 || c.x1 == size.width - 1 || c.y1 == size.height - 1;
    double perimeter = 0.0, contour_area = 0.0;
    detail::contour_of(*final_mask, rect, c, perimeter, contour_area);
    b.circularity = perimeter > 0.0 ? 4.0 * M_PI * contour_area / (perimeter * perimeter) : 0.0;
  }
}

void StereoDetector::Impl::search(const cv::Mat& img, int side, size_t k, const cv::Rect& r, bool whole) {
  const auto s = static_cast<size_t>(side);
  // The grid points (2i, 2j) inside r.
  const int i0 = (r.x + 1) / 2, j0 = (r.y + 1) / 2;
  const cv::Rect cr(i0, j0, (r.x + r.width - 1) / 2 - i0 + 1, (r.y + r.height - 1) / 2 - j0 + 1);
  if (cr.width <= 0 || cr.height <= 0) return;
  // The whole frame's class bits once per image and frame; a region of
  // interest's rewrites the same values where it lies.
  if (!whole || !coarse_ready[s]) detail::coarse_bits(img, lut, cr, coarse[s]);
  coarse_ready[s] = coarse_ready[s] || whole;
  detail::bit_mask(coarse[s], static_cast<int>(k), cr, coarse_mask);
  coarse_labels.label(coarse_mask, cr);
  // A blob of area A covers about A / 4 grid points; one of the smallest
  // accepted (min_area_px) at least min_area_px / 8.
  const int min_points = std::max(1, static_cast<int>(params.min_area_px / 8.0));
  const double max_points = params.max_area_px / 2.0;
  int windows = 0;
  for (int c = 1; c <= coarse_labels.count(); ++c) {
    const Component& cc = coarse_labels.component(c);
    if (cc.area >= min_points && cc.area <= max_points) ++windows;
  }
  if (windows > kMaxWindows) {
    // A cluttered image: the exact class bits of the whole image once (for
    // every class of this frame), then one fine pass over the region.
    if (!fine_ready[s]) {
      detail::exact_bits(img, params.classes.data(), static_cast<int>(params.classes.size()), lut,
                         cv::Rect(0, 0, img.cols, img.rows), fine_bits[s]);
      fine_ready[s] = true;
    }
    process_window(img, side, k, r);
    return;
  }
  const int m = margin_px + 2;
  for (int c = 1; c <= coarse_labels.count(); ++c) {
    const Component& cc = coarse_labels.component(c);
    if (cc.area < min_points || cc.area > max_points) continue;
    const cv::Rect w(2 * cc.x0 - 2 - m, 2 * cc.y0 - 2 - m, 2 * (cc.x1 - cc.x0) + 5 + 2 * m, 2 * (cc.y1 - cc.y0) + 5 + 2 * m);
    process_window(img, side, k, clip(w, img.size()));
  }
}

bool StereoDetector::Impl::select(const Eigen::Vector2d* pred, Blob& out, DetectReject& why) const {
  int best = -1, second = -1;
  double best_key = 0.0, second_key = 0.0;
  bool any_border = false;
  for (int i = 0; i < n_blobs; ++i) {
    const Blob& b = blobs[static_cast<size_t>(i)];
    if (b.border) {
      any_border = true;
      continue;
    }
    if (b.circularity < params.min_circularity) continue;
    // Nearest the prediction, else the largest.
    const double key = pred != nullptr ? (b.uv - *pred).norm() : -b.area_px;
    if (best < 0 || key < best_key) {
      second = best;
      second_key = best_key;
      best = i;
      best_key = key;
    } else if (second < 0 || key < second_key) {
      second = i;
      second_key = key;
    }
  }
  if (best < 0) {
    why = any_border ? DetectReject::kBorder : DetectReject::kNoBlob;
    return false;
  }
  const Blob& b1 = blobs[static_cast<size_t>(best)];
  if (second >= 0) {
    const Blob& b2 = blobs[static_cast<size_t>(second)];
    const bool same_size =
        std::abs(b1.area_px - b2.area_px) <= params.ambiguous_area_ratio * std::max(b1.area_px, b2.area_px);
    const bool same_distance = pred == nullptr || second_key - best_key < std::max(2.0, 0.25 * second_key);
    if (same_size && same_distance) {
      why = DetectReject::kAmbiguous;
      return false;
    }
  }
  out = b1;
  return true;
}

bool StereoDetector::Impl::predict(size_t k, int side, uint64_t frame, const Eigen::Matrix3d& R,
                                   const Eigen::Vector3d& T, Eigen::Vector2d& uv, double& half_px) const {
  const Track& t = tracks[k];
  const auto s = static_cast<size_t>(side);
  const CameraIntrinsics& cam = side == 0 ? cal.left : cal.right;
  half_px = params.roi_half_px + (t.have ? 2.0 * t.radius_px[s] : 0.0);
  if (t.external) {
    const Eigen::Vector3d p = side == 0 ? t.p_external : Eigen::Vector3d(R * t.p_external + T);
    if (!(p.z() > 1e-6)) return false;
    uv = cam.project(p);
  } else {
    if (!t.have) return false;
    uv = t.uv_last[s];
    if (t.have_prev && t.f_last > t.f_prev) {
      const Eigen::Vector2d v = (t.uv_last[s] - t.uv_prev[s]) / static_cast<double>(t.f_last - t.f_prev);
      uv += v * static_cast<double>(frame - t.f_last);
      half_px += v.norm();
    }
  }
  half_px = std::min(half_px, static_cast<double>(std::max(cam.width_px, cam.height_px)));
  return std::isfinite(uv.x()) && std::isfinite(uv.y());
}

DetectReject StereoDetector::Impl::pair(const Blob* b, const Eigen::Matrix3d& R, const Eigen::Vector3d& T,
                                        StereoPoint& pt) const {
  const Eigen::Vector2d xl = cal.left.undistort(b[0].uv), xr = cal.right.undistort(b[1].uv);
  // Epipolar line of the left point in the right image, in undistorted pixels:
  // x_r^T E x_l = 0 with E = [T]x R, taken to pixels by K_r^-T.
  const Eigen::Vector3d l = skew(T) * R * xl.homogeneous();
  const CameraIntrinsics& kr = cal.right;
  const Eigen::Vector3d line(l.x() / kr.fx_px, l.y() / kr.fy_px,
                             l.z() - kr.cx_px * l.x() / kr.fx_px - kr.cy_px * l.y() / kr.fy_px);
  const Eigen::Vector3d ur(kr.fx_px * xr.x() + kr.cx_px, kr.fy_px * xr.y() + kr.cy_px, 1.0);
  const double norm = std::hypot(line.x(), line.y());
  pt.epipolar_px = norm > 0.0 ? std::abs(line.dot(ur)) / norm : 0.0;
  if (!(pt.epipolar_px <= params.max_epipolar_px)) return DetectReject::kEpipolar;
  // Disparity: the right ray turned into the left frame, in left pixels along x.
  const Eigen::Vector3d ray = R.transpose() * xr.homogeneous();
  if (!(ray.z() > 0.0)) return DetectReject::kDisparity;
  const double disparity_px = cal.left.fx_px * (xl.x() - ray.x() / ray.z());
  if (!(disparity_px >= params.min_disparity_px && disparity_px <= params.max_disparity_px)) {
    return DetectReject::kDisparity;
  }
  if (!triangulate(cal, R, T, b[0].uv, b[1].uv, params.pixel_sigma_px, pt.p_left_m, pt.cov_left_m2)) {
    return DetectReject::kDisparity;
  }
  pt.uv_left_px = b[0].uv;
  pt.uv_right_px = b[1].uv;
  pt.area_left_px = b[0].area_px;
  pt.area_right_px = b[1].area_px;
  return DetectReject::kCount;
}

DetectReject StereoDetector::Impl::detect_class(size_t k, const cv::Mat* img, const Eigen::Matrix3d& R,
                                                const Eigen::Vector3d& T, uint64_t frame, StereoPoint& pt,
                                                bool& full) {
  const Track& t = tracks[k];
  std::array<Blob, 2> chosen;
  bool roi = true;
  full = false;
  for (int side = 0; side < 2; ++side) {
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    double half_px = 0.0;
    const bool have_pred = predict(k, side, frame, R, T, uv, half_px);
    n_blobs = 0;
    const cv::Mat& im = img[side];
    cv::Rect r;
    // An external prediction (set_prediction) is searched around even after
    // a loss; one outside this image (or behind the camera) is not searched.
    if (t.external && !have_pred) return DetectReject::kNoBlob;
    const bool use_roi = have_pred && (t.external || t.misses < params.lost_after_frames);
    if (use_roi) {
      const int h = static_cast<int>(std::ceil(half_px));
      const int x = static_cast<int>(std::lround(uv.x())), y = static_cast<int>(std::lround(uv.y()));
      r = clip(cv::Rect(x - h, y - h, 2 * h + 1, 2 * h + 1), im.size());
    }
    if (r.area() > 0) {
      search(im, side, k, r, false);
    } else if (use_roi && t.external) {
      return DetectReject::kNoBlob;
    } else {
      search(im, side, k, cv::Rect(0, 0, im.cols, im.rows), true);
      roi = false;
      full = true;
    }
    DetectReject why = DetectReject::kCount;
    if (!select(have_pred ? &uv : nullptr, chosen[static_cast<size_t>(side)], why)) return why;
  }
  const DetectReject why = pair(chosen.data(), R, T, pt);
  pt.target_id = params.classes[k].target_id;
  pt.roi = roi;
  return why;
}

void StereoDetector::Impl::update_track(size_t k, uint64_t frame, const StereoPoint* pt, DetectReject why) {
  Track& t = tracks[k];
  t.external = false;  // a prediction serves one frame
  t.last = why;
  if (pt == nullptr) {
    t.misses = std::min(t.misses + 1, 1 << 30);  // no overflow in a long loss
    return;
  }
  t.have_prev = t.have;
  t.f_prev = t.f_last;
  t.uv_prev = t.uv_last;
  t.have = true;
  t.f_last = frame;
  t.uv_last = {pt->uv_left_px, pt->uv_right_px};
  t.radius_px = {std::sqrt(pt->area_left_px / M_PI), std::sqrt(pt->area_right_px / M_PI)};
  t.misses = 0;
}

// ---------------------------------------------------------------- public

StereoDetector::StereoDetector(const StereoCalibration& calibration, const DetectorParams& params)
    : cal_(calibration), params_(params) {
  validate(params_);
  for (const CameraIntrinsics* c : {&cal_.left, &cal_.right}) {
    if (c->width_px < 8 || c->height_px < 8 || c->width_px > 16384 || c->height_px > 16384 || !(c->fx_px > 0.0) ||
        !(c->fy_px > 0.0)) {
      throw std::invalid_argument("detector: calibration: image size expected 8..16384 px and f > 0, got " +
                                  std::to_string(c->width_px) + "x" + std::to_string(c->height_px) + ", f " +
                                  std::to_string(c->fx_px) + "/" + std::to_string(c->fy_px));
    }
  }
  impl_ = std::make_shared<Impl>(cal_, params_);
}

void StereoDetector::set_prediction(uint32_t target_id, const Eigen::Vector3d& p_left_m) {
  for (size_t k = 0; k < params_.classes.size(); ++k) {
    if (params_.classes[k].target_id != target_id || !p_left_m.allFinite()) continue;
    impl_->tracks[k].external = true;
    impl_->tracks[k].p_external = p_left_m;
  }
}

void StereoDetector::forget(uint32_t target_id) {
  for (size_t k = 0; k < params_.classes.size(); ++k) {
    if (params_.classes[k].target_id == target_id) impl_->tracks[k] = Track{};
  }
}

void StereoDetector::reset() {
  for (Track& t : impl_->tracks) t = Track{};
}

DetectReject StereoDetector::last_reject(size_t k) const {
  return k < impl_->tracks.size() ? impl_->tracks[k].last : DetectReject::kCount;
}

int StereoDetector::detect(const cv::Mat& left_bgr, const cv::Mat& right_bgr, const Eigen::Matrix3d& R,
                           const Eigen::Vector3d& T_m, StereoPoint* out, int capacity, uint64_t only_ids) {
  Impl& im = *impl_;
  const uint64_t frame = ++counters_.frames;
  const auto good = [](const cv::Mat& m, const CameraIntrinsics& c) {
    return !m.empty() && m.type() == CV_8UC3 && m.dims == 2 && m.cols == c.width_px && m.rows == c.height_px;
  };
  const bool bad_frame = !good(left_bgr, cal_.left) || !good(right_bgr, cal_.right) || !R.allFinite() ||
                         !T_m.allFinite();
  const std::array<cv::Mat, 2> img{left_bgr, right_bgr};  // headers only (no pixel copy)
  im.coarse_ready = {false, false};
  im.fine_ready = {false, false};
  int n = 0;
  for (size_t k = 0; k < params_.classes.size(); ++k) {
    const uint32_t id = params_.classes[k].target_id;
    if (id < 64 && (only_ids & (uint64_t{1} << id)) == 0) continue;
    StereoPoint pt;
    bool full = false;
    const DetectReject why =
        bad_frame ? DetectReject::kBadFrame : im.detect_class(k, img.data(), R, T_m, frame, pt, full);
    if (full) ++counters_.full_searches;
    if (why != DetectReject::kCount) {
      ++counters_.rejected[static_cast<size_t>(why)];
      im.update_track(k, frame, nullptr, why);
      continue;
    }
    ++counters_.points;
    if (pt.roi) ++counters_.roi_hits;
    im.update_track(k, frame, &pt, why);
    if (out != nullptr && n < capacity) out[n++] = pt;
  }
  return n;
}

int StereoDetector::detect(const cv::Mat& left_bgr, const cv::Mat& right_bgr, StereoPoint* out, int capacity) {
  return detect(left_bgr, right_bgr, cal_.R, cal_.T_m, out, capacity);
}

}  // namespace gaze::vision
