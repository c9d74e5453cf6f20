#pragma once
// The image-decoding path of the vision side (gaze_locate, the vision
// gateway's folder and file sources): encoded bytes -> cv::imdecode ->
// gaze::vision::StereoDetector::detect, with its invariants, and a set of
// malformed images built from a good one. Shared by the libFuzzer harness
// (image_decode_fuzz.cpp: a violation aborts, libFuzzer keeps the input) and
// the regression test in normal CTest (image_decode_seeds.cpp, which also
// writes the seed corpus). docs/FUZZING.md "Image decoding".
#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_detector.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace gaze::vision::fuzz {

/// OpenCV refuses an image that declares more than 2^30 pixels (its
/// CV_IO_MAX_IMAGE_PIXELS, fixed when libopencv_imgcodecs loads; the
/// environment's OPENCV_IO_MAX_IMAGE_PIXELS can lower it) by throwing
/// cv::Exception out of cv::imread and cv::imdecode: every reader of the
/// vision side must catch it. Below that the header is believed (up to 3 GB
/// of BGR allocated) until the data runs short.
constexpr uint64_t kOpenCvMaxImagePixels = uint64_t{1} << 30;

/// What became of one input.
enum class DecodeOutcome : uint8_t {
  kNotAnImage = 0,  ///< cv::imdecode returned an empty image
  kRefused,         ///< cv::imdecode threw cv::Exception (e.g. more pixels than allowed)
  kBadFrame,        ///< decoded, but not of the calibration's size and type: counted kBadFrame
  kDetected,        ///< decoded at the calibration's size: the detector ran on it
};
inline const char* to_string(DecodeOutcome o) {
  switch (o) {
    case DecodeOutcome::kNotAnImage: return "not an image";
    case DecodeOutcome::kRefused: return "refused";
    case DecodeOutcome::kBadFrame: return "bad frame";
    case DecodeOutcome::kDetected: return "detected";
  }
  return "?";
}

struct DecodeCheck {
  DecodeOutcome outcome = DecodeOutcome::kNotAnImage;  ///< of the IMREAD_COLOR decode fed as it is
  std::string violation;  ///< "" or the invariant that failed
  int cols = 0, rows = 0;
};

/// The decoding path on `bytes`, with its invariants (docs/FUZZING.md):
///   1. cv::imdecode(IMREAD_COLOR) gives an empty image, a CV_8UC3 image, or
///      throws cv::Exception (nothing else escapes);
///   2. the image fed as it is (left and right) to detect(): a wrong size
///      gives no point and one kBadFrame per class, the right size none;
///   3. the image copied into a calibration-sized frame (cropped or padded
///      with grey): no kBadFrame, at most one point per class, every point
///      finite, in front (z > 0), its covariance finite;
///   4. the IMREAD_UNCHANGED decode (grey, 16-bit, alpha...) fed as it is:
///      kBadFrame unless it is 8-bit BGR of the right size.
/// `work` is the calibration-sized frame (reused).
inline DecodeCheck check_image_bytes(const uint8_t* data, size_t len, StereoDetector& det, cv::Mat& work) {
  DecodeCheck out;
  const cv::Mat buf(1, static_cast<int>(len), CV_8UC1, const_cast<uint8_t*>(data));
  const size_t classes = det.params().classes.size();
  std::array<StereoPoint, 8> pts{};
  const int cap = static_cast<int>(std::min<size_t>(pts.size(), classes));
  auto bad_frames = [&] { return det.counters().rejected[static_cast<size_t>(DetectReject::kBadFrame)]; };
  auto fail = [&](const std::string& what) {
    if (out.violation.empty()) out.violation = what;
  };
  auto run = [&](const cv::Mat& img, bool expect_bad, const char* where) {
    const uint64_t before = bad_frames(), frames = det.counters().frames;
    const int n = det.detect(img, img, pts.data(), cap);
    if (det.counters().frames != frames + 1) fail(std::string(where) + ": frames not counted");
    const uint64_t added = bad_frames() - before;
    if (expect_bad && (n != 0 || added != classes)) fail(std::string(where) + ": a wrong frame not counted as kBadFrame");
    if (!expect_bad && added != 0) fail(std::string(where) + ": a good frame counted as kBadFrame");
    if (n < 0 || n > cap) fail(std::string(where) + ": point count out of range");
    for (int i = 0; i < n && i < cap; ++i) {
      const StereoPoint& p = pts[static_cast<size_t>(i)];
      if (!p.p_left_m.allFinite() || !(p.p_left_m.z() > 0.0) || !p.cov_left_m2.allFinite()) {
        fail(std::string(where) + ": a point not finite or behind the camera");
      }
    }
  };
  const int cw = work.cols, ch = work.rows;  // the calibration's size (work was made at it)
  cv::Mat img;
  try {
    img = cv::imdecode(buf, cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    out.outcome = DecodeOutcome::kRefused;
  }
  if (out.outcome != DecodeOutcome::kRefused) {
    if (img.empty()) {
      out.outcome = DecodeOutcome::kNotAnImage;
    } else {
      out.cols = img.cols;
      out.rows = img.rows;
      if (img.type() != CV_8UC3) fail("IMREAD_COLOR gave a type other than CV_8UC3");
      const bool right_size = img.cols == cw && img.rows == ch && img.type() == CV_8UC3;
      out.outcome = right_size ? DecodeOutcome::kDetected : DecodeOutcome::kBadFrame;
      run(img, !right_size, "as decoded");
      if (img.type() == CV_8UC3) {
        work.setTo(cv::Scalar(128, 128, 128));
        const cv::Rect r(0, 0, std::min(cw, img.cols), std::min(ch, img.rows));
        img(r).copyTo(work(r));
        run(work, false, "in a calibration-sized frame");
      }
    }
  }
  cv::Mat any;
  try {
    any = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    any.release();
  }
  if (!any.empty()) {
    run(any, !(any.type() == CV_8UC3 && any.cols == cw && any.rows == ch && any.dims == 2), "IMREAD_UNCHANGED");
  }
  return out;
}

// ---- malformed images -------------------------------------------------------

inline uint32_t crc32(const uint8_t* p, size_t n) {
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return ~c;
}
inline void put_be32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + static_cast<size_t>(i)] = static_cast<uint8_t>(v >> (24 - 8 * i));
}

/// A PNG whose IHDR declares width x height (CRC fixed, so the decoder reads on).
inline std::vector<uint8_t> png_with_size(std::vector<uint8_t> png, uint32_t width, uint32_t height, bool fix_crc = true) {
  // 8-byte signature, then IHDR: length(4) "IHDR"(4) width(4) height(4) ... CRC(4) over type and data.
  if (png.size() < 33) return png;
  put_be32(png, 16, width);
  put_be32(png, 20, height);
  if (fix_crc) put_be32(png, 29, crc32(png.data() + 12, 17));
  return png;
}

/// A JPEG whose first SOF marker declares width x height.
inline std::vector<uint8_t> jpeg_with_size(std::vector<uint8_t> jpg, uint16_t width, uint16_t height) {
  for (size_t i = 2; i + 9 < jpg.size(); ++i) {
    if (jpg[i] == 0xff && (jpg[i + 1] == 0xc0 || jpg[i + 1] == 0xc2)) {
      jpg[i + 5] = static_cast<uint8_t>(height >> 8);
      jpg[i + 6] = static_cast<uint8_t>(height);
      jpg[i + 7] = static_cast<uint8_t>(width >> 8);
      jpg[i + 8] = static_cast<uint8_t>(width);
      break;
    }
  }
  return jpg;
}

struct ImageInput {
  std::string name;
  std::vector<uint8_t> bytes;
};

inline std::vector<uint8_t> encode(const cv::Mat& frame, const char* ext, const std::vector<int>& params = {}) {
  std::vector<uint8_t> b;
  cv::imencode(ext, frame, b, params);
  return b;
}
inline std::vector<uint8_t> text_bytes(const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); }

/// Good and malformed encodings of `frame` (a rendered 8-bit BGR frame):
/// PNG and JPEG whole, truncated at many lengths (every byte of the first
/// 100, then 60 lengths across the file), bytes flipped (a deterministic
/// generator), huge and zero declared sizes (PNG, JPEG, BMP, PPM headers),
/// empty and one-byte inputs, and a small image of another size.
inline std::vector<ImageInput> malformed_images(const cv::Mat& frame) {
  std::vector<ImageInput> out;
  const std::vector<uint8_t> png = encode(frame, ".png", {cv::IMWRITE_PNG_COMPRESSION, 1});
  const std::vector<uint8_t> jpg = encode(frame, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90});
  const std::vector<uint8_t> bmp = encode(frame, ".bmp");
  out.push_back({"good.png", png});
  out.push_back({"good.jpg", jpg});
  out.push_back({"good.bmp", bmp});
  cv::Mat small;
  frame(cv::Rect(0, 0, frame.cols / 4, frame.rows / 4)).copyTo(small);
  out.push_back({"small.png", encode(small, ".png")});
  out.push_back({"empty", {}});
  out.push_back({"one_byte", {0x89}});
  for (const auto* src : {&png, &jpg, &bmp}) {
    const std::string kind = src == &png ? "png" : src == &jpg ? "jpg" : "bmp";
    std::vector<size_t> cuts;
    for (size_t n = 1; n < 100 && n < src->size(); ++n) cuts.push_back(n);
    for (size_t k = 1; k < 60; ++k) cuts.push_back(src->size() * k / 60);
    cuts.push_back(src->size() - 1);
    for (size_t n : cuts) {
      out.push_back({"truncated_" + kind + "_" + std::to_string(n),
                     std::vector<uint8_t>(src->begin(), src->begin() + static_cast<std::ptrdiff_t>(n))});
    }
    uint64_t s = 0x9e3779b97f4a7c15ull;  // xorshift: the same inputs every run
    for (int k = 0; k < 40; ++k) {
      std::vector<uint8_t> b = *src;
      const int flips = 1 + k % 8;
      for (int f = 0; f < flips; ++f) {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        // Half of them in the headers (first 300 bytes), half anywhere.
        const size_t at = (k % 2 ? s % b.size() : s % std::min<size_t>(300, b.size()));
        b[at] ^= static_cast<uint8_t>(1u << (s >> 40) % 8);
      }
      out.push_back({"flipped_" + kind + "_" + std::to_string(k), b});
    }
  }
  const std::vector<std::array<uint32_t, 2>> sizes{
      {0, 0}, {0, 480}, {640, 0}, {1, 1}, {65535, 65535}, {100000, 100000}, {0x7fffffff, 0x7fffffff},
      {0xffffffff, 1}, {1, 0xffffffff}, {40000, 40000}, {8193, 8192}, {640, 481}};
  for (const auto& wh : sizes) {
    const std::string tag = std::to_string(wh[0]) + "x" + std::to_string(wh[1]);
    out.push_back({"png_declares_" + tag, png_with_size(png, wh[0], wh[1])});
    out.push_back({"png_declares_" + tag + "_bad_crc", png_with_size(png, wh[0], wh[1], false)});
    if (wh[0] <= 0xffff && wh[1] <= 0xffff) {
      out.push_back({"jpg_declares_" + tag, jpeg_with_size(jpg, static_cast<uint16_t>(wh[0]), static_cast<uint16_t>(wh[1]))});
    }
    std::vector<uint8_t> b = bmp;  // BITMAPINFOHEADER: width at 18, height at 22 (little-endian, signed)
    for (int i = 0; i < 4; ++i) {
      b[18 + static_cast<size_t>(i)] = static_cast<uint8_t>(wh[0] >> (8 * i));
      b[22 + static_cast<size_t>(i)] = static_cast<uint8_t>(wh[1] >> (8 * i));
    }
    out.push_back({"bmp_declares_" + tag, b});
    out.push_back({"ppm_declares_" + tag, text_bytes("P6\n" + std::to_string(wh[0]) + " " + std::to_string(wh[1]) +
                                                     "\n255\n" + std::string(64, '\x7f'))});
  }
  out.push_back({"ppm_maxval_0", text_bytes("P6\n4 4\n0\n" + std::string(48, 'a'))});
  out.push_back({"ppm_maxval_65536", text_bytes("P6\n4 4\n65536\n" + std::string(96, 'a'))});
  out.push_back({"pgm_negative", text_bytes("P5\n-4 4\n255\n" + std::string(16, 'a'))});
  out.push_back({"png_signature_only", std::vector<uint8_t>(png.begin(), png.begin() + 8)});
  return out;
}

}  // namespace gaze::vision::fuzz
