// gaze_locate: the offline stereo locator (docs/VISION.md "The offline locator"). The vision
// gateway's detection and triangulation (gaze::vision::StereoDetector with the
// calibration's R, T; the detector's parameters from the configuration's
// `stereo` section) over a recorded sequence, without DDS:
//   --left DIR|VIDEO --right DIR|VIDEO   two folders of images (sorted by
//                                        name, paired by rank) or two videos;
//   --side-by-side DIR|VIDEO             one of them, each frame left | right.
// Writes CSV (stdout or --output FILE), one row per frame and colour class:
//   frame,target_id,x_m,y_m,z_m,sx_m,sy_m,sz_m,u_left_px,v_left_px,u_right_px,v_right_px,reject
// frame from 0; x y z the target's centre in the LEFT camera's optical frame
// (x right, y down, z forward) [m]; sx sy sz the square roots of the
// covariance's diagonal [m]; u v the blob centroids in the (distorted)
// images [px]; a class not found in the frame: a row with everything after
// target_id blank except `reject` (no_blob, ambiguous, epipolar, disparity,
// bad_frame, border). A summary goes to stderr.
// Exit: 0 done, 1 the output cannot be written, 2 bad input (no such folder or
// file, an empty folder, folders of different lengths, images whose size is
// not the calibration's, an unreadable calibration or configuration).
#include "frame_sources.hpp"
#include "stereo_pipeline.hpp"

#include "gaze/config.hpp"
#include "gaze/install.hpp"
#include "gaze/stereo_camera.hpp"
#include "gaze/version.hpp"
#include "gaze/vision/stereo_detector.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using gaze::vision::DetectReject;

constexpr int kExitWrite = 1;
constexpr int kExitBadInput = 2;

/// Bad input: the message, then exit 2.
struct BadInput {
  std::string what;
};

struct Options {
  std::string left, right, side_by_side, output, config = gaze::default_config_path(), model_variant;
  std::string calibration, calibration_second;
  std::vector<uint32_t> targets;  ///< only these target ids (empty: every class of the configuration)
};

/// The CSV word of a rejection.
const char* reject_word(DetectReject r) {
  switch (r) {
    case DetectReject::kNoBlob: return "no_blob";
    case DetectReject::kAmbiguous: return "ambiguous";
    case DetectReject::kEpipolar: return "epipolar";
    case DetectReject::kDisparity: return "disparity";
    case DetectReject::kBadFrame: return "bad_frame";
    case DetectReject::kBorder: return "border";
    case DetectReject::kCount: break;
  }
  return "";
}

bool is_image_file(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".bmp" || e == ".ppm" || e == ".pgm" || e == ".tif" ||
         e == ".tiff";
}

/// One camera's recording: a folder of images (sorted by name) or a video file.
class Input {
 public:
  explicit Input(const std::string& path) : path_(path) {
    std::error_code ec;
    if (fs::is_directory(path, ec)) {
      for (const auto& e : fs::directory_iterator(path, ec)) {
        if (e.is_regular_file() && is_image_file(e.path())) files_.push_back(e.path().string());
      }
      std::sort(files_.begin(), files_.end());
      if (files_.empty()) throw BadInput{path + ": a folder with no image files (.png, .jpg, .bmp, .ppm, .tif)"};
      folder_ = true;
    } else if (fs::exists(path, ec)) {
      if (!cap_.open(path, cv::CAP_ANY)) throw BadInput{path + ": cannot open the video file (no decoder for it?)"};
    } else {
      throw BadInput{path + ": no such folder or video file"};
    }
  }
  /// The next image: false at the end. An image that cannot be decoded gives
  /// an empty `out` and the reason in `why`.
  bool read(cv::Mat& out, std::string& why) {
    why.clear();
    if (folder_) {
      if (next_ >= files_.size()) return false;
      const std::string& f = files_[next_++];
      try {
        out = cv::imread(f, cv::IMREAD_COLOR);
      } catch (const cv::Exception& e) {  // e.g. a header that declares more pixels than OpenCV allows
        out.release();
        why = f + ": " + e.what();
      }
      if (out.empty() && why.empty()) why = f + ": cannot be decoded";
      return true;
    }
    try {
      return cap_.read(out);
    } catch (const cv::Exception& e) {
      out.release();
      why = path_ + ": " + e.what();
      return false;
    }
  }
  bool folder() const { return folder_; }
  size_t files() const { return files_.size(); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  bool folder_ = false;
  std::vector<std::string> files_;
  size_t next_ = 0;
  cv::VideoCapture cap_;
};

/// The pair of inputs, read frame by frame.
class PairReader {
 public:
  explicit PairReader(const Options& o) {
    if (!o.side_by_side.empty()) {
      left_ = std::make_unique<Input>(o.side_by_side);
      return;
    }
    left_ = std::make_unique<Input>(o.left);
    right_ = std::make_unique<Input>(o.right);
    if (left_->folder() && right_->folder() && left_->files() != right_->files()) {
      throw BadInput{fmt::format("{} has {} images but {} has {}: the folders must pair up", o.left, left_->files(),
                                 o.right, right_->files())};
    }
  }
  /// The next pair; false at the end of either input. `why`: "" or why an
  /// image is missing (undecodable; a side-by-side frame of odd width).
  bool read(cv::Mat& left, cv::Mat& right, std::string& why) {
    std::string why_right;
    if (!right_) {
      if (!left_->read(sbs_, why)) return false;
      if (!gaze::vision::split_side_by_side(sbs_, left, right) && why.empty()) {
        why = fmt::format("{}: a side-by-side frame of odd width {}", left_->path(), sbs_.cols);
      }
      return true;
    }
    const bool got_left = left_->read(left, why);
    const bool got_right = right_->read(right, why_right);
    if (!got_left || !got_right) {
      ended_early_ = got_left != got_right;
      return false;
    }
    if (why.empty()) why = why_right;
    return true;
  }
  /// One video ended before the other.
  bool ended_early() const { return ended_early_; }

 private:
  std::unique_ptr<Input> left_, right_;
  cv::Mat sbs_;
  bool ended_early_ = false;
};

std::string size_of(const cv::Mat& m) { return fmt::format("{}x{}", m.cols, m.rows); }

/// The first pair that decodes must have the calibration's sizes (else bad input).
void check_size(const cv::Mat& left, const cv::Mat& right, const gaze::StereoCalibration& cal, const Options& o) {
  if (left.cols == cal.left.width_px && left.rows == cal.left.height_px && right.cols == cal.right.width_px &&
      right.rows == cal.right.height_px) {
    return;
  }
  const std::string what = o.side_by_side.empty() ? o.left + " and " + o.right : o.side_by_side;
  throw BadInput{fmt::format("{}: images of {} (left) and {} (right), but the calibration {} is for {}x{} and {}x{}",
                             what, size_of(left), size_of(right), cal.source.empty() ? "(built in)" : cal.source,
                             cal.left.width_px, cal.left.height_px, cal.right.width_px, cal.right.height_px)};
}

/// The calibration (--calibration, else the configuration's) and the detector's parameters.
struct Setup {
  gaze::StereoCalibration cal;
  gaze::vision::DetectorParams params;
};

Setup setup(const Options& o) {
  gaze::GazeConfig config;
  try {
    config = gaze::load_config(o.config, o.model_variant);
  } catch (const std::exception& e) {
    throw BadInput{std::string("configuration: ") + e.what()};
  }
  Setup s;
  s.cal = config.stereo.cal;
  if (!o.calibration.empty()) {
    try {
      s.cal = gaze::load_stereo_calibration(o.calibration, o.calibration_second);
    } catch (const gaze::CalibrationError& e) {
      throw BadInput{e.what()};
    }
  }
  s.params = gaze::vision::detector_params(config.stereo);
  if (!o.targets.empty()) {
    std::vector<gaze::vision::ColourClass> keep;
    for (uint32_t id : o.targets) {
      const auto it = std::find_if(s.params.classes.begin(), s.params.classes.end(),
                                   [id](const gaze::vision::ColourClass& c) { return c.target_id == id; });
      if (it == s.params.classes.end()) {
        throw BadInput{fmt::format("--target {}: the configuration {} has {} colour class(es) (stereo.target_hsv)", id,
                                   o.config, s.params.classes.size())};
      }
      keep.push_back(*it);
    }
    s.params.classes = keep;
  }
  return s;
}

/// What the run saw, for the summary.
struct Tally {
  uint64_t frames = 0, undecodable = 0;
  std::vector<uint64_t> found;  ///< per class
};

/// One row per class of the frame.
void write_rows(std::FILE* out, uint64_t frame, const gaze::vision::StereoDetector& det,
                const std::vector<gaze::vision::StereoPoint>& points, int n, Tally& tally) {
  const auto& classes = det.params().classes;
  for (size_t k = 0; k < classes.size(); ++k) {
    const uint32_t id = classes[k].target_id;
    const gaze::vision::StereoPoint* p = nullptr;
    for (int i = 0; i < n; ++i) {
      if (points[static_cast<size_t>(i)].target_id == id) p = &points[static_cast<size_t>(i)];
    }
    if (p == nullptr) {
      std::fprintf(out, "%llu,%u,,,,,,,,,,,%s\n", static_cast<unsigned long long>(frame), id,
                   reject_word(det.last_reject(k)));
      continue;
    }
    ++tally.found[k];
    const Eigen::Vector3d& x = p->p_left_m;
    const Eigen::Vector3d sd = p->cov_left_m2.diagonal().cwiseMax(0.0).cwiseSqrt();
    std::fprintf(out, "%llu,%u,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.3f,%.3f,%.3f,%.3f,\n",
                 static_cast<unsigned long long>(frame), id, x.x(), x.y(), x.z(), sd.x(), sd.y(), sd.z(),
                 p->uv_left_px.x(), p->uv_left_px.y(), p->uv_right_px.x(), p->uv_right_px.y());
  }
}

void print_summary(const gaze::vision::StereoDetector& det, const Tally& t, const Setup& s) {
  std::string found;
  for (size_t k = 0; k < t.found.size(); ++k) {
    found += fmt::format("{}target {} ({}) {}", k ? ", " : "", s.params.classes[k].target_id,
                         s.params.classes[k].name, t.found[k]);
  }
  std::string rejected;
  const auto& c = det.counters();
  for (size_t r = 0; r < c.rejected.size(); ++r) {
    if (c.rejected[r] == 0) continue;
    rejected += fmt::format("{}{} {}", rejected.empty() ? "" : ", ", reject_word(static_cast<DetectReject>(r)),
                            c.rejected[r]);
  }
  std::cerr << fmt::format("gaze_locate: {} frames, {} undecodable; found: {}; rejected: {}\n", t.frames,
                           t.undecodable, found, rejected.empty() ? "none" : rejected);
}

int run(const Options& o) {
  const Setup s = setup(o);
  PairReader reader(o);
  gaze::vision::StereoDetector det(s.cal, s.params);
  std::FILE* out = stdout;
  if (!o.output.empty()) {
    out = std::fopen(o.output.c_str(), "w");
    if (out == nullptr) {
      std::cerr << "gaze_locate: " << o.output << ": cannot be written\n";
      return kExitWrite;
    }
  }
  std::fprintf(out, "frame,target_id,x_m,y_m,z_m,sx_m,sy_m,sz_m,u_left_px,v_left_px,u_right_px,v_right_px,reject\n");
  std::cerr << fmt::format("gaze_locate: calibration {} ({}x{}, baseline {:.4f} m), {} colour class(es)\n",
                           s.cal.source.empty() ? "(built in)" : s.cal.source, s.cal.left.width_px,
                           s.cal.left.height_px, s.cal.baseline_m(), s.params.classes.size());
  Tally tally;
  tally.found.assign(s.params.classes.size(), 0);
  cv::Mat left, right;
  std::string why;
  std::vector<gaze::vision::StereoPoint> points(s.params.classes.size());  // at most one per class
  bool size_checked = false;
  while (reader.read(left, right, why)) {
    if (!why.empty()) {
      ++tally.undecodable;
      std::cerr << "gaze_locate: frame " << tally.frames << ": " << why << "\n";
    }
    if (!size_checked && !left.empty() && !right.empty()) {
      check_size(left, right, s.cal, o);
      size_checked = true;
    }
    const int n = det.detect(left, right, points.data(), static_cast<int>(points.size()));
    write_rows(out, tally.frames, det, points, n, tally);
    ++tally.frames;
  }
  if (reader.ended_early()) std::cerr << "gaze_locate: warning: one video ended before the other\n";
  print_summary(det, tally, s);
  const bool write_ok = std::fflush(out) == 0 && !std::ferror(out);
  if (out != stdout) std::fclose(out);
  if (!write_ok) {
    std::cerr << "gaze_locate: " << (o.output.empty() ? "stdout" : o.output) << ": write error\n";
    return kExitWrite;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gaze_locate: the stereo detector and triangulation over a recorded image-pair sequence, "
               "one CSV row per frame and colour class (left camera's optical frame, metres)"};
  app.set_version_flag("--version", gaze::version_line("gaze_locate"));
  Options o;
  auto* left = app.add_option("--left", o.left, "left camera: a folder of images (sorted by name) or a video file");
  auto* right = app.add_option("--right", o.right, "right camera: the same kind");
  auto* sbs = app.add_option("--side-by-side", o.side_by_side,
                             "one folder or video whose frames hold left | right side by side");
  left->needs(right);
  right->needs(left);
  sbs->excludes(left)->excludes(right);
  app.add_option("--calibration", o.calibration,
                 "calibration file (default: the configuration's stereo.calibration)");
  app.add_option("--calibration-second", o.calibration_second,
                 "second file of a pair (OpenCV sample's extrinsics.yml, or the right camera_info)");
  app.add_option("--config", o.config, "configuration (its stereo section: detector, calibration)")
      ->capture_default_str();
  app.add_option("--model-variant", o.model_variant, "configuration variant (models.<name>), e.g. 7dof");
  app.add_option("--target", o.targets, "only this target id (repeatable; default: every colour class)");
  app.add_option("--output", o.output, "CSV file (default: stdout)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitBadInput;
  }
  if (o.left.empty() && o.side_by_side.empty()) {
    std::cerr << "gaze_locate: give --left DIR|VIDEO --right DIR|VIDEO, or --side-by-side DIR|VIDEO (--help)\n";
    return kExitBadInput;
  }
  if (!o.calibration_second.empty() && o.calibration.empty()) {
    std::cerr << "gaze_locate: --calibration-second needs --calibration\n";
    return kExitBadInput;
  }
  try {
    return run(o);
  } catch (const BadInput& e) {
    std::cerr << "gaze_locate: bad input: " << e.what << "\n";
    return kExitBadInput;
  } catch (const std::invalid_argument& e) {  // detector parameters out of range
    std::cerr << "gaze_locate: bad input: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const cv::Exception& e) {
    std::cerr << "gaze_locate: OpenCV: " << e.what() << "\n";
    return kExitBadInput;
  }
}
