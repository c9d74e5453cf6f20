// gaze_controller: the estimation-and-control service (the paper's Fig. 3),
// a thin adapter around gaze::ControllerNode. Its topics, QoS, rates and
// failure reactions: controller_service.hpp.
#include "controller_service.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/sd_notify.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/start_check.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <cstdint>

namespace {

using gaze::dds::now_ns;
using gaze::service::monotonic_ns;

struct Options {
  gaze::service::LoopOptions loop;
  int controller_id = -1, strength = -1;
  std::string egomotion_compensation;
  bool skip_start_check = false;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("--controller-id", o.controller_id, "instance id in commands and status (default: controller_service.controller_id)")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--ownership-strength", o.strength,
                 "ownership strength of the command writer, arbitrated by the servo gateway (default: controller_service.ownership_strength; "
                 "a hot standby uses a lower one)")
      ->check(CLI::Range(0, 1000000));
  app.add_option("--egomotion-compensation", o.egomotion_compensation,
                 "on: use gaze/base_motion when it comes (the target tracked in the world frame, the base's motion fed "
                 "forward); off: ignore it (default: egomotion.compensation)")
      ->check(CLI::IsMember({"on", "off"}));
  gaze::service::add_loop_options(app, o.loop);
  gaze::service::add_start_check_option(app, o.skip_start_check);
}

// The cycles until the duration is over or a stop is asked for. Returns the
// exit status (4: an intrusion).
int run(const gaze::GazeConfig& cfg, const Options& opt, gaze::controller_service::ControllerDds& io,
        gaze::ControllerNode& node) {
  const double T = cfg.control_period_s;
  gaze::service::PeriodicTimer timer(T);
  gaze::service::LatencyHistogram lateness;
  gaze::service::SystemdNotifier sd;  // Type=notify: READY=1, then WATCHDOG=1 while the loop runs
  sd.ready(fmt::format("controller {}, control loop {} ms", node.params().controller_id, T * 1e3));
  const int64_t end_mono =
      opt.loop.duration_s > 0 ? monotonic_ns() + gaze::dds::seconds_to_ns(opt.loop.duration_s) : INT64_MAX;
  while (!io.shutdown().requested()) {
    const int64_t tick_mono = timer.wait();
    const int64_t wake_mono = monotonic_ns();
    lateness.add(wake_mono - tick_mono);
    const int64_t wake_rt = now_ns();
    const int64_t wake_mono2 = monotonic_ns();
    if (wake_mono >= end_mono) break;
    sd.alive(wake_mono);
    node.begin_cycle(tick_mono, wake_mono, wake_rt, wake_mono2);
    io.take_inputs(node);
    node.step();
    const int64_t compute_end = now_ns();
    io.publish_command(node);
    io.take_applies(node);
    if (const int64_t shift = node.phase_shift_ns(); shift != 0) timer.shift_next_ns(shift);
    const gaze::CycleReport& r = node.finish_cycle(compute_end, timer.skipped_ticks());
    io.publish_cycle(node, r);
    if (r.exit_requested) break;
  }
  sd.stopping("stopping");
  io.publish_final(node);
  node.log_summary(timer.skipped_ticks());
  const double margin_s = (cfg.services.dds.deadline_margin - 1.0) * T;
  spdlog::info("period jitter (wake-up lateness) over {} cycles: p50 {:.0f} us, p99 {:.0f} us, max {:.0f} us; "
               "later than the deadline margin ({:.0f} ms): {}; offered deadline misses on commands: {}",
               lateness.count(), lateness.percentile_us(0.5), lateness.percentile_us(0.99), lateness.max_us(),
               margin_s * 1e3, lateness.above(static_cast<int64_t>(margin_s * 1e9)), io.command_deadlines_missed());
  return node.intrusion() ? 4 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"gaze_controller: the estimation-and-control service of the distributed gaze controller (30 ms loop)"};
  app.set_version_flag("--version", gaze::version_line("gaze_controller"));
  Options opt;
  opt.loop.config_path = gaze::default_config_path();
  add_options(app, opt);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("gaze_controller", opt.loop.log_level);
  gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.loop.config_path, opt.loop.model);
  auto& svc = cfg.services.controller;
  if (opt.controller_id > 0) svc.controller_id = opt.controller_id;
  if (opt.strength >= 0) svc.ownership_strength = opt.strength;
  if (!opt.egomotion_compensation.empty()) cfg.controller.egomotion.compensation = opt.egomotion_compensation == "on";
  try {
    // A second controller for this head (not a standby: the same id or strength) is refused before it writes.
    if (!opt.skip_start_check) {
      gaze::dds::StartCheckOptions sc;
      sc.wait_s = gaze::dds::start_check_wait_s(cfg.services.dds);
      sc.own_strength = svc.ownership_strength;
      sc.own_controller_id = svc.controller_id;
      if (const int rc = gaze::dds::check_head_free("gaze_controller", gaze::dds::HeadRole::kController,
                                                    cfg.services.dds.domain_id, cfg.robot_id, sc)) {
        return rc;
      }
    }
    // Real-time first: Cyclone's receive and event threads, created with the
    // participant, inherit the policy, so that a reader's deadline and lease
    // checks are not starved while the loop itself runs SCHED_FIFO.
    spdlog::info("scheduling: {}", gaze::service::apply_realtime(opt.loop, svc.sched_fifo_priority, svc.lock_memory));
    gaze::controller_service::ControllerDds io(cfg, svc.ownership_strength);
    gaze::service::SpdlogSink log;
    const auto id = static_cast<uint32_t>(svc.controller_id);
    gaze::ControllerNode node(*cfg.head, cfg.controller, gaze::controller_node_params(cfg, id), monotonic_ns(), &log);
    spdlog::info("controller {} (ownership strength {}), {} joints, T = {} ms, model {}; egomotion compensation {}", id,
                 svc.ownership_strength, cfg.head->dof(), cfg.control_period_s * 1e3, cfg.model.urdf_path,
                 cfg.controller.egomotion.compensation ? "on (when gaze/base_motion comes)" : "off");
    return run(cfg, opt, io, node);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}
