#pragma once
/// The DDS side of vision_gateway: the writers (observation, truth, health),
/// the optional record log, and the two run loops (event-driven for UDP,
/// clocked for sim and replay). main.cpp lists topics, QoS, rates and failure
/// reactions.
#include "sources.hpp"
#include "stereo_pipeline.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/sd_notify.hpp"
#include "gaze/dds/topics.hpp"

#include <memory>
#include <string>

namespace gaze::vision {

/// What main builds before DDS starts: one of the sources (and what it needs).
struct Sources {
  std::unique_ptr<UdpReceiver> udp;
  std::unique_ptr<BaseMotionSource> base;  ///< outlives `timed` and `frames`
  std::unique_ptr<TimedSource> timed;      ///< sim, replay
  std::string label;
  std::unique_ptr<StereoRig> rig;          ///< camera, render
  std::unique_ptr<StereoRig> wide_rig;     ///< render with stereo.wide: the wide-angle pair
  std::unique_ptr<JointHistory> history;
  std::unique_ptr<FrameSource> frames;
  RenderSource* render = nullptr;          ///< frames, when it is the rendered camera
  std::unique_ptr<StereoPipeline> pipeline;
};

struct GatewayOptions {
  double duration_s = 0.0;          ///< 0: until SIGINT/SIGTERM
  int min_readers = 1;              ///< matched observation readers to wait for before publishing
  double wait_for_readers_s = 10.0; ///< ... for at most this long, then start anyway
  std::string record_path;          ///< "": no record
  double health_period_s = 1.0;
};

class Gateway {
 public:
  static constexpr const char* kService = "vision_gateway";
  /// Joins the DDS domain and creates the writers (truth only if with_truth).
  /// Throws dds::DdsError, or ReplayLogError if the record file cannot be created.
  Gateway(const GazeConfig& config, const GatewayOptions& options, bool with_truth);
  /// Waits for readers, then receives and publishes datagrams until shutdown
  /// or the duration. Returns the exit status.
  int run_udp(UdpReceiver& rx, const WireLimits& limits);
  /// Waits for readers, starts the clock and publishes what `src` delivers
  /// (and the truth, when the source has it). `label` names the source in the health state.
  int run_timed(TimedSource& src, gaze_msgs_ObservationSource kind, const std::string& label);
  /// The stereo front end (camera, render): subscribes to gaze/joint_state
  /// (into `history`, which poses the cameras), waits for readers, starts the
  /// source (FrameSource::start), then detects, triangulates and publishes
  /// every pair `src` delivers (and the truth, when it has it).
  /// `rendered`: SOURCE_RENDER(_WIDE) observations, else SOURCE_CAMERA(_WIDE).
  int run_stereo(FrameSource& src, StereoPipeline& pipeline, JointHistory& history, bool rendered);

 private:
  void publish(const gaze_msgs_TargetObservation& o);
  void record(const gaze_msgs_TargetObservation& o);
  void publish_health(const std::string& state);
  /// false if a shutdown was requested while waiting.
  bool wait_for_readers();
  /// A timed run's start: READY=1, the wait for readers, then the epoch (the
  /// realtime and monotonic instants of t = 0, also the record's origin).
  /// false: stopped before the start (its health state written).
  bool start_clock(int64_t& epoch_rt_ns, int64_t& epoch_mono_ns);
  /// The truth samples of every 10 ms step up to t_ns (since the epoch) not yet written.
  void publish_truth(const TimedSource& src, int64_t epoch_rt_ns, int64_t t_ns, int64_t& next_k);
  /// Every joint-state sample received into `history`.
  void take_joint_states(JointHistory& history);

  const GazeConfig& config_;
  GatewayOptions options_;
  uint32_t instance_id_;
  dds::Participant participant_;
  dds::ShutdownSignal shutdown_;
  service::SystemdNotifier sd_;  // READY=1 when a run starts, WATCHDOG=1 from its loop
  dds::SystemQos qos_;
  dds::Writer<gaze_msgs_TargetObservation> observation_;
  std::unique_ptr<dds::Writer<gaze_msgs_TargetTruth>> truth_;
  std::unique_ptr<dds::Reader<gaze_msgs_JointState>> joint_state_;  // stereo sources only
  gaze_msgs_JointState js_buf_[16];
  dds_sample_info_t js_info_[16];
  dds::Writer<gaze_msgs_ServiceHealth> health_;
  std::unique_ptr<ReplayLogWriter> record_;
  bool record_origin_set_ = false;
  int64_t record_origin_ns_ = 0;
};

}  // namespace gaze::vision
