// The stereo front end's run loop of vision_gateway (camera, render): joint
// state in, image pairs through the detector and triangulation, observations
// in B out. docs/VISION.md.
#include "gateway.hpp"

#include "gaze/dds/convert.hpp"
#include "gaze/dds/service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace gaze::vision {
namespace {

/// Frame available -> observations published, per frame [ns]: the last 4096
/// (a fixed buffer), p50 / p99 / max at the end.
class LatencyLog {
 public:
  void add(int64_t ns) {
    buf_[static_cast<size_t>(n_ % kSize)] = ns;
    ++n_;
  }
  std::string summary() {
    const size_t m = static_cast<size_t>(std::min<uint64_t>(n_, kSize));
    if (m == 0) return "no frames";
    std::array<int64_t, kSize>& v = sorted_;
    std::copy(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(m), v.begin());
    std::sort(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m));
    auto q = [&](double f) { return static_cast<double>(v[std::min(m - 1, static_cast<size_t>(f * static_cast<double>(m)))]) * 1e-6; };
    return fmt::format("frame -> published p50 {:.2f} ms, p99 {:.2f} ms, max {:.2f} ms over the last {} frames", q(0.5),
                       q(0.99), static_cast<double>(v[m - 1]) * 1e-6, m);
  }

 private:
  static constexpr size_t kSize = 4096;
  std::array<int64_t, kSize> buf_{};
  std::array<int64_t, kSize> sorted_{};
  uint64_t n_ = 0;
};

}  // namespace

void Gateway::take_joint_states(JointHistory& history) {
  for (;;) {
    const int k = joint_state_->take(js_buf_, js_info_, 16);
    for (int i = 0; i < k; ++i) {
      const gaze_msgs_JointState& j = js_buf_[i];
      if (!history.add(j.stamp_ns, j.position_rad, j.velocity_rad_s, j.n_joints)) {
        joint_state_->counters().rejected.fetch_add(1, std::memory_order_relaxed);
      }
    }
    if (k < 16) break;
  }
}

int Gateway::run_stereo(FrameSource& src, StereoPipeline& pipeline, JointHistory& history, bool rendered) {
  const gaze_msgs_ObservationSource narrow_kind = rendered ? gaze_msgs_SOURCE_RENDER : gaze_msgs_SOURCE_CAMERA;
  const gaze_msgs_ObservationSource wide_kind = rendered ? gaze_msgs_SOURCE_RENDER_WIDE : gaze_msgs_SOURCE_CAMERA_WIDE;
  if (!joint_state_) {
    joint_state_ = std::make_unique<dds::Reader<gaze_msgs_JointState>>(participant_, dds::topic::kJointState,
                                                                       qos_.joint_state);
  }
  int64_t epoch_rt = 0, epoch_mono = 0;
  if (!start_clock(epoch_rt, epoch_mono)) return 0;
  src.start(epoch_rt);  // files and folders from their first frame, the rendered camera's clock
  const std::string label = src.describe();
  const int64_t duration_ns = static_cast<int64_t>(options_.duration_s * 1e9);
  const int64_t health_period_ns = static_cast<int64_t>(options_.health_period_s * 1e9);
  spdlog::info("{}: started (epoch {} ns){}; cameras posed from {}", label, epoch_rt,
               duration_ns > 0 ? fmt::format(", for {:.3f} s", options_.duration_s) : std::string(", until stopped"),
               dds::topic::kJointState);

  service::PeriodicTimer timer(0.001);
  StereoFrame frame;
  std::array<StereoObservation, StereoPipeline::kMaxTargets> obs{};
  gaze_msgs_TargetObservation o{};
  LatencyLog latency;
  int64_t truth_k = 0, next_health = 0, t = 0;
  std::string last_stall;
  bool announced_end = false;
  // What the source reports beyond the pipeline's counts.
  auto source_state = [&](const FrameSourceStatus& st) {
    std::string s;
    if (st.bad_frames > 0) s += fmt::format("; {} bad frames", st.bad_frames);
    if (st.unsynced > 0) s += fmt::format("; {} unsynchronised pairs", st.unsynced);
    if (st.no_joint_state > 0) s += fmt::format("; {} frames not rendered (no joint state)", st.no_joint_state);
    if (st.ended) s += "; source ended";
    return s;
  };
  // The health state (63 characters on the wire): a stall first, then the counts.
  const char* kind_name = rendered ? "render" : "camera";
  auto state = [&](int64_t at) {
    const FrameSourceStatus st = src.status();
    const PipelineCounters& pc = pipeline.counters();
    std::string s = st.stalled.empty() ? std::string() : "STALLED " + st.stalled + "; ";
    s += fmt::format("{} t {:.1f} s, {} pts of {} frames", kind_name, static_cast<double>(at) * 1e-9, pc.points,
                     pc.frames);
    if (pipeline.wide_detector() != nullptr) s += fmt::format(" ({} wide)", pc.wide_points);
    return s + source_state(st);
  };
  while (!shutdown_.requested()) {
    timer.wait();
    t = service::monotonic_ns() - epoch_mono;
    sd_.alive(epoch_mono + t);
    if (duration_ns > 0 && t >= duration_ns) break;
    take_joint_states(history);
    while (src.poll(epoch_rt + t, frame)) {
      const int64_t available_mono = service::monotonic_ns();
      const int n = pipeline.process(frame, obs);
      for (int i = 0; i < n; ++i) {
        const StereoObservation& so = obs[static_cast<size_t>(i)];
        dds::observation_to_idl(so.capture_ns, dds::now_ns(), frame.seq, kFrameHeadBase, so.position_m,
                                so.wide ? wide_kind : narrow_kind, so.target_id, o);
        dds::set_observation_covariance(so.covariance_m2, o);
        publish(o);
      }
      latency.add(service::monotonic_ns() - available_mono);
    }
    if (src.truth() != nullptr) publish_truth(*src.truth(), epoch_rt, t, truth_k);
    if (t >= next_health) {
      const FrameSourceStatus st = src.status();
      if (st.stalled != last_stall) {
        if (!st.stalled.empty()) spdlog::warn("{}: STALLED: {}: no observations until frames return", label, st.stalled);
        if (st.stalled.empty()) spdlog::info("{}: frames again", label);
        last_stall = st.stalled;
      }
      if (st.ended && !announced_end) {
        spdlog::info("{}: the source has ended ({}); idle until stopped", label, pipeline.summary());
        announced_end = true;
      }
      publish_health(state(t));
      next_health += health_period_ns;
    }
  }
  sd_.stopping("stopped");
  publish_health(state(t) + ", stopped");
  spdlog::info("{}: stopped after {:.3f} s: {}{}; {} observations published", label, static_cast<double>(t) * 1e-9,
               pipeline.summary(), source_state(src.status()), observation_.counters().samples.load());
  spdlog::info("{}: {}", label, latency.summary());
  return 0;
}

}  // namespace gaze::vision
