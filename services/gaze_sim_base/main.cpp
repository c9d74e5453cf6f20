// gaze_sim_base: the simulator's moving base under the simulated head (not
// part of the product: a real robot's IMU or torso joint state publishes
// gaze/base_motion instead).
//
// Every 1 ms (absolute-time sleeps; SCHED_FIFO just below the servo loop's
// servo_gateway.sched_fifo_priority when allowed) it delivers what the
// simulated IMU (gaze::SimImu on the core's base motion --base-motion,
// sim_imu.*: period, delay, noise, as in gaze_sim) has delivered by now on
// the base's clock, each sample stamped at its sampling instant.
//
// Topics (QoS: gaze::dds::system_qos, docs/TOPICS.md):
//   reads  gaze/target_truth  TargetTruth  10 ms  the base's time origin is the vision gateway's epoch
//                                                 (stamp_ns - trajectory_time_s of its truth), so that the
//                                                 camera and the base agree on the base's pose at every
//                                                 instant; nothing is published before the first truth; a
//                                                 new origin (a restarted vision gateway) restarts the IMU
//   writes gaze/base_motion   BaseMotion   5 ms   the head base's motion in the world frame; best effort,
//                                                 keep last 16, deadline 1.5 x T, automatic liveliness
// Fault injection: --base-motion-stop-after S withholds the samples taken
// after base time S (the stream stops, the base keeps moving): the
// controllers' fallback (docs/FAULTS.md).
// Started by deploy/launch.sh --base-motion (with the same motion to the
// vision gateway's simulated camera); needs CYCLONEDDS_URI as every service.
#include "gaze/config.hpp"
#include "gaze/dds/convert.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/base_motion_sim.hpp"
#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <memory>

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"gaze_sim_base: the simulated moving base and its IMU, published on gaze/base_motion (simulator only)"};
  app.set_version_flag("--version", gaze::version_line("gaze_sim_base"));
  gaze::service::LoopOptions opt;
  opt.config_path = gaze::default_config_path();
  std::string base_motion;
  double stop_after_s = 0.0;
  app.add_option("--base-motion", base_motion,
                 "the head base's motion: torso-yaw | walk | FILE.csv (header t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad), "
                 "time 0 the vision gateway's epoch (from gaze/target_truth); give the vision gateway the same "
                 "(docs/CORE.md \"Egomotion compensation\")")
      ->required();
  app.add_option("--base-motion-stop-after", stop_after_s,
                 "fault injection: base-motion samples taken after this base time are not published (the stream stops; "
                 "the head keeps moving with the base) [s]; 0: never")
      ->check(CLI::Range(0.0, 86400.0));
  gaze::service::add_loop_options(app, opt);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("gaze_sim_base", opt.log_level);
  const gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.config_path, opt.model);
  std::unique_ptr<gaze::BaseMotionSource> base;
  try {
    base = gaze::make_base_motion(base_motion);
  } catch (const std::exception& e) {
    spdlog::critical("--base-motion: {}", e.what());
    return 2;
  }
  try {
    const auto& svc = cfg.services.servo;
    spdlog::info("scheduling: {}", gaze::service::apply_realtime(opt, std::max(0, svc.sched_fifo_priority - 1), svc.lock_memory));
    gaze::dds::Participant participant("gaze_sim_base", cfg.services.dds.domain_id, cfg.robot_id);
    const gaze::dds::SystemQos qos = gaze::dds::system_qos(cfg);
    namespace topic = gaze::dds::topic;
    gaze::dds::Writer<gaze_msgs_BaseMotion> writer(participant, topic::kBaseMotion, qos.base_motion);
    gaze::dds::Reader<gaze_msgs_TargetTruth> truth_reader(participant, topic::kTruth, qos.truth);
    gaze::dds::ShutdownSignal shutdown(participant);
    spdlog::info("moving base {}: published on {} every {} ms, {} ms late (sim_imu), gyro noise {} rad/s; time 0: the "
                 "vision gateway's epoch (waiting for {}){}",
                 base->name(), topic::kBaseMotion, cfg.sim_imu.period_s * 1e3, cfg.sim_imu.delay_s * 1e3,
                 cfg.sim_imu.gyro_noise_radps, topic::kTruth,
                 stop_after_s > 0 ? fmt::format("; fault injection: nothing published after {:.3f} s", stop_after_s)
                                  : std::string());
    std::unique_ptr<gaze::SimImu> imu;
    int64_t epoch_rt = 0;  // realtime of the base's time 0 (0: not known yet)
    uint64_t seq = 0, withheld = 0;
    bool stop_logged = false;
    gaze_msgs_TargetTruth truths[16];
    dds_sample_info_t infos[16];
    gaze_msgs_BaseMotion msg{};
    gaze::BaseMotion sample;
    const int64_t end_mono =
        opt.duration_s > 0 ? gaze::service::monotonic_ns() + gaze::dds::seconds_to_ns(opt.duration_s) : INT64_MAX;
    gaze::service::PeriodicTimer timer(0.001);
    while (!shutdown.requested()) {
      timer.wait();
      const int64_t now_rt = gaze::dds::now_ns();
      if (gaze::service::monotonic_ns() >= end_mono) break;
      // The time origin from the vision gateway's truth (every sample says
      // it: stamp - trajectory time; a new origin restarts the IMU).
      for (int k = 16; k == 16;) {
        k = truth_reader.take(truths, infos, 16);
        for (int i = 0; i < k; ++i) {
          const int64_t origin = truths[i].stamp_ns - std::llround(truths[i].trajectory_time_s * 1e9);
          if (epoch_rt != 0 && std::llabs(origin - epoch_rt) <= 2000000LL) continue;
          spdlog::info("moving base {}: time origin {} ns from {} ({}), base time now {:.3f} s", base->name(), origin,
                       topic::kTruth, epoch_rt == 0 ? "the vision gateway's epoch" : "a new epoch: IMU restarted",
                       static_cast<double>(now_rt - origin) * 1e-9);
          epoch_rt = origin;
          imu = std::make_unique<gaze::SimImu>(*base, cfg.sim_imu);  // rare: a (re)start of the vision gateway
        }
      }
      if (epoch_rt == 0) continue;
      const double t = static_cast<double>(now_rt - epoch_rt) * 1e-9;
      if (t < 0.0) continue;
      // Every sample the simulated IMU delivers by now, stamped at its sampling instant.
      imu->capture_until(t);
      while (imu->deliver(t, sample)) {
        if (stop_after_s > 0 && sample.t_s >= stop_after_s) {
          ++withheld;
          if (!stop_logged) {
            spdlog::warn("moving base: fault injection: base-motion samples after {:.3f} s withheld (the stream stops, "
                         "the base keeps moving)",
                         stop_after_s);
            stop_logged = true;
          }
          continue;
        }
        gaze::dds::base_motion_to_idl(sample, epoch_rt, ++seq, msg);
        writer.write(msg);
      }
    }
    spdlog::info("moving base {}: {} base-motion samples published{}", base->name(), seq,
                 withheld > 0 ? fmt::format(", {} withheld (--base-motion-stop-after)", withheld) : std::string());
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return 0;
}
