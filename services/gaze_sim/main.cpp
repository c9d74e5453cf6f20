// gaze_sim: the closed-loop simulation of the paper's experiment, in one
// process: simulated stereo camera (50 ms, noise, latency) -> adaptive Kalman
// filter + control law + weighted pseudoinverse (30 ms) -> simulated head
// (1 kHz). Prints a summary; optionally writes per-cycle CSV and summary JSON.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "gaze/make_trajectory.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>

#include <fstream>
#include <memory>
#include <iostream>

namespace {

std::string default_config() {
  return gaze::default_config_path();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gaze_sim: closed-loop simulation of adaptive predictive gaze control (camera, controller, head in one process)"};
  app.set_version_flag("--version", gaze::version_line("gaze_sim"));
  std::string config_path = default_config();
  std::string trajectory = "paper";
  std::string variant = "full";
  double duration_s = 0.0;
  int64_t seed = -1;
  double latency_s = -1.0;
  std::string fusion;
  std::string csv_path, json_path;
  bool quiet = false;
  std::string goals_path;
  std::string sensing = "camera";
  double dropout = -1.0;
  double command_delay_s = -1.0;
  std::string beyond_paper;
  std::string model_variant;
  std::string base_motion, egomotion_compensation;
  double imu_delay_s = -1.0, imu_gyro_noise = -1.0, imu_orientation_noise = -1.0;
  double fixed_sigma_q = -1.0;
  app.add_option("--config", config_path, "configuration file (YAML)")->capture_default_str();
  app.add_option("--trajectory", trajectory,
                 "target trajectory: paper | static | step | figure8 | point:X,Y,Z | FILE.csv (header t,x,y,z) | CLASS[:SEED] "
                 "of the suite (docs/QUALITY.md): multisine stopgo steps depth elevation figure8 drift walk | depth_near[:SEED] "
                 "(depth from 2.5 m to 0.3 m)")
      ->capture_default_str();
  app.add_option("--variant", variant,
                 "controller: feedback (K_p = 5, W = I) | feedforward (+K_ff = 1) | adaptive (+adaptive K_p, K_ff) | "
                 "weighted (+weighted pseudoinverse) | full (+self-motion)")
      ->capture_default_str()
      ->check(CLI::IsMember({"feedback", "feedforward", "adaptive", "weighted", "full"}));
  app.add_option("--duration", duration_s, "simulated time [s]; 0 = the whole trajectory")->check(CLI::Range(0.0, 3600.0));
  app.add_option("--seed", seed, "camera noise seed (overrides camera.seed)")->check(CLI::Range(int64_t{0}, int64_t{2000000000}));
  app.add_option("--latency", latency_s, "vision latency [s] (overrides camera.latency_s)")->check(CLI::Range(0.0, 0.4));
  app.add_option("--fusion", fusion, "fuse observations at their capture time or arrival time (overrides estimator.fuse_at_capture)")
      ->check(CLI::IsMember({"capture", "arrival"}));
  app.add_option("--sensing", sensing,
                 "camera: the simulated camera (noise, sampling, latency); ideal: the controller is given the true "
                 "target position, velocity and acceleration at each cycle (the floor of what head and law can do)")
      ->capture_default_str()
      ->check(CLI::IsMember({"camera", "ideal"}));
  app.add_option("--dropout", dropout, "chance that a camera frame is lost (overrides camera.dropout_probability)")
      ->check(CLI::Range(0.0, 0.99));
  app.add_option("--command-delay", command_delay_s,
                 "commands reach the simulated servos this much later, a network in the loop (overrides "
                 "sim.command_delay_s) [s]")
      ->check(CLI::Range(0.0, 0.2));
  app.add_option("--beyond-paper", beyond_paper,
                 "on: the full variant with our additions (full_controller.*); off: the paper's full controller "
                 "(overrides full_controller.beyond_paper)")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--model", model_variant,
                 "head model: 6dof (the paper's 6-joint chain to one camera) | 7dof (ARMAR-III with both eyes and "
                 "vergence, docs/CORE.md \"Two eyes\"): applies models.<name> of the config; default: the config's "
                 "model section as written (6dof in config/gaze.yaml)")
      ->check(CLI::IsMember({"6dof", "7dof"}));
  app.add_option("--base-motion", base_motion,
                 "a moving head base (docs/CORE.md \"Egomotion compensation\"): torso-yaw (yaw +-20 deg at 0.5 Hz about "
                 "a vertical axis 0.1 m behind the neck) | walk (4 cm vertical bobbing at 2 Hz, roll +-3 deg at 1 Hz, "
                 "+-1 cm surge) | FILE.csv (header t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad: the base's pose in the "
                 "world, R = Rz(yaw) Ry(pitch) Rx(roll)). The trajectory is then in the world frame, the camera sees it "
                 "from the moving base, a simulated IMU (sim_imu.*) reports the base's motion, and pointing_error_deg "
                 "stays the error against the true target at each instant; default: a base at rest");
  app.add_option("--egomotion-compensation", egomotion_compensation,
                 "on: the controller tracks the target in the world and feeds the base's motion forward; off: it is "
                 "not told the base's motion (overrides egomotion.compensation, default on)")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--imu-delay", imu_delay_s, "simulated IMU: sampling -> delivery delay (overrides sim_imu.delay_s) [s]")
      ->check(CLI::Range(0.0, 0.5));
  app.add_option("--imu-gyro-noise", imu_gyro_noise,
                 "simulated IMU: white noise on the angular velocity per axis (overrides sim_imu.gyro_noise_radps) [rad/s]")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--imu-orientation-noise", imu_orientation_noise,
                 "simulated IMU: white noise on the orientation per axis (overrides sim_imu.orientation_noise_rad) [rad]")
      ->check(CLI::Range(0.0, 0.1));
  app.add_option("--fixed-sigma-q", fixed_sigma_q,
                 "the tuned-filter reference (docs/QUALITY.md): the estimator is the paper's single Kalman filter at this "
                 "fixed sigma_Q (no eq. 10, no IMM, no rest floor), the rest of the controller unchanged [m/s^2.5]")
      ->check(CLI::Range(1e-3, 1e4));
  app.add_option("--csv", csv_path, "write one row per control cycle to this CSV file");
  app.add_option("--summary-json", json_path, "write the summary to this JSON file");
  app.add_flag("--quiet", quiet, "do not print the summary");
  app.add_option("--goals", goals_path,
                 "timed goal script (YAML, docs/GOALS.md): look at points, track targets 1.., hold, home, ...; the summary "
                 "reports each goal (reached, time to reach, final error)")
      ->check(CLI::ExistingFile);
  CLI11_PARSE(app, argc, argv);

  try {
    gaze::GazeConfig config = gaze::load_config(config_path, model_variant);
    if (seed >= 0) config.camera.seed = static_cast<uint64_t>(seed);
    if (latency_s >= 0.0) config.camera.latency_s = latency_s;
    if (!fusion.empty()) config.controller.estimator.fuse_at_capture = fusion == "capture";
    if (dropout >= 0.0) config.camera.dropout_probability = dropout;
    if (command_delay_s >= 0.0) config.sim.command_delay_s = command_delay_s;
    if (!beyond_paper.empty()) config.controller.full.beyond_paper = beyond_paper == "on";
    if (!egomotion_compensation.empty()) config.controller.egomotion.compensation = egomotion_compensation == "on";
    if (imu_delay_s >= 0.0) config.sim_imu.delay_s = imu_delay_s;
    if (imu_gyro_noise >= 0.0) config.sim_imu.gyro_noise_radps = imu_gyro_noise;
    if (imu_orientation_noise >= 0.0) config.sim_imu.orientation_noise_rad = imu_orientation_noise;
    config.sim.duration_s = duration_s;
    config.sim.sensing = sensing == "ideal" ? gaze::Sensing::kIdeal : gaze::Sensing::kCamera;
    gaze::apply_variant(gaze::parse_variant(variant), config.controller);
    if (fixed_sigma_q > 0.0) gaze::apply_fixed_filter(fixed_sigma_q, config.controller);
    const auto traj = gaze::make_trajectory(trajectory, config);
    gaze::ClosedLoopSim sim(*config.head, config.controller, config.sim_head, config.camera, *traj, config.sim);
    std::unique_ptr<gaze::BaseMotionSource> base;
    if (!base_motion.empty()) {
      base = gaze::make_base_motion(base_motion);
      sim.set_base_motion(*base, config.sim_imu);
    }
    std::vector<std::unique_ptr<gaze::Trajectory>> extra_targets;
    if (!goals_path.empty()) {
      gaze::GoalScript script = gaze::load_goal_script(goals_path, *config.head);
      for (const std::string& spec : script.targets) {
        extra_targets.push_back(gaze::make_trajectory(spec, config));
        sim.add_target(*extra_targets.back());
      }
      sim.set_goals(std::move(script.goals));
    }
    const gaze::SimSummary summary = sim.run(variant);
    if (!quiet) std::cout << gaze::summary_to_text(summary);
    if (!csv_path.empty()) sim.write_csv(csv_path);
    if (!json_path.empty()) {
      std::ofstream out(json_path);
      if (!out) throw std::runtime_error("cannot write '" + json_path + "'");
      out << gaze::summary_to_json(summary) << '\n';
    }
  } catch (const std::exception& e) {
    std::cerr << "gaze_sim: error: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
