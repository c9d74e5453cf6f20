// vision_gateway: the target observations of the distributed gaze controller.
//
// Publishes
//   gaze/target_observation  TargetObservation, best effort, keep last 4,
//                            deadline dds.deadline_margin x camera.period_s
//                            (1.5 x 50 ms); one sample per camera frame and
//                            target (20 Hz per target), written as soon as it is
//                            received (udp) or due (sim, replay: capture +
//                            camera.latency_s). target_id: udp from the datagram
//                            (v1: 0), sim 0, 1, ... (--extra-target), replay
//                            from the log's target_id column (0 without it).
//   gaze/target_truth        TargetTruth, reliable, keep last 64; sim only,
//                            every dds.truth_period_s (10 ms) one sample per
//                            target (target_id set), stamped on the gateway's
//                            epoch + the trajectory time.
//   gaze/health              ServiceHealth, reliable, transient local; once per
//                            second and at exit. Writer counters; `rejected` of
//                            the observation writer = refused UDP datagrams; the
//                            state string has the per-reason counts.
// Subscribes to gaze/joint_state (camera and render sources only: the cameras' poses
// at each exposure; best effort, keep last 1, taken every 1 ms into a 2.56 s history).
//
// Sources (vision_gateway.source, --source):
//   udp     datagrams of the stereo image-processing computer (wire formats v1,
//           target 0, and v2, with a target id; docs/WIRE_FORMATS.md) on
//           vision_gateway.udp_address:udp_port; sequence and capture time
//           judged per target id, at most 8 targets active at once;
//           publish_time = receipt, capture time from the sender's clock
//           (clocks synchronised with PTP/chrony). Reception starts once
//           --min-readers readers are matched (datagrams queued meanwhile are
//           dropped), at most wait_for_readers_s.
//   sim     the core's SimCamera (camera: section: noise, latency, dropouts) on
//           --trajectory (target 0), held still for sim.settle_s first; each
//           --extra-target SPEC adds target 1, 2, ... on its own trajectory,
//           seen by its own SimCamera (same parameters, seed camera.seed + id)
//           in the same loop; clock started once --min-readers readers are
//           matched (at most wait_for_readers_s). --base-motion torso-yaw|walk|
//           FILE.csv: the head base moves (docs/CORE.md "Egomotion
//           compensation"): the trajectories are in the world frame W and
//           the cameras see them from the moving base B, the base's time 0
//           being this gateway's epoch (the simulator's gaze_sim_base
//           takes the same origin from gaze/target_truth, whose
//           trajectory_time_s is the time since the epoch); the truth stays
//           the target in B at its instant.
//   render  the stereo front end on the simulator's rendered stereo camera
//           (docs/VISION.md): the same targets as sim (--trajectory,
//           --extra-target, --base-motion) drawn as coloured balls (stereo.*)
//           into both cameras' images, posed by the head's joint state
//           (subscribes to gaze/joint_state) at each instant of the exposure,
//           every camera.period_s, released camera.latency_s after the
//           exposure midpoint; then detected and triangulated as camera's.
//           Publishes gaze/target_truth as sim does.
//   camera  the stereo front end on real images: stereo.left_source and
//           right_source (--left, --right): V4L2 devices, video files or
//           image folders, or one side-by-side source; HSV colour
//           segmentation per target id (stereo.target_hsv), epipolar and
//           disparity checks, triangulation with the calibration
//           (stereo.calibration), the point and its covariance carried into
//           B with the joint state at the exposure midpoint (--fixed-cameras:
//           at model.q_initial_rad). capture_time = exposure midpoint
//           (docs/VISION.md "Stamps").
//   replay  a recorded CSV log (--replay or vision_gateway.replay_file) with
//           its original timing relative to a new epoch (rows in order of
//           capture time), same start rule.
//
// Failure reactions
//   stereo: a pair with no blob, two equal blobs, a pair off the epipolar
//     line or out of the disparity bounds, a blob cut by the border: that
//     target gives no observation that frame (counted per reason in the
//     health state); a frame whose exposure the joint state does not cover
//     within stereo.joint_state_max_gap_s: refused (counted); an empty,
//     corrupt or wrong-size image: dropped (counted); a camera silent for 3
//     frame periods: the health state says "STALLED: ..." and nothing is
//     published until frames return; a calibration file with a bad or
//     missing key, or cameras whose image size differs from the
//     calibration's: exit status 2 naming the file and key, or both sizes.
//   bad datagram (size, magic, version, flags, frame, NaN, range, behind the
//     head, clock skew, a 9th target while 8 are active, sequence or time
//     going back for its target): dropped, counted per reason, logged at most
//     once per second per reason; never published.
//   sender silent: nothing is published (readers see the deadline missed);
//     the health state says "silent"; a target whose sender restarts is
//     resynchronised by its RESTART flag or after 1 s of silence of that target.
//   bad configuration or option, bad --trajectory or --extra-target,
//     missing/malformed replay log, UDP port in use: exit status 2 (1 for DDS errors) with a message naming the cause.
//   too few readers after wait_for_readers_s: warns and starts anyway.
//   SIGINT/SIGTERM: stops within ~50 ms, final health sample, exit 0.
#include "gateway.hpp"
#include "frame_sources.hpp"
#include "sources.hpp"
#include "stereo_pipeline.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/start_check.hpp"
#include "gaze/make_trajectory.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

namespace {

std::string default_config() {
  return gaze::default_config_path();
}

[[noreturn]] void fail_start(const std::string& what) {
  spdlog::critical("{}", what);
  std::exit(2);
}

/// The sim source's targets: --trajectory (target 0) and each --extra-target,
/// seen from the moving base of --base-motion (kept in src.base).
std::unique_ptr<gaze::vision::SimSource> make_sim(const gaze::GazeConfig& config, const std::string& trajectory,
                                                  const std::vector<std::string>& extra_targets,
                                                  const std::string& base_motion, gaze::vision::Sources& src) {
  auto traj = gaze::make_trajectory(trajectory, config);
  src.label = "sim " + traj->name();
  spdlog::info("sim: trajectory {} ({:.1f} s after a {:.1f} s lead-in), camera {:.0f} ms, latency {:.0f} ms, seed {}",
               traj->name(), traj->duration_s(), config.sim.settle_s, config.camera.period_s * 1e3,
               config.camera.latency_s * 1e3, config.camera.seed);
  if (!base_motion.empty()) {
    src.base = gaze::make_base_motion(base_motion);
    spdlog::info("sim: moving base {}: the trajectories are in the world frame, seen from the moving base (time 0: "
                 "this gateway's epoch)",
                 src.base->name());
    src.label += " base " + src.base->name();
  }
  auto sim = std::make_unique<gaze::vision::SimSource>(std::move(traj), config.sim.settle_s, config.camera, src.base.get());
  for (const std::string& spec : extra_targets) {
    auto extra = gaze::make_trajectory(spec, config);
    const std::string name = extra->name();
    const double extra_s = extra->duration_s();
    const uint32_t id = sim->add_target(std::move(extra));
    spdlog::info("sim: target {}: trajectory {} ({:.1f} s after the lead-in), camera seed {}", id, name, extra_s,
                 sim->camera(id).seed);
  }
  if (!extra_targets.empty()) src.label += fmt::format(" + {} target(s)", extra_targets.size());
  return sim;
}

/// The stereo front end: the rig from the model and calibration, the joint
/// history, the pipeline, and the frames (the rendered camera on the sim
/// source's targets, or real cameras / files).
void make_stereo(const gaze::GazeConfig& config, const std::string& source, bool fixed_cameras,
                 const std::string& trajectory, const std::vector<std::string>& extra_targets,
                 const std::string& base_motion, gaze::vision::Sources& src) {
  const gaze::StereoCalibration& cal = config.stereo.cal;
  spdlog::info("stereo: calibration {} ({}x{}, f {:.1f} px, baseline {:.4f} m{})",
               cal.source.empty() ? "built in" : cal.source, cal.left.width_px, cal.left.height_px, cal.left.fx_px,
               cal.baseline_m(), cal.rms_px > 0.0 ? fmt::format(", rms {:.3f} px", cal.rms_px) : std::string());
  src.rig = std::make_unique<gaze::StereoRig>(*config.head, cal);
  src.history = std::make_unique<gaze::vision::JointHistory>(config.head->dof());
  if (config.stereo.wide) {
    const gaze::StereoCalibration& w = config.stereo.wide_cal;
    const Eigen::Vector3d& off = config.stereo.wide_offset_m;
    spdlog::info("stereo: wide-angle pair, calibration {} ({}x{}, f {:.1f} px, baseline {:.4f} m), mounted ({:.3f}, "
                 "{:.3f}, {:.3f}) m from the narrow cameras",
                 w.source.empty() ? "built in" : w.source, w.left.width_px, w.left.height_px, w.left.fx_px,
                 w.baseline_m(), off.x(), off.y(), off.z());
    src.wide_rig = std::make_unique<gaze::StereoRig>(*config.head, w, off);
  }
  gaze::VecJ fixed_q;
  if (source == "render") {
    auto sim = make_sim(config, trajectory, extra_targets, base_motion, src);
    auto render = std::make_unique<gaze::vision::RenderSource>(config, *src.rig, std::move(sim), *src.history,
                                                               src.wide_rig.get());
    src.render = render.get();
    src.frames = std::move(render);
  } else {
    if (fixed_cameras) {
      fixed_q = config.sim_head.q_initial_rad;
      spdlog::info("stereo: fixed cameras, posed at model.q_initial_rad");
    }
    if (config.stereo.wide) {
      src.frames = std::make_unique<gaze::vision::FourCameraSource>(config.stereo);
    } else {
      src.frames = std::make_unique<gaze::vision::CameraPairSource>(config.stereo, cal);
    }
  }
  src.pipeline =
      std::make_unique<gaze::vision::StereoPipeline>(config, *src.rig, *src.history, fixed_q, src.wide_rig.get());
  spdlog::info("stereo: {}; {} colour class(es)", src.frames->describe(), config.stereo.target_hsv.size() / 6);
}

/// The start-up check (gaze/dds/start_check.hpp): 0 free, else the exit status.
int start_check(const gaze::GazeConfig& config) {
  gaze::dds::StartCheckOptions sc;
  sc.wait_s = gaze::dds::start_check_wait_s(config.services.dds);
  return gaze::dds::check_head_free(gaze::vision::Gateway::kService, gaze::dds::HeadRole::kVisionSource,
                                    config.services.dds.domain_id, config.robot_id, sc);
}

/// The options of the stereo sources (camera, render).
struct StereoCli {
  std::string left_source, right_source, wide_left_source, wide_right_source;
  bool side_by_side = false, fixed_cameras = false, wide = false;
  double stall_after_s = -1.0, stall_for_s = 0.0;
};

void add_stereo_options(CLI::App& app, StereoCli& st) {
  app.add_option("--left", st.left_source,
                 "camera: the left camera, /dev/videoN | video file | folder of images (overrides stereo.left_source)");
  app.add_option("--right", st.right_source, "camera: the right camera, the same kinds (overrides stereo.right_source)");
  app.add_flag("--side-by-side", st.side_by_side, "camera: --left's frames hold left | right side by side");
  app.add_flag("--fixed-cameras", st.fixed_cameras,
               "camera: the cameras do not move with the head (videos of a fixed rig): posed at model.q_initial_rad "
               "instead of the joint state");
  app.add_flag("--wide", st.wide,
               "camera, render: the wide-angle pair too (sets stereo.wide): a target outside the narrow cameras' "
               "field is acquired in the wide ones, then tracked in the narrow ones");
  app.add_option("--wide-left", st.wide_left_source,
                 "camera, with --wide: the wide pair's left camera, the same kinds (overrides stereo.wide_left_source)");
  app.add_option("--wide-right", st.wide_right_source,
                 "camera, with --wide: its right camera (overrides stereo.wide_right_source)");
  app.add_option("--camera-stall-after", st.stall_after_s,
                 "render, fault injection: the cameras deliver nothing from this time after the start [s] (a stalled "
                 "or unplugged camera), for --camera-stall-for seconds, then frames return")
      ->check(CLI::Range(0.0, 86400.0));
  app.add_option("--camera-stall-for", st.stall_for_s, "render, fault injection: the stall's length [s]")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 86400.0));
}

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();  // before any thread exists

  CLI::App app{
      "vision_gateway: publishes the target observations (gaze/target_observation) from the vision computer's UDP "
      "datagrams, the stereo front end on two cameras (camera) or on the rendered stereo camera (render), the 3-D "
      "simulated camera (sim) or a recorded log; the true target (gaze/target_truth) in simulation."};
  app.set_version_flag("--version", gaze::version_line("vision_gateway"));
  std::string config_path = default_config();
  std::string source;
  int udp_port = 0;
  std::string trajectory = "paper";
  std::vector<std::string> extra_targets;
  int64_t seed = -1;
  std::string replay_path, record_path, base_motion;
  int min_readers = 1;
  double duration_s = 0.0;
  std::string log_level = "info";
  app.add_option("--config", config_path, "configuration file (YAML)")->capture_default_str();
  std::string model;
  gaze::service::add_model_option(app, model);
  app.add_option("--source", source, "observation source (default: vision_gateway.source)")
      ->check(CLI::IsMember({"sim", "udp", "replay", "camera", "render"}));
  StereoCli st;
  add_stereo_options(app, st);
  app.add_option("--udp-port", udp_port, "udp: port to receive on (default: vision_gateway.udp_port)")
      ->check(CLI::Range(1, 65535));
  app.add_option("--trajectory", trajectory,
                 "sim: trajectory of target 0: paper | static | step | figure8 | point:X,Y,Z | FILE.csv (header t,x,y,z)")
      ->capture_default_str();
  app.add_option("--extra-target", extra_targets,
                 "sim: one more simulated target (ids 1, 2, ... in the order given) on this trajectory (same specs as "
                 "--trajectory), seen by its own camera with seed camera.seed + id; repeatable")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  app.add_option("--base-motion", base_motion,
                 "sim: a moving head base, torso-yaw | walk | FILE.csv (header t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad): "
                 "the trajectories are in the world frame and seen from the moving base (the same --base-motion as "
                 "gaze_sim_base's; docs/CORE.md \"Egomotion compensation\")");
  app.add_option("--seed", seed, "sim: camera noise seed (overrides camera.seed)")
      ->check(CLI::Range(int64_t{0}, int64_t{2000000000}));
  app.add_option("--replay", replay_path,
                 "replay: observation log (CSV capture_time_s,seq,x_m,y_m,z_m[,target_id]; overrides "
                 "vision_gateway.replay_file, which is relative to the configuration file)");
  app.add_option("--record", record_path,
                 "write the published observations to this log (the same CSV, with the target_id column), any source");
  app.add_option("--min-readers", min_readers,
                 "start (sim/replay: the clock; udp: reception) once this many readers of gaze/target_observation "
                 "are matched, waiting at most vision_gateway.wait_for_readers_s; 0: start at once")
      ->capture_default_str()
      ->check(CLI::Range(0, 64));
  app.add_option("--duration", duration_s, "run for this long [s], then exit; 0: until SIGINT/SIGTERM")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 86400.0));
  app.add_option("--log-level", log_level, "trace | debug | info | warn | error")
      ->capture_default_str()
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  bool skip_start_check = false;
  gaze::service::add_start_check_option(app, skip_start_check);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging(gaze::vision::Gateway::kService, log_level);
  gaze::GazeConfig config = gaze::service::load_or_exit(config_path, model);
  const gaze::VisionGatewayConfig& vg = config.services.vision;
  if (source.empty()) source = vg.source;
  if (seed >= 0) config.camera.seed = static_cast<uint64_t>(seed);
  auto given = [&](const char* opt) { return app.count(opt) > 0; };
  const bool simulated = source == "sim" || source == "render";
  if (!simulated && (given("--trajectory") || given("--seed") || given("--extra-target") || given("--base-motion"))) {
    spdlog::warn("--trajectory/--extra-target/--seed/--base-motion apply to --source sim and render only");
  }
  if (source != "camera" && (given("--left") || given("--right") || given("--side-by-side") || given("--fixed-cameras") ||
                             given("--wide-left") || given("--wide-right"))) {
    spdlog::warn("--left/--right/--side-by-side/--fixed-cameras/--wide-left/--wide-right apply to --source camera only");
  }
  if (st.wide && source != "camera" && source != "render") spdlog::warn("--wide applies to --source camera and render only");
  if (!st.left_source.empty()) config.stereo.left_source = st.left_source;
  if (!st.right_source.empty()) config.stereo.right_source = st.right_source;
  if (st.side_by_side) config.stereo.side_by_side = true;
  if (st.wide) config.stereo.wide = true;
  if (!st.wide_left_source.empty()) config.stereo.wide_left_source = st.wide_left_source;
  if (!st.wide_right_source.empty()) config.stereo.wide_right_source = st.wide_right_source;
  if (source != "udp" && given("--udp-port")) spdlog::warn("--udp-port applies to --source udp only");
  if (source != "replay" && given("--replay")) spdlog::warn("--replay applies to --source replay only");

  gaze::vision::GatewayOptions opt;
  opt.duration_s = duration_s;
  opt.min_readers = min_readers;
  opt.wait_for_readers_s = vg.wait_for_readers_s;
  opt.record_path = record_path;

  // A second vision source for this head is refused before anything else
  // (a UDP port it holds would hide the cause) and before it writes (docs/FAULTS.md).
  try {
    if (const int rc = skip_start_check ? 0 : start_check(config)) return rc;
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  // Then the source: a bad log, trajectory, camera or port fails before the gateway joins DDS.
  gaze::vision::Sources src;
  try {
    if (source == "udp") {
      src.udp = std::make_unique<gaze::vision::UdpReceiver>(vg.udp_address, udp_port > 0 ? udp_port : vg.udp_port);
    } else if (source == "sim") {
      src.timed = make_sim(config, trajectory, extra_targets, base_motion, src);
    } else if (source == "render" || source == "camera") {
      make_stereo(config, source, st.fixed_cameras, trajectory, extra_targets, base_motion, src);
      if (st.stall_after_s >= 0.0) {
        if (src.render == nullptr) fail_start("--camera-stall-after applies to --source render only");
        src.render->stall(st.stall_after_s, st.stall_for_s);
        spdlog::warn("fault injection: the cameras stall {:.2f} s after the start, for {:.2f} s", st.stall_after_s,
                     st.stall_for_s);
      }
    } else {
      std::string path = replay_path;
      if (path.empty() && !vg.replay_file.empty()) {
        const std::filesystem::path p(vg.replay_file);
        path = p.is_absolute() ? p.string() : (std::filesystem::path(config_path).parent_path() / p).string();
      }
      if (path.empty()) fail_start("--source replay needs a log: give --replay FILE or vision_gateway.replay_file");
      auto rows = gaze::vision::load_replay_log(path);
      spdlog::info("replay: {} observations from {} ({:.3f} s), delivered {:.0f} ms after capture", rows.size(), path,
                   static_cast<double>(rows.back().capture_offset_ns) * 1e-9, config.camera.latency_s * 1e3);
      src.label = "replay";
      src.timed = std::make_unique<gaze::vision::ReplaySource>(std::move(rows), config.camera.latency_s);
    }
  } catch (const std::exception& e) {
    fail_start(e.what());
  }

  try {
    gaze::vision::Gateway gw(config, opt, simulated);
    if (src.udp) {
      gaze::vision::WireLimits limits;
      limits.max_range_m = vg.max_range_m;
      limits.max_clock_skew_s = vg.max_clock_skew_s;
      return gw.run_udp(*src.udp, limits);
    }
    if (src.frames) {
      return gw.run_stereo(*src.frames, *src.pipeline, *src.history, source == "render");
    }
    return gw.run_timed(*src.timed, source == "sim" ? gaze_msgs_SOURCE_SIM : gaze_msgs_SOURCE_REPLAY, src.label);
  } catch (const gaze::vision::ReplayLogError& e) {
    fail_start(e.what());
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}
