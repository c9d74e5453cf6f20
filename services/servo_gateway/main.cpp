// servo_gateway: the 1 kHz servo loop behind DDS. What it is (topics, QoS,
// rates, failure reactions): servo_gateway.hpp. This file parses the
// options, builds the backend and the core's ServoNode from the
// configuration (section servo_gateway), joins DDS and runs the loop.
#include "servo_gateway.hpp"

#include "gaze/dds/start_check.hpp"
#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  CLI::App app{"servo_gateway: the 1 kHz servo loop of the distributed gaze controller, with its own safety layer"};
  app.set_version_flag("--version", gaze::version_line("servo_gateway"));
  gaze::service::LoopOptions opt;
  opt.config_path = gaze::default_config_path();
  std::string backend_name;
  app.add_option("--backend", backend_name, "sim|udp (default: servo_gateway.backend)")
      ->check(CLI::IsMember({"sim", "udp"}));
  gaze::service::add_loop_options(app, opt);
  bool skip_start_check = false;
  gaze::service::add_start_check_option(app, skip_start_check);
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("servo_gateway", opt.log_level);
  gaze::GazeConfig cfg = gaze::service::load_or_exit(opt.config_path, opt.model);
  auto& svc = cfg.services.servo;
  if (!backend_name.empty()) svc.backend = backend_name;
  const gaze::HeadModel& model = *cfg.head;
  // The real servo loop's timing and limits: servo_gateway.period_s,
  // servo_lag_s, accel_max_radps2 (sim_head configures the simulated head's
  // lag only; the simulated backend is stepped on the loop's period).
  const double dt = svc.period_s;

  try {
    // A second servo gateway for this head is refused before it writes (docs/FAULTS.md).
    if (!skip_start_check) {
      gaze::dds::StartCheckOptions sc;
      sc.wait_s = gaze::dds::start_check_wait_s(cfg.services.dds);
      if (const int rc = gaze::dds::check_head_free("servo_gateway", gaze::dds::HeadRole::kServoGateway,
                                                    cfg.services.dds.domain_id, cfg.robot_id, sc)) {
        return rc;
      }
    }
    gaze::servo::UdpBackendParams up;
    up.board_address = svc.board_address;
    up.board_port = svc.board_port;
    up.local_address = svc.local_address;
    up.local_port = svc.local_port;
    up.max_age_s = 5.0 * dt + 0.005;
    gaze::SimHeadParams sim = cfg.sim_head;
    sim.servo_period_s = dt;
    std::unique_ptr<gaze::servo::Backend> backend = svc.backend == "udp" ? gaze::servo::make_udp_backend(model, up)
                                                                          : gaze::servo::make_sim_backend(model, sim);
    gaze::servo::ServoNode node(model, svc.accel_max_radps2, gaze::servo::servo_node_params(cfg));

    // Real-time first: Cyclone's receive and event threads, created with the
    // participant, inherit the policy, so that a reader's deadline and lease
    // checks are not starved while the loop itself runs SCHED_FIFO.
    const std::string rt = gaze::service::apply_realtime(opt, svc.sched_fifo_priority, svc.lock_memory);
    spdlog::info("scheduling: {}", rt);
    gaze::dds::Participant participant("servo_gateway", cfg.services.dds.domain_id, cfg.robot_id);
    gaze::servo::Gateway gateway(cfg, *backend, node, participant);
    return gateway.run(opt.duration_s);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}
