#include "frame_sources.hpp"

#include "gaze/config.hpp"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <time.h>

namespace gaze::vision {
namespace {

int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

bool is_image_file(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".bmp" || e == ".ppm" || e == ".pgm" || e == ".tif" ||
         e == ".tiff";
}

}  // namespace

bool split_side_by_side(const cv::Mat& frame, cv::Mat& left, cv::Mat& right) {
  if (frame.empty() || frame.cols % 2 != 0) {
    left.release();
    right.release();
    return false;
  }
  const int half = frame.cols / 2;
  frame(cv::Rect(0, 0, half, frame.rows)).copyTo(left);
  frame(cv::Rect(half, 0, half, frame.rows)).copyTo(right);
  return true;
}

/// One camera: a V4L2 device or video file (cv::VideoCapture) or a folder.
struct CameraPairSource::Input {
  std::string path;
  bool device = false;
  std::vector<std::string> files;  ///< folder: sorted image files
  size_t next_file = 0;
  cv::VideoCapture cap;
  bool ended = false;

  Input(const std::string& p, const StereoParams& params, int want_width, int want_height) : path(p) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (p.rfind("/dev/", 0) == 0) {
      device = true;
      if (!cap.open(p, cv::CAP_V4L2)) throw FrameSourceError(p + ": cannot open the V4L2 device");
      cap.set(cv::CAP_PROP_FRAME_WIDTH, want_width);
      cap.set(cv::CAP_PROP_FRAME_HEIGHT, want_height);
      cap.set(cv::CAP_PROP_FPS, params.frame_rate_hz);
      cap.set(cv::CAP_PROP_BUFFERSIZE, 1);
    } else if (fs::is_directory(p, ec)) {
      for (const auto& e : fs::directory_iterator(p, ec)) {
        if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path().string());
      }
      std::sort(files.begin(), files.end());
      if (files.empty()) throw FrameSourceError(p + ": a folder with no image files (.png, .jpg, .bmp, .ppm, .tif)");
    } else if (fs::exists(p, ec)) {
      if (!cap.open(p, cv::CAP_ANY)) throw FrameSourceError(p + ": cannot open the video file (no decoder for it?)");
    } else {
      throw FrameSourceError(p + ": no such device, folder or file");
    }
  }

  /// The next image; false at the end of a file or folder, or on a read error
  /// (devices). An undecodable folder image gives an empty `out`.
  bool read(cv::Mat& out) {
    if (!files.empty()) {
      if (next_file >= files.size()) {
        ended = true;
        return false;
      }
      try {
        out = cv::imread(files[next_file++], cv::IMREAD_COLOR);
      } catch (const cv::Exception&) {
        // A header that declares more pixels than OpenCV allows (2^30) throws
        // out of cv::imread: undecodable like any other (counted bad frame).
        out.release();
      }
      if (!out.empty()) last_ok_mono_ns.store(monotonic_ns(), std::memory_order_relaxed);
      return true;
    }
    if (!cap.read(out)) {
      ended = !device;
      return false;
    }
    if (!out.empty()) last_ok_mono_ns.store(monotonic_ns(), std::memory_order_relaxed);
    return true;
  }
  std::atomic<int64_t> last_ok_mono_ns{monotonic_ns()};  ///< the last image read [CLOCK_MONOTONIC ns]
  /// The driver's stamp of the last frame on CLOCK_MONOTONIC [ns], or 0.
  int64_t device_stamp_mono_ns() const {
    if (!device) return 0;
    const double ms = cap.get(cv::CAP_PROP_POS_MSEC);
    return ms > 0.0 ? static_cast<int64_t>(std::llround(ms * 1e6)) : 0;
  }
};

CameraPairSource::CameraPairSource(const StereoParams& params, const StereoCalibration& calibration)
    : params_(params), cal_(calibration) {
  if (params.left_source.empty()) throw FrameSourceError("stereo.left_source: empty (a device, video file or folder)");
  const int w = cal_.left.width_px, h = cal_.left.height_px;
  left_ = std::make_unique<Input>(params.left_source, params, params.side_by_side ? 2 * w : w, h);
  if (!params.side_by_side) {
    if (params.right_source.empty()) {
      throw FrameSourceError("stereo.right_source: empty (give the right camera, or stereo.side_by_side: true)");
    }
    right_ = std::make_unique<Input>(params.right_source, params, w, h);
  }
  // The first pair decides the size: it must be the calibration's.
  int64_t stamp = 0;
  if (!read_pair(grab_left_, grab_right_, stamp)) {
    throw FrameSourceError(describe_ + params.left_source + ": no first frame could be read");
  }
  auto size_of = [](const cv::Mat& m) { return fmt::format("{}x{}", m.cols, m.rows); };
  if (grab_left_.cols != w || grab_left_.rows != h || grab_right_.cols != cal_.right.width_px ||
      grab_right_.rows != cal_.right.height_px) {
    throw FrameSourceError(fmt::format("{}: images of {} (left) and {} (right), but the calibration {} is for {}x{} and "
                                       "{}x{}",
                                       params.left_source, size_of(grab_left_), size_of(grab_right_),
                                       cal_.source.empty() ? "(built in)" : cal_.source, w, h, cal_.right.width_px,
                                       cal_.right.height_px));
  }
  describe_ = params.side_by_side ? fmt::format("camera {} (side by side)", params.left_source)
                                  : fmt::format("camera {} + {}", params.left_source, params.right_source);
  // Files and folders start again at their first frame (it was only a size check).
  if (!left_->device) {
    left_ = std::make_unique<Input>(params.left_source, params, w, h);
    if (right_) right_ = std::make_unique<Input>(params.right_source, params, w, h);
  }
}

void CameraPairSource::start(int64_t) {
  if (thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    last_frame_mono_ns_ = monotonic_ns();
  }
  thread_ = std::thread([this] { run(); });
}

CameraPairSource::~CameraPairSource() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

bool CameraPairSource::read_pair(cv::Mat& left, cv::Mat& right, int64_t& stamp_ns) {
  const bool got_left = left_->read(params_.side_by_side ? sbs_ : left);
  const bool got_right = right_ ? right_->read(right) : got_left;
  if (!got_left || !got_right) return false;
  if (params_.side_by_side) {
    if (!split_side_by_side(sbs_, left, right)) return true;  // counted as a bad frame
  }
  const int64_t now_rt = realtime_ns();
  const int64_t offset_ns = static_cast<int64_t>(std::llround(params_.exposure_offset_s * 1e9));
  const int64_t sl = left_->device_stamp_mono_ns();
  if (sl > 0) {
    // Driver stamps (CLOCK_MONOTONIC) to realtime; two devices must agree.
    const int64_t to_rt = now_rt - monotonic_ns();
    int64_t s = sl;
    if (right_) {
      const int64_t sr = right_->device_stamp_mono_ns();
      const int64_t half_period = static_cast<int64_t>(0.5e9 / params_.frame_rate_hz);
      if (sr > 0 && std::llabs(sr - sl) > half_period) {
        std::lock_guard<std::mutex> lock(mutex_);
        ++status_.unsynced;
        stamp_ns = -1;  // counted here, not also as a bad frame
        return true;
      }
      if (sr > 0) s = (sl + sr) / 2;
    }
    stamp_ns = s + to_rt - offset_ns;
  } else {
    stamp_ns = now_rt - offset_ns;
  }
  return true;
}

void CameraPairSource::run() {
  const bool paced = !left_->device;
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / params_.frame_rate_hz));
  auto next = std::chrono::steady_clock::now();
  uint64_t seq = 0;
  while (!stop_) {
    if (paced) {
      std::this_thread::sleep_until(next);
      next += period;
    }
    int64_t stamp = 0;
    bool got = false;
    try {
      got = read_pair(grab_left_, grab_right_, stamp);
    } catch (const cv::Exception&) {
      // A decoder or driver error (a corrupt video, a device gone): this
      // thread must not end the process; the pair is a bad frame, and a
      // source that keeps failing is reported as stalled by status().
      std::lock_guard<std::mutex> lock(mutex_);
      ++status_.bad_frames;
      if (!paced) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      continue;
    }
    if (got && stamp < 0) continue;  // two devices' stamps too far apart: counted as unsynchronised
    if (!got) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (left_->ended || (right_ && right_->ended)) {
        status_.ended = true;
        return;
      }
      if (!paced) std::this_thread::sleep_for(std::chrono::milliseconds(5));  // a device that failed a read
      continue;
    }
    const bool ok = !grab_left_.empty() && !grab_right_.empty() && grab_left_.type() == CV_8UC3 &&
                    grab_right_.type() == CV_8UC3 && grab_left_.cols == cal_.left.width_px &&
                    grab_left_.rows == cal_.left.height_px && grab_right_.cols == cal_.right.width_px &&
                    grab_right_.rows == cal_.right.height_px;
    std::lock_guard<std::mutex> lock(mutex_);
    if (!ok) {
      ++status_.bad_frames;
      continue;
    }
    grab_left_.copyTo(ready_.left);
    grab_right_.copyTo(ready_.right);
    ready_.exposure_mid_ns = stamp;
    ready_.seq = ++seq;
    have_ready_ = true;
    last_frame_mono_ns_ = monotonic_ns();
  }
}

bool CameraPairSource::poll(int64_t, StereoFrame& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!have_ready_) return false;
  ready_.left.copyTo(out.left);
  ready_.right.copyTo(out.right);
  out.exposure_mid_ns = ready_.exposure_mid_ns;
  out.seq = ready_.seq;
  have_ready_ = false;
  ++status_.frames;
  return true;
}

FrameSourceStatus CameraPairSource::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  FrameSourceStatus s = status_;
  const int64_t now = monotonic_ns();
  const double silent_s = static_cast<double>(now - last_frame_mono_ns_) * 1e-9;
  if (!s.ended && silent_s > 3.0 / params_.frame_rate_hz) {
    // Which camera: the one that has delivered no image for as long (the
    // other may deliver images that make no pair: bad, unsynchronised).
    auto silent = [&](const Input& in) {
      return static_cast<double>(now - in.last_ok_mono_ns.load(std::memory_order_relaxed)) * 1e-9 >
             3.0 / params_.frame_rate_hz;
    };
    const bool l = silent(*left_), r = right_ && silent(*right_);
    const char* which = !right_ ? "camera" : l && r ? "both cameras" : l ? "left camera" : r ? "right camera"
                                                                                            : "no valid pair";
    s.stalled = fmt::format("{} silent {:.1f} s ({} {})", which, silent_s, params_.left_source,
                            right_ ? params_.right_source : std::string("side by side"));
  }
  return s;
}

// ---- four cameras ----

namespace {

StereoParams wide_params(const StereoParams& p) {
  if (p.wide_left_source.empty()) {
    throw FrameSourceError("stereo.wide_left_source: empty (the wide pair's left camera: a device, video file or "
                           "folder; or stereo.wide: false)");
  }
  if (!p.wide_side_by_side && p.wide_right_source.empty()) {
    throw FrameSourceError("stereo.wide_right_source: empty (the wide pair's right camera, or stereo.wide_side_by_side: "
                           "true)");
  }
  StereoParams w = p;
  w.left_source = p.wide_left_source;
  w.right_source = p.wide_right_source;
  w.side_by_side = p.wide_side_by_side;
  return w;
}

}  // namespace

FourCameraSource::FourCameraSource(const StereoParams& params)
    : narrow_(std::make_unique<CameraPairSource>(params, params.cal)),
      period_ns_(static_cast<int64_t>(1e9 / params.frame_rate_hz)) {
  const StereoParams w = wide_params(params);
  try {
    wide_ = std::make_unique<CameraPairSource>(w, params.wide_cal);
  } catch (const FrameSourceError& e) {
    throw FrameSourceError(std::string("wide pair: ") + e.what());
  }
}

void FourCameraSource::start(int64_t epoch_rt_ns) {
  narrow_->start(epoch_rt_ns);
  wide_->start(epoch_rt_ns);
}

bool FourCameraSource::poll(int64_t now_rt_ns, StereoFrame& out) {
  if (wide_->poll(now_rt_ns, wide_frame_)) have_wide_ = true;
  if (!narrow_->poll(now_rt_ns, out)) return false;
  out.has_wide = have_wide_ && std::llabs(wide_frame_.exposure_mid_ns - out.exposure_mid_ns) <= period_ns_;
  if (out.has_wide) {
    wide_frame_.left.copyTo(out.wide_left);
    wide_frame_.right.copyTo(out.wide_right);
    out.wide_exposure_mid_ns = wide_frame_.exposure_mid_ns;
    have_wide_ = false;
  }
  return true;
}

FrameSourceStatus FourCameraSource::status() const {
  FrameSourceStatus s = narrow_->status();
  const FrameSourceStatus w = wide_->status();
  s.bad_frames += w.bad_frames;
  s.unsynced += w.unsynced;
  // Ended: the narrow pair's files (a shorter wide recording just leaves it alone).
  if (s.stalled.empty() && !w.stalled.empty()) s.stalled = "wide pair: " + w.stalled;
  return s;
}

std::string FourCameraSource::describe() const { return narrow_->describe() + ", wide " + wide_->describe(); }

// ---- the rendered camera ----

RenderSource::RenderSource(const GazeConfig& config, const StereoRig& rig, std::unique_ptr<SimSource> sim,
                           const JointHistory& history, const StereoRig* wide_rig)
    : config_(config),
      rig_(rig),
      sim_(std::move(sim)),
      history_(history),
      renderer_(rig.calibration(),
                RenderParams{config.stereo.wall_distance_m, config.stereo.noise_sigma_dn, config.stereo.blur_samples,
                             config.camera.seed}),
      wide_rig_(wide_rig),
      period_ns_(static_cast<int64_t>(std::llround(config.camera.period_s * 1e9))),
      phase_ns_(static_cast<int64_t>(std::llround(config.camera.phase_s * 1e9))),
      latency_ns_(static_cast<int64_t>(std::llround(config.camera.latency_s * 1e9))),
      exposure_ns_(static_cast<int64_t>(std::llround(config.stereo.exposure_s * 1e9))) {
  n_balls_ = static_cast<int>(std::min<size_t>(sim_->targets(), RenderInstant::kMaxBalls));
  const size_t colours = config.stereo.ball_bgr.size() / 3;
  if (colours < static_cast<size_t>(n_balls_)) {
    throw FrameSourceError(fmt::format("stereo.ball_bgr: {} colour(s) for {} target(s); give three numbers per target",
                                       colours, n_balls_));
  }
  q_.resize(config.head->dof());
  if (wide_rig_ != nullptr) {
    // Its own noise (another seed): four cameras, four sensors.
    wide_renderer_ = std::make_unique<StereoRenderer>(
        wide_rig_->calibration(), RenderParams{config.stereo.wall_distance_m, config.stereo.noise_sigma_dn,
                                               config.stereo.blur_samples, config.camera.seed + 1000});
  }
}

FrameSourceStatus RenderSource::status() const {
  FrameSourceStatus s = status_;
  const int64_t silent_ns = last_poll_ns_ - last_frame_ns_;
  if (silent_ns > 3 * period_ns_) {
    s.stalled = fmt::format("cameras silent {:.1f} s", static_cast<double>(silent_ns) * 1e-9);
  }
  return s;
}

std::string RenderSource::describe() const {
  return fmt::format("render {} ball(s) of {:.0f} mm, {:.0f} ms frames, {:.0f} ms exposure x {} samples{}", n_balls_,
                     config_.stereo.ball_radius_m * 1e3, config_.camera.period_s * 1e3, config_.stereo.exposure_s * 1e3,
                     config_.stereo.blur_samples, wide_renderer_ ? ", narrow and wide pairs" : "");
}

bool RenderSource::poll(int64_t now_rt_ns, StereoFrame& out) {
  const int64_t t_ns = now_rt_ns - epoch_rt_ns_;
  const int64_t mid_ns = phase_ns_ + next_k_ * period_ns_;  // exposure midpoint since the epoch
  last_poll_ns_ = t_ns;
  if (t_ns < mid_ns + latency_ns_) return false;
  ++next_k_;
  if (mid_ns >= stall_from_ns_ && mid_ns < stall_to_ns_) return false;  // the camera delivers nothing
  const int n = std::clamp(config_.stereo.blur_samples, 1, StereoRenderer::kMaxSamples);
  const int64_t gap_ns = static_cast<int64_t>(config_.stereo.joint_state_max_gap_s * 1e9);
  for (int i = 0; i < n; ++i) {
    // Instants spread evenly over the exposure, centred on its midpoint.
    const int64_t ti_ns = mid_ns + (n > 1 ? static_cast<int64_t>(
                                                (static_cast<double>(i) + 0.5) / n * static_cast<double>(exposure_ns_)) -
                                                exposure_ns_ / 2
                                          : 0);
    if (history_.at(epoch_rt_ns_ + ti_ns, gap_ns, q_) != JointLookup::kOk) {
      ++status_.no_joint_state;
      return false;
    }
    RenderInstant& in = instants_[static_cast<size_t>(i)];
    rig_.poses(q_, kin_, in.poses);
    if (wide_rig_ != nullptr) wide_rig_->poses(kin_, wide_instants_[static_cast<size_t>(i)].poses);
    in.n_balls = n_balls_;
    const double ti_s = static_cast<double>(ti_ns) * 1e-9;
    for (int b = 0; b < n_balls_; ++b) {
      RenderBall& ball = in.balls[static_cast<size_t>(b)];
      ball.centre_m = sim_->target(static_cast<size_t>(b)).position_m(ti_s);
      ball.radius_m = config_.stereo.ball_radius_m;
      for (size_t c = 0; c < 3; ++c) {
        ball.bgr[c] = static_cast<uint8_t>(config_.stereo.ball_bgr[3 * static_cast<size_t>(b) + c]);
      }
    }
  }
  if (!renderer_.render(instants_.data(), n, out.left, out.right)) {
    ++status_.bad_frames;
    return false;
  }
  out.has_wide = false;
  if (wide_renderer_) {
    for (int i = 0; i < n; ++i) {
      RenderInstant& w = wide_instants_[static_cast<size_t>(i)];
      w.balls = instants_[static_cast<size_t>(i)].balls;
      w.n_balls = n_balls_;
    }
    if (!wide_renderer_->render(wide_instants_.data(), n, out.wide_left, out.wide_right)) {
      ++status_.bad_frames;
      return false;
    }
    out.has_wide = true;
    out.wide_exposure_mid_ns = epoch_rt_ns_ + mid_ns;
  }
  last_frame_ns_ = t_ns;
  out.exposure_mid_ns = epoch_rt_ns_ + mid_ns;
  out.seq = static_cast<uint64_t>(next_k_);
  ++status_.frames;
  return true;
}

}  // namespace gaze::vision
