#include "gaze/vision/detail/blob_ops.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace gaze::vision::detail {

namespace {

constexpr int kHsvShift = 12;

/// cv::cvtColor's tables (color_hsv.simd.hpp): round(255 * 2^12 / v) and
/// round(180 * 2^12 / (6 diff)).
struct HsvTables {
  std::array<int, 256> sdiv{};
  std::array<int, 256> hdiv{};
  HsvTables() {
    for (int i = 1; i < 256; ++i) {
      sdiv[static_cast<size_t>(i)] = static_cast<int>(std::lrint((255 << kHsvShift) / (1.0 * i)));
      hdiv[static_cast<size_t>(i)] = static_cast<int>(std::lrint((180 << kHsvShift) / (6.0 * i)));
    }
  }
};
const HsvTables& tables() {
  static const HsvTables t;
  return t;
}

/// The class test with the HSV conversion inlined and the cheap V and S tests first.
inline bool pixel_in(const HsvTables& t, const ColourClass& c, int b, int g, int r) {
  const int v = std::max(b, std::max(g, r));
  if (v < c.v_lo || v > c.v_hi) return false;
  const int diff = v - std::min(b, std::min(g, r));
  const int s = (diff * t.sdiv[static_cast<size_t>(v)] + (1 << (kHsvShift - 1))) >> kHsvShift;
  if (s < c.s_lo || s > c.s_hi) return false;
  const int vr = v == r ? -1 : 0, vg = v == g ? -1 : 0;
  int h = (vr & (g - b)) + (~vr & ((vg & (b - r + 2 * diff)) + ((~vg) & (r - g + 4 * diff))));
  h = (h * t.hdiv[static_cast<size_t>(diff)] + (1 << (kHsvShift - 1))) >> kHsvShift;
  h += h < 0 ? 180 : 0;
  return c.h_lo <= c.h_hi ? (h >= c.h_lo && h <= c.h_hi) : (h >= c.h_lo || h <= c.h_hi);
}

inline void hsv_of(const HsvTables& t, int b, int g, int r, int& h, int& s, int& v) {
  v = std::max(b, std::max(g, r));
  const int diff = v - std::min(b, std::min(g, r));
  s = (diff * t.sdiv[static_cast<size_t>(v)] + (1 << (kHsvShift - 1))) >> kHsvShift;
  const int vr = v == r ? -1 : 0, vg = v == g ? -1 : 0;
  h = (vr & (g - b)) + (~vr & ((vg & (b - r + 2 * diff)) + ((~vg) & (r - g + 4 * diff))));
  h = (h * t.hdiv[static_cast<size_t>(diff)] + (1 << (kHsvShift - 1))) >> kHsvShift;
  h += h < 0 ? 180 : 0;
}

}  // namespace

void bgr_to_hsv(int b, int g, int r, int& h, int& s, int& v) { hsv_of(tables(), b, g, r, h, s, v); }

bool in_class(const ColourClass& c, int h, int s, int v) {
  if (v < c.v_lo || v > c.v_hi || s < c.s_lo || s > c.s_hi) return false;
  return c.h_lo <= c.h_hi ? (h >= c.h_lo && h <= c.h_hi) : (h >= c.h_lo || h <= c.h_hi);
}

void threshold(const cv::Mat& bgr, const ColourClass& c, const cv::Rect& rect, cv::Mat& mask) {
  const HsvTables& t = tables();
  for (int y = rect.y; y < rect.y + rect.height; ++y) {
    const uint8_t* p = bgr.ptr<uint8_t>(y) + 3 * rect.x;
    uint8_t* m = mask.ptr<uint8_t>(y);
    for (int x = rect.x; x < rect.x + rect.width; ++x, p += 3) {
      m[x] = pixel_in(t, c, p[0], p[1], p[2]) ? 255 : 0;
    }
  }
}

void CoarseLut::init(const ColourClass* classes, int n) {
  table_.assign(size_t{1} << 15, 0);
  const HsvTables& t = tables();
  for (int b = 0; b < 256; ++b) {
    for (int g = 0; g < 256; ++g) {
      uint8_t* row = table_.data() + (((b >> 3) << 10) | ((g >> 3) << 5));
      for (int r = 0; r < 256; ++r) {
        int h = 0, s = 0, v = 0;
        hsv_of(t, b, g, r, h, s, v);
        uint8_t bits = 0;
        for (int k = 0; k < n; ++k) {
          if (in_class(classes[k], h, s, v)) bits = static_cast<uint8_t>(bits | (1u << k));
        }
        row[r >> 3] = static_cast<uint8_t>(row[r >> 3] | bits);
      }
    }
  }
}

void coarse_bits(const cv::Mat& bgr, const CoarseLut& lut, const cv::Rect& r, cv::Mat& coarse) {
  const int w = r.width;
  for (int j = r.y; j < r.y + r.height; ++j) {
    const uint8_t* __restrict p = bgr.ptr<uint8_t>(2 * j) + 6 * r.x;
    uint8_t* __restrict q = coarse.ptr<uint8_t>(j) + r.x;
    for (int i = 0; i < w; ++i) q[i] = lut.bits(p[6 * i], p[6 * i + 1], p[6 * i + 2]);
  }
}

void threshold(const cv::Mat& bgr, const ColourClass& c, const CoarseLut& lut, int bit, const cv::Rect& rect,
               cv::Mat& mask) {
  const HsvTables& t = tables();
  const auto b = static_cast<uint8_t>(1u << bit);
  for (int y = rect.y; y < rect.y + rect.height; ++y) {
    const uint8_t* p = bgr.ptr<uint8_t>(y) + 3 * rect.x;
    uint8_t* m = mask.ptr<uint8_t>(y);
    for (int x = rect.x; x < rect.x + rect.width; ++x, p += 3) {
      m[x] = (lut.bits(p[0], p[1], p[2]) & b) != 0 && pixel_in(t, c, p[0], p[1], p[2]) ? 255 : 0;
    }
  }
}

void exact_bits(const cv::Mat& bgr, const ColourClass* classes, int n, const CoarseLut& lut, const cv::Rect& rect,
                cv::Mat& bits) {
  const HsvTables& t = tables();
  for (int y = rect.y; y < rect.y + rect.height; ++y) {
    const uint8_t* p = bgr.ptr<uint8_t>(y) + 3 * rect.x;
    uint8_t* q = bits.ptr<uint8_t>(y);
    for (int x = rect.x; x < rect.x + rect.width; ++x, p += 3) {
      const uint8_t maybe = lut.bits(p[0], p[1], p[2]);
      uint8_t out = 0;
      if (maybe != 0) {
        int h = 0, s = 0, v = 0;
        hsv_of(t, p[0], p[1], p[2], h, s, v);
        for (int k = 0; k < n; ++k) {
          if (((maybe >> k) & 1u) != 0 && in_class(classes[k], h, s, v)) out = static_cast<uint8_t>(out | (1u << k));
        }
      }
      q[x] = out;
    }
  }
}

void bit_mask(const cv::Mat& bits, int bit, const cv::Rect& r, cv::Mat& mask) {
  const auto b = static_cast<uint8_t>(1u << bit);
  const int w = r.width;  // a local: the vectorizer needs the trip count
  for (int y = r.y; y < r.y + r.height; ++y) {
    const uint8_t* __restrict p = bits.ptr<uint8_t>(y) + r.x;
    uint8_t* __restrict m = mask.ptr<uint8_t>(y) + r.x;
    for (int x = 0; x < w; ++x) m[x] = (p[x] & b) != 0 ? 255 : 0;
  }
}

// ---------------------------------------------------------------- morphology

void Morph::init(int radius_px, cv::Size size) {
  if (radius_px < 0 || radius_px > kMaxMorphPx) {
    throw std::invalid_argument("Morph: radius " + std::to_string(radius_px) + " outside 0.." +
                                std::to_string(kMaxMorphPx));
  }
  radius_ = radius_px;
  half_.fill(-1);
  if (radius_ == 0) return;
  const cv::Mat k = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius_ + 1, 2 * radius_ + 1));
  for (int row = 0; row < k.rows; ++row) {
    const int n = cv::countNonZero(k.row(row));
    // OpenCV's ellipse rows are centred runs; check so that a change of its shape is caught.
    if (n > 0 && (n % 2 != 1 || k.at<uint8_t>(row, radius_ - (n - 1) / 2) == 0 ||
                  k.at<uint8_t>(row, radius_ + (n - 1) / 2) == 0)) {
      throw std::logic_error("Morph: the elliptical kernel has a row that is not a centred run");
    }
    half_[static_cast<size_t>(row)] = n > 0 ? (n - 1) / 2 : -1;
  }
  for (int a = 0; a < radius_; ++a) rows_[static_cast<size_t>(a)].create(size, CV_8UC1);
}

namespace {

template <bool kErode>
inline uint8_t pick(uint8_t a, uint8_t b) {
  if constexpr (kErode) {
    return std::min(a, b);
  } else {
    return std::max(a, b);
  }
}

/// out(x) = op(in(x - 1), in(x), in(x + 1)) on [x0, x1), neutral outside.
template <bool kErode>
void horizontal3(const uint8_t* in, uint8_t* out, int x0, int x1) {
  const uint8_t neutral = kErode ? 255 : 0;
  if (x1 - x0 == 1) {
    out[x0] = in[x0];
    return;
  }
  out[x0] = pick<kErode>(in[x0], in[x0 + 1]);
  for (int x = x0 + 1; x < x1 - 1; ++x) out[x] = pick<kErode>(pick<kErode>(in[x - 1], in[x]), in[x + 1]);
  out[x1 - 1] = pick<kErode>(pick<kErode>(in[x1 - 2], in[x1 - 1]), neutral);
}

template <bool kErode>
void morph(const cv::Mat& src, cv::Mat& dst, const cv::Rect& r, int radius, const std::array<int, 2 * kMaxMorphPx + 1>& half,
           std::array<cv::Mat, kMaxMorphPx>& rows) {
  const uint8_t neutral = kErode ? 255 : 0;
  const int x0 = r.x, x1 = r.x + r.width, y0 = r.y, y1 = r.y + r.height;
  // Horizontal runs of half-width a = 1..radius: a run of a + 1 is a run of a
  // widened by one (exact with a neutral outside: the cut-off part is inside the wider run).
  for (int a = 1; a <= radius; ++a) {
    const cv::Mat& in = a == 1 ? src : rows[static_cast<size_t>(a - 2)];
    cv::Mat& out = rows[static_cast<size_t>(a - 1)];
    for (int y = y0; y < y1; ++y) horizontal3<kErode>(in.ptr<uint8_t>(y), out.ptr<uint8_t>(y), x0, x1);
  }
  for (int y = y0; y < y1; ++y) {
    uint8_t* q = dst.ptr<uint8_t>(y);
    std::fill(q + x0, q + x1, neutral);
    for (int dy = -radius; dy <= radius; ++dy) {
      const int yy = y + dy;
      const int a = half[static_cast<size_t>(dy + radius)];
      if (yy < y0 || yy >= y1 || a < 0) continue;
      const uint8_t* p = a == 0 ? src.ptr<uint8_t>(yy) : rows[static_cast<size_t>(a - 1)].ptr<uint8_t>(yy);
      for (int x = x0; x < x1; ++x) q[x] = pick<kErode>(q[x], p[x]);
    }
  }
}

}  // namespace

void Morph::apply(bool erode_op, const cv::Mat& src, cv::Mat& dst, const cv::Rect& rect) {
  if (radius_ == 0) {
    for (int y = rect.y; y < rect.y + rect.height; ++y) {
      std::copy(src.ptr<uint8_t>(y) + rect.x, src.ptr<uint8_t>(y) + rect.x + rect.width, dst.ptr<uint8_t>(y) + rect.x);
    }
    return;
  }
  if (erode_op) {
    morph<true>(src, dst, rect, radius_, half_, rows_);
  } else {
    morph<false>(src, dst, rect, radius_, half_, rows_);
  }
}

// ---------------------------------------------------------------- labelling

void Labeler::init(cv::Size size) {
  labels_.create(size, CV_32SC1);
  labels_.setTo(0);
  // A new provisional label needs a background pixel on its left: at most
  // ceil(W / 2) per row. Components are at most ceil(W/2) * ceil(H/2).
  const size_t provisional = static_cast<size_t>((size.width + 1) / 2) * static_cast<size_t>(size.height) + 1;
  parent_.assign(provisional, 0);
  first_.assign(provisional, 0);
  comps_.assign(static_cast<size_t>((size.width + 1) / 2) * static_cast<size_t>((size.height + 1) / 2) + 1, Component{});
  row_lo_.assign(static_cast<size_t>(size.height), 0);
  row_hi_.assign(static_cast<size_t>(size.height), 0);
}

int32_t Labeler::unite(int32_t a, int32_t b) {
  while (parent_[static_cast<size_t>(a)] != a) a = parent_[static_cast<size_t>(a)];
  while (parent_[static_cast<size_t>(b)] != b) b = parent_[static_cast<size_t>(b)];
  if (a < b) {
    parent_[static_cast<size_t>(b)] = a;
    return a;
  }
  parent_[static_cast<size_t>(a)] = b;
  return b;
}

namespace {

/// The next x >= x with mask[x] != 0 (or x1): eight background bytes at a time.
inline int next_foreground(const uint8_t* m, int x, int x1) {
  while (x + 8 <= x1) {
    uint64_t w = 0;
    std::memcpy(&w, m + x, 8);
    if (w != 0) break;
    x += 8;
  }
  while (x < x1 && m[x] == 0) ++x;
  return x;
}

}  // namespace

int Labeler::label(const cv::Mat& mask, const cv::Rect& r) {
  const int x0 = r.x, x1 = r.x + r.width, y0 = r.y, y1 = r.y + r.height;
  int32_t n = 0;
  // Pass 1: provisional labels on foreground pixels only (a neighbour's label
  // is read only where the mask says it is foreground: background is never written).
  for (int y = y0; y < y1; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const uint8_t* mu = y > y0 ? mask.ptr<uint8_t>(y - 1) : nullptr;
    int32_t* L = labels_.ptr<int32_t>(y);
    const int32_t* up = y > y0 ? labels_.ptr<int32_t>(y - 1) : nullptr;
    int& lo = row_lo_[static_cast<size_t>(y)];
    int& hi = row_hi_[static_cast<size_t>(y)];
    lo = x1;
    hi = x0 - 1;
    for (int x = next_foreground(m, x0, x1); x < x1; x = next_foreground(m, x + 1, x1)) {
      lo = std::min(lo, x);
      hi = x;
      // The decision tree of Wu et al.: N touches W, NW and NE, so it alone
      // decides; else W (or NW, which touches W) and NE may need a union.
      int32_t l = 0;
      if (mu != nullptr && mu[x] != 0) {
        l = up[x];
      } else {
        const int32_t a = x > x0 && m[x - 1] != 0 ? L[x - 1] : (mu != nullptr && x > x0 && mu[x - 1] != 0 ? up[x - 1] : 0);
        const int32_t b = mu != nullptr && x + 1 < x1 && mu[x + 1] != 0 ? up[x + 1] : 0;
        l = a != 0 && b != 0 ? (a == b ? a : unite(a, b)) : (a != 0 ? a : b);
      }
      if (l == 0) {
        l = ++n;
        parent_[static_cast<size_t>(l)] = l;
        first_[static_cast<size_t>(l)] = y * labels_.cols + x;
      }
      L[x] = l;
    }
  }
  // Flatten: parent[i] <= i, so one increasing pass turns it into final labels.
  int32_t k = 0;
  for (int32_t i = 1; i <= n; ++i) {
    const auto ui = static_cast<size_t>(i);
    if (parent_[ui] < i) {
      parent_[ui] = parent_[static_cast<size_t>(parent_[ui])];
    } else {
      parent_[ui] = ++k;
      Component& c = comps_[static_cast<size_t>(k - 1)];
      c = Component{};
      c.first_x = first_[ui] % labels_.cols;
      c.first_y = first_[ui] / labels_.cols;
      c.x0 = x1;
      c.y0 = y1;
      c.x1 = x0 - 1;
      c.y1 = y0 - 1;
    }
  }
  for (int y = y0; y < y1; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    int32_t* L = labels_.ptr<int32_t>(y);
    const int hi = row_hi_[static_cast<size_t>(y)];
    // Run by run: a run of foreground is one component.
    for (int x = next_foreground(m, row_lo_[static_cast<size_t>(y)], hi + 1); x <= hi;
         x = next_foreground(m, x + 1, hi + 1)) {
      int xe = x;
      while (xe < hi && m[xe + 1] != 0) ++xe;
      const int32_t f = parent_[static_cast<size_t>(L[x])];
      std::fill(L + x, L + xe + 1, f);
      Component& c = comps_[static_cast<size_t>(f - 1)];
      const int n_run = xe - x + 1;
      c.area += n_run;
      c.sum_x += static_cast<int64_t>(x + xe) * n_run / 2;
      c.sum_y += static_cast<int64_t>(y) * n_run;
      c.x0 = std::min(c.x0, x);
      c.x1 = std::max(c.x1, xe);
      c.y0 = std::min(c.y0, y);
      c.y1 = std::max(c.y1, y);
      x = xe;
    }
  }
  count_ = k;
  return k;
}

void contour_of(const cv::Mat& mask, const cv::Rect& r, const Component& c, double& perimeter_px, double& area_px2) {
  // OpenCV's chain directions (CV_INIT_3X3_DELTAS): E, NE, N, NW, W, SW, S, SE.
  static constexpr int kDx[8] = {1, 1, 0, -1, -1, -1, 0, 1};
  static constexpr int kDy[8] = {0, -1, -1, -1, 0, 1, 1, 1};
  const auto fg = [&](int x, int y) {
    return x >= r.x && x < r.x + r.width && y >= r.y && y < r.y + r.height && mask.at<uint8_t>(y, x) != 0;
  };
  perimeter_px = 0.0;
  area_px2 = 0.0;
  const int x0 = c.first_x, y0 = c.first_y;
  // icvFetchContour: the point before the start, searched clockwise from W.
  int s = 4;
  do {
    s = (s - 1) & 7;
  } while (!fg(x0 + kDx[s], y0 + kDy[s]) && s != 4);
  if (s == 4 && !fg(x0 + kDx[4], y0 + kDy[4])) return;  // a single pixel
  const int x1 = x0 + kDx[s], y1 = y0 + kDy[s];
  int x3 = x0, y3 = y0;
  double twice_area = 0.0;
  for (;;) {
    int x4 = 0, y4 = 0;
    for (;;) {
      s = (s + 1) & 7;
      x4 = x3 + kDx[s];
      y4 = y3 + kDy[s];
      if (fg(x4, y4)) break;
    }
    perimeter_px += (s & 1) != 0 ? M_SQRT2 : 1.0;
    twice_area += static_cast<double>(x3) * y4 - static_cast<double>(x4) * y3;
    if (x4 == x0 && y4 == y0 && x3 == x1 && y3 == y1) break;
    x3 = x4;
    y3 = y4;
    s = (s + 4) & 7;
  }
  area_px2 = 0.5 * std::abs(twice_area);
}

}  // namespace gaze::vision::detail
