#pragma once
/// The simulator's sections of the configuration (sim_head, camera,
/// paper_trajectory, sim, sim_imu): plain parameter structs, no behaviour.
/// The configuration loader (config.hpp) parses them with the rest of the
/// file, so that an unknown key is an error everywhere; the simulator that
/// uses them is the library gaze_sim (common/sim/).
#include "gaze/types.hpp"

#include <Eigen/Core>

#include <cstdint>

namespace gaze {

/// Simulated head (gaze/sim_head.hpp, section sim_head).
struct SimHeadParams {
  double servo_period_s = 0.001;  ///< servo loop period [s] (1 kHz)
  double time_constant_s = 0.010; ///< first-order velocity lag [s]
  VecJ accel_max_radps2;          ///< per-joint acceleration limit [rad/s^2]
  VecJ q_initial_rad;             ///< start posture [rad]; empty = range centres
};

/// Simulated stereo camera (gaze/sim_camera.hpp, section camera).
struct SimCameraParams {
  double period_s = 0.050;   ///< frame period [s]
  double phase_s = 0.007;    ///< first capture instant [s]
  double latency_s = 0.040;  ///< capture -> delivery [s]
  Eigen::Vector3d sigma_m{0.0156, 0.0088, 0.0050};  ///< noise std-dev per axis [m]
  double dropout_probability = 0.0;  ///< chance that a frame is lost [0, 1)
  uint64_t seed = 1;
};

/// Parameters of the paper's experiment (Sect. IV, Fig. 10): several rotations
/// on an ellipse, then back and forth along a segment, then at rest, in a plane
/// parallel to (y_B, z_B) at distance plane_x_m (gaze/trajectory.hpp,
/// section paper_trajectory).
struct PaperTrajectoryParams {
  double plane_x_m = 1.10;          ///< distance of the motion plane [m]
  double centre_y_m = 0.0;          ///< centre of the figure in y_B [m]
  double centre_z_m = 0.15;         ///< centre of the figure in z_B [m] (camera height)
  double ellipse_a_m = 0.40;        ///< major half-axis, along y_B [m]
  double ellipse_b_m = 0.25;        ///< minor half-axis, along z_B [m]
  int ellipse_turns = 3;            ///< number of rotations
  double segment_length_m = 1.15;   ///< length of the back-and-forth segment [m]
  double segment_angle_rad = 0.35;  ///< segment inclination in the (y,z) plane [rad]
  int segment_passes = 4;           ///< number of single passes (there and back = 2)
  double peak_speed_mps = 2.0;      ///< highest target speed reached [m/s]
  double rest_s = 5.0;              ///< time at rest at the end [s]
};

/// What the controller is told about the target (gaze_sim --sensing).
enum class Sensing : uint8_t {
  kCamera,  ///< the simulated camera: sampled, noisy, late (the real thing)
  /// The true position, velocity and acceleration at every control instant:
  /// no latency, noise or sampling. Control law, IK, limits and servos are
  /// unchanged, so it is the floor of what this head and law can do.
  kIdeal,
};

/// The closed-loop run (gaze/closed_loop.hpp, section sim).
struct SimParams {
  Sensing sensing = Sensing::kCamera;
  double duration_s = 0.0;  ///< 0: the trajectory's duration
  double start_s = 0.0;     ///< first control instant [s]
  /// The target is held at its start position for this long before the
  /// trajectory runs, so the head has acquired it (as in the paper's runs,
  /// where the robot looks at the cup before it moves). Errors are counted
  /// from the end of this lead-in [s].
  double settle_s = 1.5;
  /// Commands reach the simulated servos this much later (a network between
  /// controller and servo gateway) [s]; the controller is told the delay as
  /// its measured loop delay (CycleInput::loop_delay_s).
  double command_delay_s = 0.0;
};

/// The simulated IMU on the base (gaze/base_motion_sim.hpp, section sim_imu;
/// gaze_sim --base-motion): samples the true base motion every period_s,
/// adds noise, delivers each sample delay_s later.
struct SimImuParams {
  double period_s = 0.005;            ///< [s] (200 Hz)
  double delay_s = 0.005;             ///< sampling -> delivery [s]
  double gyro_noise_radps = 0.0;      ///< white noise on omega, per axis [rad/s]
  double orientation_noise_rad = 0.0; ///< white noise on the orientation, per axis (small rotation) [rad]
  double velocity_noise_mps = 0.0;    ///< white noise on v, per axis [m/s]
  double position_noise_m = 0.0;      ///< white noise on p, per axis [m]
  uint64_t seed = 7;
  /// Fault injector (tests): samples taken in [outage_from_s, outage_to_s)
  /// are never delivered (a stream that stops, and comes back). Off: from >= to.
  double outage_from_s = 0.0, outage_to_s = 0.0;
};

}  // namespace gaze
