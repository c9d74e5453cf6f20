// The image-decoding path (cv::imdecode -> StereoDetector, image_inputs.hpp)
// on malformed images, in normal CTest (test names ImageDecode.): PNG, JPEG
// and BMP encodings of a rendered frame cut at many lengths, with flipped
// bytes, with huge and zero declared sizes; each must end in a clean decode
// failure, a refusal (cv::Exception), a counted kBadFrame or a detection on an
// image of the right size, never a crash or a broken invariant.
//   image_decode_seeds --write-seeds DIR   writes the same inputs as the seed
//                                          corpus of image_decode_fuzz
//                                          (scripts/run-fuzz.sh image).
#include "image_inputs.hpp"

#include "gaze/stereo_camera.hpp"
#include "gaze/vision/stereo_detector.hpp"
#include "gaze/vision/stereo_renderer.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cstdio>
#include <iterator>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <unistd.h>

namespace {

namespace fz = gaze::vision::fuzz;
using fz::DecodeOutcome;

/// A frame of the built-in calibration's size with the red ball 1 m ahead.
cv::Mat rendered_frame() {
  const gaze::StereoCalibration cal = gaze::default_stereo_calibration();
  gaze::vision::RenderInstant in;
  in.poses.T_base_left.linear() = gaze::camera_R_optical();
  in.poses.T_base_left.translation() = Eigen::Vector3d(0.0, 0.0465, 0.0);
  in.poses.T_base_right.linear() = gaze::camera_R_optical();
  in.poses.T_base_right.translation() = Eigen::Vector3d(0.0, -0.0465, 0.0);
  in.poses.R = cal.R;
  in.poses.T_m = cal.T_m;
  in.n_balls = 1;
  in.balls[0].centre_m = Eigen::Vector3d(1.0, 0.05, 0.02);
  gaze::vision::StereoRenderer r(cal, gaze::vision::RenderParams{});
  cv::Mat left, right;
  r.render(&in, 1, left, right);
  return left;
}

TEST(ImageDecode, TheGoodFrameIsDetected) {
  const gaze::StereoCalibration cal = gaze::default_stereo_calibration();
  gaze::vision::StereoDetector det(cal, gaze::vision::DetectorParams{});
  cv::Mat work(cal.left.height_px, cal.left.width_px, CV_8UC3);
  const std::vector<uint8_t> png = fz::encode(rendered_frame(), ".png");
  const fz::DecodeCheck c = fz::check_image_bytes(png.data(), png.size(), det, work);
  EXPECT_EQ(c.outcome, DecodeOutcome::kDetected);
  EXPECT_EQ(c.violation, "");
  // The same image as left and right: zero disparity, rejected as such, not as a bad frame.
  EXPECT_EQ(det.counters().rejected[static_cast<size_t>(gaze::vision::DetectReject::kBadFrame)], 0u);
  EXPECT_GT(det.counters().rejected[static_cast<size_t>(gaze::vision::DetectReject::kDisparity)], 0u);
}

TEST(ImageDecode, MalformedInputsEndCleanly) {
  const gaze::StereoCalibration cal = gaze::default_stereo_calibration();
  gaze::vision::StereoDetector det(cal, gaze::vision::DetectorParams{});
  cv::Mat work(cal.left.height_px, cal.left.width_px, CV_8UC3);
  const std::vector<fz::ImageInput> inputs = fz::malformed_images(rendered_frame());
  std::map<DecodeOutcome, int> tally;
  for (const fz::ImageInput& in : inputs) {
    const fz::DecodeCheck c = fz::check_image_bytes(in.bytes.data(), in.bytes.size(), det, work);
    ++tally[c.outcome];
    EXPECT_EQ(c.violation, "") << in.name;
    if (in.name.rfind("truncated_png", 0) == 0 || in.name == "empty" || in.name == "one_byte" ||
        in.name == "png_signature_only") {
      EXPECT_TRUE(c.outcome == DecodeOutcome::kNotAnImage || c.outcome == DecodeOutcome::kRefused)
          << in.name << ": " << fz::to_string(c.outcome) << " " << c.cols << "x" << c.rows;
    }
    if (in.name.find("declares_") != std::string::npos && in.name.find("640x481") == std::string::npos) {
      // No decoder may make up a huge or empty image of the right size.
      EXPECT_NE(c.outcome, DecodeOutcome::kDetected) << in.name;
    }
    if (in.name == "small.png") {
      EXPECT_EQ(c.outcome, DecodeOutcome::kBadFrame);
    }
    if (in.name.rfind("good", 0) == 0) {
      EXPECT_EQ(c.outcome, DecodeOutcome::kDetected) << in.name;
    }
  }
  std::printf("image decode: %zu inputs: not an image %d, refused %d, bad frame %d, detected %d; detector: %llu frames, "
              "%llu bad frames\n",
              inputs.size(), tally[DecodeOutcome::kNotAnImage], tally[DecodeOutcome::kRefused],
              tally[DecodeOutcome::kBadFrame], tally[DecodeOutcome::kDetected],
              static_cast<unsigned long long>(det.counters().frames),
              static_cast<unsigned long long>(
                  det.counters().rejected[static_cast<size_t>(gaze::vision::DetectReject::kBadFrame)]));
  EXPECT_GT(tally[DecodeOutcome::kNotAnImage], 100);
  EXPECT_GT(tally[DecodeOutcome::kBadFrame], 0);
}

// More pixels than OpenCV allows (2^30): cv::imread and cv::imdecode throw
// cv::Exception rather than allocating; a reader that does not catch it dies
// (the reason gaze_locate and CameraPairSource catch it). Within the limit
// the header is believed, the data then found short: an empty image.
TEST(ImageDecode, AHugeDeclaredSizeIsRefusedWithAnException) {
  const std::vector<uint8_t> frame_png = fz::encode(rendered_frame(), ".png");
  const std::vector<uint8_t> png = fz::png_with_size(frame_png, 40000, 40000);
  ASSERT_GT(40000ull * 40000ull, fz::kOpenCvMaxImagePixels);
  const std::string path =
      std::filesystem::temp_directory_path() / ("image_decode_huge_" + std::to_string(::getpid()) + ".png");
  {
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  }
  EXPECT_THROW(cv::imread(path, cv::IMREAD_COLOR), cv::Exception);
  EXPECT_THROW(cv::imdecode(png, cv::IMREAD_COLOR), cv::Exception);
  std::filesystem::remove(path);
  EXPECT_TRUE(cv::imdecode(fz::png_with_size(frame_png, 8192, 8192), cv::IMREAD_COLOR).empty());
}

/// The seed corpus: the malformed set of the full frame and of a 160x120
/// crop around the ball (prefix small_: inputs of a few kB, which the fuzzer
/// mutates much faster, -max_len=16384 in scripts/run-fuzz-image.sh; and the
/// size of the harness's calibration).
int write_seeds(const std::string& dir) {
  int n = 0;
  const cv::Mat frame = rendered_frame();
  std::vector<fz::ImageInput> inputs = fz::malformed_images(frame);
  cv::Mat crop;
  frame(cv::Rect(240, 170, 160, 120)).copyTo(crop);
  for (fz::ImageInput& in : fz::malformed_images(crop)) {
    in.name = "small_" + in.name;
    inputs.push_back(std::move(in));
  }
  for (const fz::ImageInput& in : inputs) {
    std::ofstream out(dir + "/" + in.name, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(in.bytes.data()), static_cast<std::streamsize>(in.bytes.size()));
    if (!out) {
      std::fprintf(stderr, "image_decode_seeds: cannot write %s/%s\n", dir.c_str(), in.name.c_str());
      return 1;
    }
    ++n;
  }
  std::printf("image_decode_seeds: %d inputs in %s\n", n, dir.c_str());
  return 0;
}

/// Replays files (e.g. a fuzzer's artifact) through the path on the built-in
/// calibration, with the time of each: `image_decode_seeds --check FILE...`.
int check_files(int argc, char** argv) {
  const gaze::StereoCalibration cal = gaze::default_stereo_calibration();
  gaze::vision::StereoDetector det(cal, gaze::vision::DetectorParams{});
  cv::Mat work(cal.left.height_px, cal.left.width_px, CV_8UC3);
  int bad = 0;
  for (int i = 2; i < argc; ++i) {
    std::ifstream f(argv[i], std::ios::binary);
    const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const auto t0 = std::chrono::steady_clock::now();
    const fz::DecodeCheck c = fz::check_image_bytes(bytes.data(), bytes.size(), det, work);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s: %zu bytes, %s %dx%d, %.3f s%s%s\n", argv[i], bytes.size(), fz::to_string(c.outcome), c.cols,
                c.rows, s, c.violation.empty() ? "" : ", VIOLATED: ", c.violation.c_str());
    bad += c.violation.empty() ? 0 : 1;
  }
  return bad == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 3 && std::strcmp(argv[1], "--check") == 0) return check_files(argc, argv);
  if (argc == 3 && std::strcmp(argv[1], "--write-seeds") == 0) return write_seeds(argv[2]);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
