// libFuzzer harness of the vision side's image-decoding path (gaze_locate,
// the vision gateway's folder and video sources): each input is an encoded
// image, decoded by cv::imdecode (IMREAD_COLOR and IMREAD_UNCHANGED) and fed
// to gaze::vision::StereoDetector::detect as both left and right, as decoded
// and copied into a frame of the calibration's size (image_inputs.hpp, which
// states the invariants). A violation prints what and aborts, so that
// libFuzzer keeps the input as a crash artifact. The detector's sources are
// compiled into the harness (coverage feedback); OpenCV's decoders are
// Debian's, not instrumented: the feedback is the detector's and the
// decoders' outcomes only. docs/FUZZING.md "Image decoding".
#include "image_inputs.hpp"

#include <cstdio>
#include <cstdlib>
#include <memory>

namespace {

namespace gv = gaze::vision;

/// Two classes (red and green, config/gaze.yaml's defaults) on a 160x120
/// pair (the built-in calibration scaled by 1/4: f 125 px): a quarter of the
/// full frame's pixels per detect, 4x the executions; the seeds include
/// 160x120 images (small_*) so that inputs of the right size are common.
gaze::StereoCalibration small_calibration() {
  gaze::StereoCalibration c = gaze::default_stereo_calibration();
  for (gaze::CameraIntrinsics* cam : {&c.left, &c.right}) {
    cam->width_px = 160;
    cam->height_px = 120;
    cam->fx_px = cam->fy_px = 125.0;
    cam->cx_px = 80.0;
    cam->cy_px = 60.0;
  }
  return c;
}

struct Harness {
  gaze::StereoCalibration cal = small_calibration();
  gv::StereoDetector det{cal, params()};
  cv::Mat work = cv::Mat(cal.left.height_px, cal.left.width_px, CV_8UC3);  // not {}: that is the initializer-list constructor
  static gv::DetectorParams params() {
    gv::DetectorParams p;
    gv::ColourClass green;
    green.target_id = 1;
    green.name = "green";
    green.h_lo = 45;
    green.h_hi = 75;
    p.classes.push_back(green);
    return p;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static Harness* h = new Harness();  // never freed: libFuzzer's leak check ignores it
  const gv::fuzz::DecodeCheck c = gv::fuzz::check_image_bytes(data, size, h->det, h->work);
  if (!c.violation.empty()) {
    std::fprintf(stderr, "INVARIANT VIOLATED: %s (input %zu bytes, outcome %s, image %dx%d)\n", c.violation.c_str(),
                 size, gv::fuzz::to_string(c.outcome), c.cols, c.rows);
    std::abort();
  }
  return 0;
}
