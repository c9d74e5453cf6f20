// The vision gateway's CameraPairSource (services/vision_gateway/
// frame_sources.hpp) on image folders, in-process (no DDS): every pair
// delivered in name order with its own pixels, a truncated or undecodable
// image counted in bad_frames (not delivered, not a crash), a size that is not
// the calibration's and an empty or missing folder refused at open with
// FrameSourceError naming the sizes or the folder.
#include "frame_sources.hpp"

#include "fuzz/image_inputs.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

namespace {

namespace fs = std::filesystem;
constexpr int kPairs = 8;

/// Pair k: a flat colour that names it (B = 20 k + 10 left, + 5 right).
cv::Mat pair_image(int k, bool right, int cols = 640, int rows = 480) {
  return cv::Mat(rows, cols, CV_8UC3, cv::Scalar(20 * k + 10 + (right ? 5 : 0), 100, 150));
}

class CameraPairSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("camera_pair_source_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_ / "left");
    fs::create_directories(dir_ / "right");
    params_.left_source = (dir_ / "left").string();
    params_.right_source = (dir_ / "right").string();
    params_.frame_rate_hz = 100.0;
  }
  void TearDown() override { fs::remove_all(dir_); }
  void write_pairs(int cols = 640, int rows = 480) {
    for (int k = 0; k < kPairs; ++k) {
      ASSERT_TRUE(cv::imwrite(file("left", k), pair_image(k, false, cols, rows)));
      ASSERT_TRUE(cv::imwrite(file("right", k), pair_image(k, true, cols, rows)));
    }
  }
  std::string file(const char* side, int k) const {
    char name[32];
    std::snprintf(name, sizeof name, "img_%02d.png", k);
    return (dir_ / side / name).string();
  }
  /// Polls until the source has ended (at most 20 s); the frames delivered.
  std::vector<gaze::vision::StereoFrame> drain(gaze::vision::CameraPairSource& src) {
    src.start(0);  // delivery begins here (the gateway: once its readers are matched)
    std::vector<gaze::vision::StereoFrame> got;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < until) {
      gaze::vision::StereoFrame f;
      if (src.poll(0, f)) {
        got.push_back(f);
        continue;
      }
      if (src.status().ended) {
        if (src.poll(0, f)) got.push_back(f);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return got;
  }
  /// Delivered frames against the good pairs (seq n = the n-th decodable pair).
  void check_frames(const std::vector<gaze::vision::StereoFrame>& got, const std::vector<int>& good) {
    ASSERT_FALSE(got.empty());
    // The source keeps only the newest pair: a slow poller may miss some, never reorder them.
    EXPECT_EQ(got.back().seq, good.size()) << "the last pair delivered is the last good one";
    for (size_t i = 0; i < got.size(); ++i) {
      const gaze::vision::StereoFrame& f = got[i];
      if (i > 0) {
        EXPECT_GT(f.seq, got[i - 1].seq);
      }
      ASSERT_GE(f.seq, 1u);
      ASSERT_LE(f.seq, good.size());
      const int k = good[f.seq - 1];
      ASSERT_EQ(f.left.size(), cv::Size(640, 480));
      EXPECT_EQ(f.left.at<cv::Vec3b>(100, 100)[0], 20 * k + 10) << "seq " << f.seq;
      EXPECT_EQ(f.right.at<cv::Vec3b>(100, 100)[0], 20 * k + 15) << "seq " << f.seq;
      EXPECT_GT(f.exposure_mid_ns, 0);
    }
  }
  fs::path dir_;
  gaze::StereoParams params_;
  gaze::StereoCalibration cal_ = gaze::default_stereo_calibration();
};

TEST_F(CameraPairSourceTest, FoldersDeliverThePairsInNameOrder) {
  write_pairs();
  gaze::vision::CameraPairSource src(params_, cal_);
  const auto got = drain(src);
  check_frames(got, {0, 1, 2, 3, 4, 5, 6, 7});
  const gaze::vision::FrameSourceStatus s = src.status();
  EXPECT_TRUE(s.ended);
  EXPECT_EQ(s.bad_frames, 0u);
  EXPECT_EQ(s.frames, got.size());
  EXPECT_NE(src.describe().find(params_.left_source), std::string::npos);
}

TEST_F(CameraPairSourceTest, ATruncatedImageIsCountedAsABadFrame) {
  write_pairs();
  fs::resize_file(file("left", 3), fs::file_size(file("left", 3)) / 2);
  {
    std::ofstream garbage(file("right", 5), std::ios::binary | std::ios::trunc);
    garbage << "not a PNG at all";
  }
  gaze::vision::CameraPairSource src(params_, cal_);
  const auto got = drain(src);
  check_frames(got, {0, 1, 2, 4, 6, 7});
  EXPECT_EQ(src.status().bad_frames, 2u);
  EXPECT_TRUE(src.status().ended);
}

// An image whose header declares more pixels than OpenCV allows (2^30):
// cv::imread throws cv::Exception in the source's thread; it must be counted
// like any undecodable image, not end the process.
TEST_F(CameraPairSourceTest, AnImageDeclaringAHugeSizeIsABadFrameNotACrash) {
  write_pairs();
  std::vector<uint8_t> png;
  cv::imencode(".png", pair_image(2, false), png);
  png = gaze::vision::fuzz::png_with_size(png, 40000, 40000);
  {
    std::ofstream f(file("left", 2), std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  }
  gaze::vision::CameraPairSource src(params_, cal_);
  const auto got = drain(src);
  check_frames(got, {0, 1, 3, 4, 5, 6, 7});
  EXPECT_EQ(src.status().bad_frames, 1u);
}

TEST_F(CameraPairSourceTest, ASizeThatIsNotTheCalibrationsIsRefusedNamingBoth) {
  write_pairs(320, 240);
  try {
    gaze::vision::CameraPairSource src(params_, cal_);
    FAIL() << "opened images of 320x240 with a 640x480 calibration";
  } catch (const gaze::vision::FrameSourceError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("320x240"), std::string::npos) << m;
    EXPECT_NE(m.find("640x480"), std::string::npos) << m;
    EXPECT_NE(m.find(params_.left_source), std::string::npos) << m;
  }
}

TEST_F(CameraPairSourceTest, AnEmptyOrMissingFolderIsRefusedNamingIt) {
  write_pairs();
  const std::string empty = (dir_ / "empty").string();
  fs::create_directories(empty);
  for (const std::string& left : {empty, (dir_ / "missing").string()}) {
    params_.left_source = left;
    try {
      gaze::vision::CameraPairSource src(params_, cal_);
      FAIL() << left << " opened";
    } catch (const gaze::vision::FrameSourceError& e) {
      EXPECT_NE(std::string(e.what()).find(left), std::string::npos) << e.what();
    }
  }
}

}  // namespace
