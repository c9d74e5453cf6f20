#pragma once
/// The pixel operations of StereoDetector, exposed for its tests (not an API
/// for other code). Each works in place on buffers of the full image size,
/// restricted to a rectangle, and never allocates after init(): OpenCV's own
/// inRange, morphologyEx and connectedComponentsWithStats allocate on every
/// call (measured: 1, 22 and 2 heap blocks per call in OpenCV 4.6), so the
/// per-frame path cannot use them. The tests check each one against OpenCV's.
#include "gaze/vision/stereo_detector.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace gaze::vision::detail {

constexpr int kMaxMorphPx = 5;  ///< largest opening/closing radius [px]
constexpr int kMaxClasses = 8;  ///< class bits in one byte

/// OpenCV's 8-bit BGR -> HSV (cv::COLOR_BGR2HSV: H 0..180, S, V 0..255),
/// bit-exact with cv::cvtColor (its fixed-point tables, 12-bit shift).
void bgr_to_hsv(int b, int g, int r, int& h, int& s, int& v);
/// The class's box, hue wrapping through 0 when h_lo > h_hi (both ends inclusive).
bool in_class(const ColourClass& c, int h, int s, int v);

/// mask(rect) = 255 where the BGR pixel is in the class, 0 elsewhere (CV_8UC1).
void threshold(const cv::Mat& bgr, const ColourClass& c, const cv::Rect& rect, cv::Mat& mask);
/// The coarse search's colour table: for each cell of 8 x 8 x 8 BGR values,
/// bit k set when any colour of the cell is in classes[k] (a superset of the
/// exact test: the coarse pass only proposes windows, the exact test decides).
class CoarseLut {
 public:
  void init(const ColourClass* classes, int n);  ///< 2^24 exact tests (tens of ms)
  uint8_t bits(int b, int g, int r) const {
    return table_[static_cast<size_t>(((b >> 3) << 10) | ((g >> 3) << 5) | (r >> 3))];
  }

 private:
  std::vector<uint8_t> table_;
};
/// threshold() with the table's bit `bit` of the class tested first (the
/// same mask: the table never misses; faster where most colours are out).
void threshold(const cv::Mat& bgr, const ColourClass& c, const CoarseLut& lut, int bit, const cv::Rect& rect,
               cv::Mat& mask);
/// bits(rect) = the exact class bits (bit k: classes[k], as threshold()) of
/// each pixel, the HSV computed once for all classes.
void exact_bits(const cv::Mat& bgr, const ColourClass* classes, int n, const CoarseLut& lut, const cv::Rect& rect,
                cv::Mat& bits);
/// coarse(j, i) = class bits of the pixel (2i, 2j), for (i, j) in `coarse_rect`
/// (coarse: CV_8UC1 of ceil(W/2) x ceil(H/2)).
void coarse_bits(const cv::Mat& bgr, const CoarseLut& lut, const cv::Rect& coarse_rect, cv::Mat& coarse);
/// mask(rect) = 255 where bits has bit `bit`, else 0.
void bit_mask(const cv::Mat& bits, int bit, const cv::Rect& rect, cv::Mat& mask);

/// Erosion and dilation with OpenCV's elliptical structuring element
/// (cv::getStructuringElement(MORPH_ELLIPSE, 2r+1)), inside a rectangle whose
/// outside counts as neutral (as cv::erode / cv::dilate treat the image border).
class Morph {
 public:
  /// radius 0..kMaxMorphPx; size: the largest image.
  void init(int radius_px, cv::Size size);
  int radius() const { return radius_; }
  void erode(const cv::Mat& src, cv::Mat& dst, const cv::Rect& rect) { apply(true, src, dst, rect); }
  void dilate(const cv::Mat& src, cv::Mat& dst, const cv::Rect& rect) { apply(false, src, dst, rect); }

 private:
  void apply(bool erode, const cv::Mat& src, cv::Mat& dst, const cv::Rect& rect);
  int radius_ = 0;
  std::array<int, 2 * kMaxMorphPx + 1> half_{};  ///< half-width of each kernel row (-1: empty row)
  std::array<cv::Mat, kMaxMorphPx> rows_;        ///< horizontal passes of half-width 1..radius
};

/// One 8-connected component: pixel count, coordinate sums (centroid =
/// sum / area, pixel centres at integers), inclusive bounding box, and its
/// first pixel in raster order (where the outer contour starts).
struct Component {
  int32_t area = 0;
  int64_t sum_x = 0, sum_y = 0;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int first_x = 0, first_y = 0;
};

/// Two-pass union-find labelling (8-connectivity) into a CV_32S image of the
/// full size; component k (1..count) is components()[k - 1], numbered in
/// raster order of their first pixel.
class Labeler {
 public:
  void init(cv::Size size);
  int label(const cv::Mat& mask, const cv::Rect& rect);
  const Component& component(int k) const { return comps_[static_cast<size_t>(k - 1)]; }
  int count() const { return count_; }
  const cv::Mat& labels() const { return labels_; }  ///< valid on the components' pixels only

 private:
  int32_t unite(int32_t a, int32_t b);
  cv::Mat labels_;
  std::vector<int> row_lo_, row_hi_;  ///< first and last foreground x of each row
  std::vector<int32_t> parent_;
  std::vector<int32_t> first_;  ///< first pixel (y * width + x) of each provisional label
  std::vector<Component> comps_;
  int count_ = 0;
};

/// The outer contour of component `c` of `mask` traced as cv::findContours
/// does (RETR_EXTERNAL, CHAIN_APPROX_NONE, Suzuki's border following from its
/// first pixel; a foreground 8-neighbour is always of the same component),
/// pixels outside `rect` counted as background: its length (cv::arcLength,
/// closed) and enclosed area (cv::contourArea).
void contour_of(const cv::Mat& mask, const cv::Rect& rect, const Component& c, double& perimeter_px, double& area_px2);

}  // namespace gaze::vision::detail
