// The simulated stereo camera (docs/VISION.md "The rendered camera").
//
// Per camera and frame: the wall through its homography into the image
// (cached while the camera does not move), then every ball region re-shaded
// over that background for each instant of the exposure and averaged (motion
// blur), then the noise table added at a random offset. All buffers are
// allocated at construction or on the first frame.
#include "gaze/vision/stereo_renderer.hpp"

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze::vision {

namespace {

constexpr double kAmbient = 0.25;       ///< share of a ball's colour lit by ambient light [-]
constexpr int kTilePx = 512;            ///< the wall texture's period [texels] (a power of two)
constexpr int kSpanPx = 16;             ///< wall texture coordinates exact every kSpanPx pixels
constexpr double kTexelM = 0.005;       ///< texel size on the wall [m] (a tile is 2.56 m)
constexpr size_t kNoiseTableMin = size_t{1} << 21;  ///< noise values at least (2 Mi) [-]
constexpr int kSilhouettePoints = 32;   ///< samples of a ball's outline for its bounding box
constexpr int kBoxMarginPx = 2;         ///< bounding-box margin (anti-aliased edge, outline sampling) [px]
const cv::Vec3b kSkyBgr{96, 96, 96};    ///< where a ray misses the wall (grey)

// --- deterministic random numbers (splitmix64: the same images on every platform)
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  int between(int lo, int hi) { return lo + static_cast<int>(next() % static_cast<uint64_t>(hi - lo + 1)); }
  double gaussian() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
};

/// Rounded to nearest and saturated (no libm call: on the per-pixel path).
uint8_t clamp_u8(double v) { return static_cast<uint8_t>(std::clamp(v, 0.0, 255.0) + 0.5); }

/// One periodic tile of the wall: courses of blocks of random grey/brownish
/// tone, mortar joints, a smooth periodic shading and luminance grain. The
/// tint keeps the HSV saturation under ~45 of 255 everywhere (value >= 70),
/// far below the detector's classes (S >= 120).
cv::Mat make_tile(Rng& rng) {
  constexpr int n = kTilePx;
  std::vector<double> lum(static_cast<size_t>(n * n)), warm(static_cast<size_t>(n * n));
  int y = 0;
  while (y < n) {
    int h = rng.between(14, 40);
    if (n - y - h < 14) h = n - y;
    int x = rng.between(0, n - 1);  // first joint of the course; bricks wrap around
    const int x_end = x + n;
    while (x < x_end) {
      const int w = std::min(rng.between(24, 110), x_end - x);
      const double tone = 95.0 + 100.0 * rng.uniform();
      const double tint = -0.3 + 1.3 * rng.uniform();  // < 0 bluish grey, > 0 brownish
      for (int r = y; r < y + h; ++r) {
        for (int c = x; c < x + w; ++c) {
          const bool joint = (r - y) < 2 || (c - x) < 2;
          const size_t i = static_cast<size_t>(r * n + c % n);
          lum[i] = joint ? 82.0 : tone;
          warm[i] = joint ? 0.0 : tint;
        }
      }
      x += w;
    }
    y += h;
  }
  // Smooth shading: three periodic waves (integer periods per tile).
  std::array<std::array<double, 4>, 3> waves{};
  for (auto& wv : waves) wv = {static_cast<double>(rng.between(1, 4)), static_cast<double>(rng.between(1, 4)),
                               2.0 * std::numbers::pi * rng.uniform(), 6.0 + 6.0 * rng.uniform()};
  cv::Mat tile(n, n, CV_8UC3);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      const size_t i = static_cast<size_t>(r * n + c);
      double l = lum[i] + 5.0 * rng.gaussian();
      for (const auto& wv : waves) l += wv[3] * std::sin(2.0 * std::numbers::pi * (wv[0] * c + wv[1] * r) / n + wv[2]);
      l = std::clamp(l, 80.0, 215.0);
      const double a = 0.07 * warm[i];  // R up and B down by 7 % at most: S <= 0.14 / 1.07 * 255 = 33 (+ rounding)
      tile.at<cv::Vec3b>(r, c) = cv::Vec3b(clamp_u8(l * (1.0 - a)), clamp_u8(l * (1.0 - 0.3 * a)), clamp_u8(l * (1.0 + a)));
    }
  }
  return tile;
}

/// One ball at one instant, in one camera's optical frame.
struct BallView {
  double cx = 0, cy = 0, cz = 0;  ///< centre [m]
  double r2 = 0;                  ///< radius^2 [m^2]
  double inv_r2 = 0;              ///< 1 / r2 [1/m^2]
  double k = 0;                   ///< |c|^2 - r^2 [m^2]
  double dist = 0;                ///< |c| [m] (drawing order)
  double bgr[3] = {0, 0, 0};
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  ///< pixel box [x0, x1) x [y0, y1); empty: not visible
  bool visible() const { return x1 > x0 && y1 > y0; }
  bool contains(int u, int v) const { return u >= x0 && u < x1 && v >= y0 && v < y1; }
};

struct Region {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

struct Camera {
  CameraIntrinsics intr;
  std::vector<float> ray;  ///< undistorted normalized (x, y) of each pixel, row-major
  double r_max = 0.0;      ///< largest normalized radius of the table [-]
  cv::Mat bg;              ///< the wall as drawn for bg_pose, noise-free
  Eigen::Matrix4d bg_pose = Eigen::Matrix4d::Zero();
  bool bg_valid = false;
  std::array<std::array<BallView, RenderInstant::kMaxBalls>, StereoRenderer::kMaxSamples> views{};
  std::array<std::array<int, RenderInstant::kMaxBalls>, StereoRenderer::kMaxSamples> order{};  ///< far to near
  std::array<int, StereoRenderer::kMaxSamples> n_views{};
};

void build_ray_table(Camera& cam) {
  const int w = cam.intr.width_px, h = cam.intr.height_px;
  cam.ray.resize(static_cast<size_t>(w) * static_cast<size_t>(h) * 2);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector2d xy = cam.intr.undistort(Eigen::Vector2d(u, v));
      const size_t i = (static_cast<size_t>(v) * static_cast<size_t>(w) + static_cast<size_t>(u)) * 2;
      cam.ray[i] = static_cast<float>(xy.x());
      cam.ray[i + 1] = static_cast<float>(xy.y());
      cam.r_max = std::max(cam.r_max, xy.norm());
    }
  }
}

/// The wall through the plane's homography into one image row, the nearest
/// texel of the periodic tile (bilinear cost 3.5 ms per pair against
/// 0.6 ms: docs/VISION.md): (s, t) texel coordinates exact at the ends of
/// every kSpanPx-pixel span and linear in between (perspective error under
/// 0.15 texel for a wall 45 degrees off the axis), 16.16 fixed point that
/// wraps modulo the period (2^16 texels is a multiple of it).
void wall_row(const uint32_t* tex, const Eigen::Vector3d& h_s, const Eigen::Vector3d& h_t, const Eigen::Vector3d& h_w,
              int v, int u_lo, int u_hi, uint8_t* row) {
  constexpr double kFix = 65536.0, kClamp = 1e9;  // 16 fractional bits; |s| beyond 1e9 texels: the horizon
  // A whole number of periods added before the truncation (so it is a floor, and invisible): 2^20 tiles.
  constexpr double kOffset = static_cast<double>(kTilePx) * 1048576.0 + 0.5;  // + 0.5: nearest texel centre
  constexpr uint32_t kMask = kTilePx - 1;
  const double sv = h_s.y() * v + h_s.z(), tv = h_t.y() * v + h_t.z(), wv = h_w.y() * v + h_w.z();
  const auto at = [&](int u, double& s_out, double& t_out) {
    const double inv_w = 1.0 / std::max(h_w.x() * u + wv, 1e-12);
    s_out = std::clamp((h_s.x() * u + sv) * inv_w, -kClamp, kClamp) + kOffset;
    t_out = std::clamp((h_t.x() * u + tv) * inv_w, -kClamp, kClamp) + kOffset;
  };
  const auto fixed = [&](double x) { return static_cast<uint32_t>(static_cast<int64_t>(x * kFix)); };  // wraps
  const auto texel = [&](uint32_t s, uint32_t t) { return tex[((t >> 16) & kMask) * kTilePx + ((s >> 16) & kMask)]; };
  double s0 = 0, t0 = 0, s1 = 0, t1 = 0;
  at(u_lo, s0, t0);
  for (int u0 = u_lo; u0 < u_hi; u0 += kSpanPx) {
    const int u1 = std::min(u0 + kSpanPx, u_hi);
    at(u1, s1, t1);
    const double per_px = kFix / (u1 - u0);
    uint32_t s = fixed(s0), t = fixed(t0);
    const auto ds = static_cast<uint32_t>(static_cast<int32_t>((s1 - s0) * per_px));
    const auto dt = static_cast<uint32_t>(static_cast<int32_t>((t1 - t0) * per_px));
    uint8_t* out = row + 3 * u0;
    int u = u0;
    // Four pixels (12 bytes) per step.
    for (; u + 4 <= u1; u += 4, out += 12) {
      const uint32_t p0 = texel(s, t), p1 = texel(s + ds, t + dt), p2 = texel(s + 2 * ds, t + 2 * dt),
                     p3 = texel(s + 3 * ds, t + 3 * dt);
      s += 4 * ds;
      t += 4 * dt;
      // Texels are 0x00RRGGBB: bytes 0..7 and 8..11 in two registers (no store-forwarding stall).
      const uint64_t lo = uint64_t{p0} | (uint64_t{p1} << 24) | (uint64_t{p2} << 48);
      const uint32_t hi = (p2 >> 16) | (p3 << 8);
      std::memcpy(out, &lo, 8);
      std::memcpy(out + 8, &hi, 4);
    }
    for (; u < u1; ++u, out += 3, s += ds, t += dt) {
      const uint32_t px = texel(s, t);
      out[0] = static_cast<uint8_t>(px);
      out[1] = static_cast<uint8_t>(px >> 8);
      out[2] = static_cast<uint8_t>(px >> 16);
    }
    s0 = s1;
    t0 = t1;
  }
}

/// The wall x = wall_m in B through the plane's homography (no distortion:
/// the wall carries no target); pixels whose ray misses it (parallel or
/// pointing away) are sky grey.
void draw_wall(const Camera& cam, const Eigen::Isometry3d& B_T_cam, double wall_m, const uint32_t* tex,
               cv::Mat& out) {
  const CameraIntrinsics& in = cam.intr;
  Eigen::Matrix3d K_inv;
  K_inv << 1.0 / in.fx_px, 0.0, -in.cx_px / in.fx_px, 0.0, 1.0 / in.fy_px, -in.cy_px / in.fy_px, 0.0, 0.0, 1.0;
  const Eigen::Matrix3d M = B_T_cam.linear() * K_inv;  // pixel (u, v, 1) -> ray direction in B
  const Eigen::Vector3d c = B_T_cam.translation();
  const double depth = wall_m - c.x();
  const Eigen::Vector3d m0 = M.row(0).transpose(), m1 = M.row(1).transpose(), m2 = M.row(2).transpose();
  // Texture column s = (y_org - P_y) / texel (image right = -y), row t = (z_org - P_z) / texel, with
  // P = c + depth / d_x * d on the wall; homogeneous in (u, v, 1) with weight d_x = m0 . (u, v, 1).
  constexpr double y_org = 0.0, z_org = 0.0;
  const Eigen::Vector3d h_s = ((y_org - c.y()) * m0 - depth * m1) / kTexelM;
  const Eigen::Vector3d h_t = ((z_org - c.z()) * m0 - depth * m2) / kTexelM;
  for (int v = 0; v < out.rows; ++v) {
    auto* row = out.ptr<cv::Vec3b>(v);
    // The wall is hit where d_x = a u + b > 0 (and the camera is in front of it).
    const double a = m0.x(), b = m0.y() * v + m0.z();
    int u_lo = 0, u_hi = 0;
    if (depth > 1e-6) {
      const double eps = 1e-9;
      if (std::abs(a) < 1e-15) {
        u_hi = b > eps ? out.cols : 0;
      } else {
        const double u_star = (eps - b) / a;  // d_x = eps
        if (a > 0) {
          u_lo = static_cast<int>(std::clamp(std::floor(u_star) + 1.0, 0.0, static_cast<double>(out.cols)));
          u_hi = out.cols;
        } else {
          u_hi = static_cast<int>(std::clamp(std::ceil(u_star), 0.0, static_cast<double>(out.cols)));
        }
      }
    }
    if (u_hi <= u_lo) u_lo = u_hi = 0;
    for (int u = 0; u < u_lo; ++u) row[u] = kSkyBgr;
    for (int u = u_hi; u < out.cols; ++u) row[u] = kSkyBgr;
    if (u_hi > u_lo) wall_row(tex, h_s, h_t, m0, v, u_lo, u_hi, out.ptr<uint8_t>(v));
  }
}

/// A ball in the camera: centre in the optical frame and its pixel box (the
/// outline's tangent circle projected through the distortion, clipped to just
/// outside the field of view; the whole image when the outline reaches
/// behind the image plane). Invisible: behind the camera, camera inside it,
/// outside the image, bad numbers.
BallView make_view(const Camera& cam, const Eigen::Isometry3d& B_T_cam, const RenderBall& ball) {
  BallView v;
  const Eigen::Vector3d c = B_T_cam.linear().transpose() * (ball.centre_m - B_T_cam.translation());
  const double r = ball.radius_m;
  const double d = c.norm();
  if (!std::isfinite(d) || !(r > 0.0) || !std::isfinite(r) || d <= r * 1.0001 || c.z() <= -r) return v;
  v.cx = c.x();
  v.cy = c.y();
  v.cz = c.z();
  v.r2 = r * r;
  v.inv_r2 = 1.0 / v.r2;
  v.k = d * d - r * r;
  v.dist = d;
  for (int i = 0; i < 3; ++i) v.bgr[i] = ball.bgr[static_cast<size_t>(i)];
  const int w = cam.intr.width_px, h = cam.intr.height_px;
  const Eigen::Vector3d axis = c / d;
  const Eigen::Vector3d e1 = axis.unitOrthogonal(), e2 = axis.cross(e1);
  const Eigen::Vector3d centre_t = c * (1.0 - v.r2 / (d * d));
  const double radius_t = r * std::sqrt(v.k) / d;
  const double r_lim = 1.05 * cam.r_max;
  double u_lo = 1e300, u_hi = -1e300, v_lo = 1e300, v_hi = -1e300;
  bool whole_image = false;
  for (int i = 0; i < kSilhouettePoints && !whole_image; ++i) {
    const double a = 2.0 * std::numbers::pi * i / kSilhouettePoints;
    const Eigen::Vector3d p = centre_t + radius_t * (std::cos(a) * e1 + std::sin(a) * e2);
    if (p.z() <= 1e-6 * d) {
      whole_image = true;
      break;
    }
    Eigen::Vector2d xy(p.x() / p.z(), p.y() / p.z());
    const double rr = xy.norm();
    if (rr > r_lim) xy *= r_lim / rr;  // beyond the field of view: the model may fold back
    const Eigen::Vector2d px = cam.intr.project(Eigen::Vector3d(xy.x(), xy.y(), 1.0));
    u_lo = std::min(u_lo, px.x());
    u_hi = std::max(u_hi, px.x());
    v_lo = std::min(v_lo, px.y());
    v_hi = std::max(v_hi, px.y());
  }
  if (whole_image) {
    v.x1 = w;
    v.y1 = h;
    return v;
  }
  const double margin = kBoxMarginPx + 0.01 * std::max(u_hi - u_lo, v_hi - v_lo);
  v.x0 = static_cast<int>(std::clamp(std::floor(u_lo - margin), 0.0, static_cast<double>(w)));
  v.x1 = static_cast<int>(std::clamp(std::ceil(u_hi + margin) + 1.0, 0.0, static_cast<double>(w)));
  v.y0 = static_cast<int>(std::clamp(std::floor(v_lo - margin), 0.0, static_cast<double>(h)));
  v.y1 = static_cast<int>(std::clamp(std::ceil(v_hi + margin) + 1.0, 0.0, static_cast<double>(h)));
  return v;
}

/// Coverage of pixel ray m = (x, y, 1) by a ball and its Lambert intensity.
/// The outline is the cone G(m) = r^2 |m|^2 - |m x c|^2 = 0 (G > 0 inside);
/// the signed distance to it in pixels is G / |dG/d(u, v)|, with
/// d(x, y)/d(u, v) from the ray table (so it holds through the distortion).
/// Coverage ramps linearly over one pixel across the outline. `mm` = |m|^2,
/// `inv_mm` its inverse. Returns false when the pixel is not covered.
bool cover(const BallView& b, double x, double y, double mm, double inv_mm, const double* d_uv, double& coverage,
           double& intensity) {
  const double mc = x * b.cx + y * b.cy + b.cz;
  if (mc <= 0.0) return false;  // the ball's back nappe of the cone (behind the camera)
  const double qx = y * b.cz - b.cy, qy = b.cx - x * b.cz, qz = x * b.cy - y * b.cx;  // m x c
  const double g = b.r2 * mm - (qx * qx + qy * qy + qz * qz);
  const double gx = 2.0 * (mc * b.cx - b.k * x), gy = 2.0 * (mc * b.cy - b.k * y);
  const double gu = gx * d_uv[0] + gy * d_uv[1], gv = gx * d_uv[2] + gy * d_uv[3];
  const double gn2 = gu * gu + gv * gv;
  // Signed distance s = g / |grad| [px]: |s| >= 0.5 decided without the square root.
  if (g * g >= 0.25 * gn2) {
    if (g <= 0.0) return false;
    coverage = 1.0;
  } else {
    coverage = 0.5 + g / std::sqrt(gn2);
  }
  // Light at the camera: cos(normal, view) = sqrt(1 - (h / r)^2), h the ray's distance to the centre.
  intensity = kAmbient + (1.0 - kAmbient) * std::sqrt(std::max(g, 0.0) * b.inv_r2 * inv_mm);
  return true;
}

/// d(x, y)/du and d(x, y)/dv of the ray table at (u, v), central differences
/// (one-sided at the border).
void ray_derivatives(const float* ray, int w, int h, int u, int v, double* d_uv) {
  const int um = std::max(u - 1, 0), up = std::min(u + 1, w - 1);
  const int vm = std::max(v - 1, 0), vp = std::min(v + 1, h - 1);
  const auto at = [&](int uu, int vv) {
    return ray + (static_cast<size_t>(vv) * static_cast<size_t>(w) + static_cast<size_t>(uu)) * 2;
  };
  const float *l = at(um, v), *r = at(up, v), *t = at(u, vm), *b = at(u, vp);
  const double du = 1.0 / (up - um), dv = 1.0 / (vp - vm);
  d_uv[0] = (r[0] - l[0]) * du;
  d_uv[1] = (r[1] - l[1]) * du;
  d_uv[2] = (b[0] - t[0]) * dv;
  d_uv[3] = (b[1] - t[1]) * dv;
}

/// One region of the image re-shaded: for each pixel, each instant's balls
/// composited far to near over the background pixel, averaged over the instants.
void shade_region(const Camera& cam, int n, const Region& rg, cv::Mat& out) {
  const int w = cam.intr.width_px, h = cam.intr.height_px;
  const float* ray = cam.ray.data();
  const double inv_n = 1.0 / n;
  for (int v = rg.y0; v < rg.y1; ++v) {
    auto* row = out.ptr<cv::Vec3b>(v);
    for (int u = rg.x0; u < rg.x1; ++u) {
      const size_t i = (static_cast<size_t>(v) * static_cast<size_t>(w) + static_cast<size_t>(u)) * 2;
      const double x = ray[i], y = ray[i + 1];
      const double mm = x * x + y * y + 1.0, inv_mm = 1.0 / mm;
      double d_uv[4] = {0.0, 0.0, 0.0, 0.0};  // dx/du, dy/du, dx/dv, dy/dv, on first use
      bool have_d = false;
      const cv::Vec3b bg = row[u];
      double acc[3] = {0.0, 0.0, 0.0};
      bool touched = false;
      for (int s = 0; s < n; ++s) {
        double col[3] = {static_cast<double>(bg[0]), static_cast<double>(bg[1]), static_cast<double>(bg[2])};
        const auto& views = cam.views[static_cast<size_t>(s)];
        const auto& order = cam.order[static_cast<size_t>(s)];
        for (int j = 0; j < cam.n_views[static_cast<size_t>(s)]; ++j) {
          const BallView& b = views[static_cast<size_t>(order[static_cast<size_t>(j)])];
          if (!b.contains(u, v)) continue;
          if (!have_d) {
            ray_derivatives(ray, w, h, u, v, d_uv);
            have_d = true;
          }
          double a = 0.0, lit = 0.0;
          if (!cover(b, x, y, mm, inv_mm, d_uv, a, lit)) continue;
          touched = true;
          for (int ch = 0; ch < 3; ++ch) col[ch] += a * (b.bgr[ch] * lit - col[ch]);
        }
        for (int ch = 0; ch < 3; ++ch) acc[ch] += col[ch];
      }
      if (touched) row[u] = cv::Vec3b(clamp_u8(acc[0] * inv_n), clamp_u8(acc[1] * inv_n), clamp_u8(acc[2] * inv_n));
    }
  }
}

/// Saturating img += pos - neg, row by row from a table pointer (the table
/// holds |noise| split by sign, so that the 8-bit saturating add/subtract is exact).
void add_noise(cv::Mat& img, const uint8_t* pos, const uint8_t* neg) {
  const int row_bytes = img.cols * img.channels();
  for (int v = 0; v < img.rows; ++v) {
    uint8_t* p = img.ptr<uint8_t>(v);
    int i = 0;
#if CV_SIMD
    constexpr int lanes = cv::v_uint8::nlanes;
    for (; i + lanes <= row_bytes; i += lanes) {
      const cv::v_uint8 a = cv::vx_load(p + i);
      cv::v_store(p + i, (a + cv::vx_load(pos + i)) - cv::vx_load(neg + i));  // saturating u8
    }
#endif
    for (; i < row_bytes; ++i) {
      const int s = p[i] + pos[i] - neg[i];
      p[i] = static_cast<uint8_t>(std::clamp(s, 0, 255));
    }
    pos += row_bytes;
    neg += row_bytes;
  }
}

/// The pose at the middle of the exposure: the middle instant (odd n) or
/// halfway between the two middle ones (even n).
Eigen::Isometry3d mid_pose(const RenderInstant* instants, int n, bool left) {
  auto pose = [&](int s) -> const Eigen::Isometry3d& {
    return left ? instants[s].poses.T_base_left : instants[s].poses.T_base_right;
  };
  if (n % 2 == 1) return pose(n / 2);
  const Eigen::Isometry3d& a = pose(n / 2 - 1);
  const Eigen::Isometry3d& b = pose(n / 2);
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = Eigen::Quaterniond(a.linear()).slerp(0.5, Eigen::Quaterniond(b.linear())).toRotationMatrix();
  m.translation() = 0.5 * (a.translation() + b.translation());
  return m;
}

void check_camera(const CameraIntrinsics& c, const char* name) {
  const auto bad = [&](const std::string& field, const std::string& what) {
    throw std::invalid_argument(std::string("StereoRenderer: calibration.") + name + "." + field + ": " + what);
  };
  if (c.width_px < 2 || c.width_px > 8192 || c.height_px < 2 || c.height_px > 8192)
    bad("width_px/height_px", "expected 2..8192, got " + std::to_string(c.width_px) + "x" + std::to_string(c.height_px));
  if (!(c.fx_px > 0.0) || !(c.fy_px > 0.0) || !std::isfinite(c.fx_px) || !std::isfinite(c.fy_px))
    bad("fx_px/fy_px", "expected > 0");
  if (!std::isfinite(c.cx_px) || !std::isfinite(c.cy_px)) bad("cx_px/cy_px", "expected finite");
  for (double k : c.dist) {
    if (!std::isfinite(k)) bad("dist", "expected finite");
  }
}

}  // namespace

void validate(const RenderParams& p) {
  if (!(p.wall_distance_m > 0.0) || !(p.wall_distance_m <= 1000.0))
    throw std::invalid_argument("RenderParams.wall_distance_m: expected (0, 1000] m, got " +
                                std::to_string(p.wall_distance_m));
  if (!(p.noise_sigma_dn >= 0.0) || !(p.noise_sigma_dn <= 40.0))
    throw std::invalid_argument("RenderParams.noise_sigma_dn: expected [0, 40], got " +
                                std::to_string(p.noise_sigma_dn));
  if (p.blur_samples < 1 || p.blur_samples > StereoRenderer::kMaxSamples)
    throw std::invalid_argument("RenderParams.blur_samples: expected [1, " +
                                std::to_string(StereoRenderer::kMaxSamples) + "], got " +
                                std::to_string(p.blur_samples));
}

struct StereoRenderer::Impl {
  std::vector<uint32_t> texture;  ///< one period of the wall (kTilePx x kTilePx), 0x00RRGGBB
  std::vector<uint8_t> noise_pos, noise_neg;
  Rng rng{0};
  std::array<Camera, 2> cam;
  std::array<Region, RenderInstant::kMaxBalls> regions{};
};

StereoRenderer::StereoRenderer(const StereoCalibration& calibration, const RenderParams& params)
    : cal_(calibration), params_(params), impl_(std::make_shared<Impl>()) {
  validate(params_);
  check_camera(cal_.left, "left");
  check_camera(cal_.right, "right");
  Impl& im = *impl_;
  Rng tex_rng{params_.seed ^ 0x5eed7e57u};
  const cv::Mat tile = make_tile(tex_rng);
  im.texture.resize(static_cast<size_t>(kTilePx) * kTilePx);
  for (int r = 0; r < kTilePx; ++r) {
    for (int c = 0; c < kTilePx; ++c) {
      const cv::Vec3b p = tile.at<cv::Vec3b>(r, c);
      im.texture[static_cast<size_t>(r * kTilePx + c)] = p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16);
    }
  }
  im.cam[0].intr = cal_.left;
  im.cam[1].intr = cal_.right;
  size_t frame_bytes = 0;
  for (Camera& c : im.cam) {
    build_ray_table(c);
    c.bg.create(c.intr.height_px, c.intr.width_px, CV_8UC3);
    frame_bytes = std::max(frame_bytes, c.bg.total() * 3);
  }
  // Noise: rounded Gaussian values; for sigma >= 1 the rounding's 1/12 DN^2
  // is taken out of the variance so the image noise is sigma.
  const double s = params_.noise_sigma_dn;
  const double s_draw = s >= 1.0 ? std::sqrt(s * s - 1.0 / 12.0) : s;
  if (s > 0.0) {
    const size_t len = std::max(kNoiseTableMin, 2 * frame_bytes);
    im.noise_pos.assign(len, 0);
    im.noise_neg.assign(len, 0);
    Rng noise_rng{params_.seed ^ 0x9015e7ab1eULL};
    for (size_t i = 0; i < len; ++i) {
      const long q = std::clamp(std::lround(s_draw * noise_rng.gaussian()), -255L, 255L);
      (q >= 0 ? im.noise_pos : im.noise_neg)[i] = static_cast<uint8_t>(q >= 0 ? q : -q);
    }
  }
  im.rng = Rng{params_.seed ^ 0xf4a3e0ffULL};
}

bool StereoRenderer::render(const RenderInstant* instants, int n, cv::Mat& left_bgr, cv::Mat& right_bgr) {
  if (instants == nullptr || n < 1 || n > kMaxSamples) return false;
  for (int s = 0; s < n; ++s) {
    const RenderInstant& in = instants[s];
    if (in.n_balls < 0 || in.n_balls > RenderInstant::kMaxBalls) return false;
    if (!in.poses.T_base_left.matrix().allFinite() || !in.poses.T_base_right.matrix().allFinite()) return false;
  }
  Impl& im = *impl_;
  for (int k = 0; k < 2; ++k) {
    Camera& cam = im.cam[static_cast<size_t>(k)];
    cv::Mat& out = k == 0 ? left_bgr : right_bgr;
    out.create(cam.intr.height_px, cam.intr.width_px, CV_8UC3);
    const Eigen::Isometry3d pose = mid_pose(instants, n, k == 0);
    if (!cam.bg_valid || cam.bg_pose != pose.matrix()) {
      draw_wall(cam, pose, params_.wall_distance_m, im.texture.data(), cam.bg);
      cam.bg_pose = pose.matrix();
      cam.bg_valid = true;
    }
    cam.bg.copyTo(out);
    const int n_regions = prepare_balls(k, instants, n);
    for (int r = 0; r < n_regions; ++r) shade_region(cam, n, im.regions[static_cast<size_t>(r)], out);
    if (!im.noise_pos.empty()) {
      const size_t bytes = out.total() * 3;
      const size_t offset = static_cast<size_t>(im.rng.next() % (im.noise_pos.size() - bytes + 1));
      add_noise(out, im.noise_pos.data() + offset, im.noise_neg.data() + offset);
    }
  }
  return true;
}

int StereoRenderer::prepare_balls(int k, const RenderInstant* instants, int n) {
  Impl& im = *impl_;
  Camera& cam = im.cam[static_cast<size_t>(k)];
  std::array<Region, RenderInstant::kMaxBalls> per_ball{};
  std::array<bool, RenderInstant::kMaxBalls> used{};
  for (int s = 0; s < n; ++s) {
    const RenderInstant& in = instants[s];
    const Eigen::Isometry3d& pose = k == 0 ? in.poses.T_base_left : in.poses.T_base_right;
    auto& views = cam.views[static_cast<size_t>(s)];
    auto& order = cam.order[static_cast<size_t>(s)];
    int m = 0;
    for (int b = 0; b < in.n_balls; ++b) {
      const RenderBall& ball = in.balls[static_cast<size_t>(b)];
      // Wholly behind the wall (seen from in front of it): hidden. (A ball through the wall is drawn whole.)
      const double wall = params_.wall_distance_m;
      if (pose.translation().x() < wall && ball.centre_m.x() - ball.radius_m >= wall) continue;
      const BallView v = make_view(cam, pose, ball);
      if (!v.visible()) continue;
      views[static_cast<size_t>(m)] = v;
      order[static_cast<size_t>(m)] = m;
      Region& rg = per_ball[static_cast<size_t>(b)];
      if (!used[static_cast<size_t>(b)]) {
        rg = Region{v.x0, v.y0, v.x1, v.y1};
        used[static_cast<size_t>(b)] = true;
      } else {
        rg = Region{std::min(rg.x0, v.x0), std::min(rg.y0, v.y0), std::max(rg.x1, v.x1), std::max(rg.y1, v.y1)};
      }
      ++m;
    }
    cam.n_views[static_cast<size_t>(s)] = m;
    // Far to near (painter's order; balls that intersect each other are not resolved).
    std::sort(order.begin(), order.begin() + m, [&](int a, int b) {
      return views[static_cast<size_t>(a)].dist > views[static_cast<size_t>(b)].dist;
    });
  }
  // Merge overlapping regions so that no pixel is shaded twice.
  int n_regions = 0;
  for (int b = 0; b < RenderInstant::kMaxBalls; ++b) {
    if (used[static_cast<size_t>(b)]) im.regions[static_cast<size_t>(n_regions++)] = per_ball[static_cast<size_t>(b)];
  }
  bool merged = true;
  while (merged) {
    merged = false;
    for (int a = 0; a < n_regions && !merged; ++a) {
      for (int b = a + 1; b < n_regions && !merged; ++b) {
        Region& ra = im.regions[static_cast<size_t>(a)];
        const Region& rb = im.regions[static_cast<size_t>(b)];
        if (ra.x0 < rb.x1 && rb.x0 < ra.x1 && ra.y0 < rb.y1 && rb.y0 < ra.y1) {
          ra = Region{std::min(ra.x0, rb.x0), std::min(ra.y0, rb.y0), std::max(ra.x1, rb.x1), std::max(ra.y1, rb.y1)};
          im.regions[static_cast<size_t>(b)] = im.regions[static_cast<size_t>(n_regions - 1)];
          --n_regions;
          merged = true;
        }
      }
    }
  }
  return n_regions;
}

}  // namespace gaze::vision
