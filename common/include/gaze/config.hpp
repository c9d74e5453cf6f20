#pragma once
/// The configuration file (config/gaze.yaml), read once at start-up with
/// yaml-cpp into the typed parameter structs of the core. Every key is
/// optional (the struct default applies) but, when present, must have the
/// right type and lie in its documented range; unknown keys are errors.
#include "gaze/gaze_controller.hpp"
#include "gaze/head_model.hpp"
#include "gaze/sim_params.hpp"
#include "gaze/stereo_camera.hpp"

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze {

/// Raised for a bad configuration: "FILE: KEY: expected RANGE, got VALUE".
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ModelConfig {
  std::string urdf_path;  ///< resolved against the config file's folder
  std::string base_link = "head_base";
  std::string camera_link = "camera";
  /// Two-eye head: the second camera's link (its pan joint becomes the last
  /// joint, docs/CORE.md "Two eyes"); empty: one camera, the chain above.
  std::string second_camera_link;
  /// The variant of models.<name> applied over the sections (gaze_sim --model); empty: none.
  std::string variant;
};

/// DDS timing and QoS of the distributed system (docs/TOPICS.md).
struct DdsConfig {
  int domain_id = 0;                   ///< DDS domain; the environment variable GAZE_DDS_DOMAIN overrides it
  double deadline_margin = 1.5;        ///< deadline = margin x period [-]; 1.0 gives false alarms (docs/PLATFORM_NOTES.md)
  double liveliness_lease_s = 0.100;   ///< lease of the command and joint-state writers [s]
  double command_lifespan_s = 0.045;   ///< a command older than this is never delivered [s]
  double joint_state_period_s = 0.005; ///< servo_gateway publishes joint state this often [s]
  double truth_period_s = 0.010;       ///< simulated source publishes the true target this often [s]
  bool require_config_uri = true;      ///< refuse to start without CYCLONEDDS_URI (never the default multicast)
  double start_check_s = 0.3;          ///< start-up check: discovery is given this long to find a live writer of the service's role for this robot id [s]
  double start_check_secure_s = 2.0;   ///< the same on DDS Security (authentication and key exchange first) [s]
  bool allow_plain_network = false;    ///< accept a configuration without <Security> on a non-loopback interface (also GAZE_ALLOW_PLAIN_NETWORK=1)
  int cert_warn_days = 30;             ///< warn (log, health state) this many days before the identity certificate expires [days]
};

struct VisionGatewayConfig {
  std::string source = "sim";          ///< sim | udp | replay
  std::string udp_address = "127.0.0.1";
  int udp_port = 47100;
  std::string replay_file;             ///< for source replay (CSV: capture_time_s,seq,x,y,z)
  double max_range_m = 5.0;            ///< observations farther than this from B are implausible [m]
  double max_clock_skew_s = 0.5;       ///< capture time vs. now, either way [s]
  double wait_for_readers_s = 10.0;    ///< sim/replay wait this long for the controller before starting [s]
};

struct ControllerServiceConfig {
  int controller_id = 1;               ///< written in every command and status
  int ownership_strength = 100;        ///< ownership strength of the command writer (hot standby: lower; the servo gateway arbitrates)
  int sched_fifo_priority = 80;        ///< 0: do not try SCHED_FIFO
  bool lock_memory = true;             ///< mlockall
  double joint_state_max_age_s = 0.045;///< older joint state is not used (no motion) [s]
  /// Wanted wait of a command at the servo for its tick: the cycle is steered
  /// toward it from the servo's apply records (ServoPhaseAligner) [s]; 0 = off.
  double servo_phase_target_s = 0.0001;
  /// The joint state is carried to the cycle instant with its measured velocity, at most this far [s].
  double joint_state_carry_max_s = 0.010;
  /// An observation's capture instant is its arrival minus the vision
  /// computer's capture -> publish time (refused outside [0, this]) [s] ...
  double observation_max_capture_to_publish_s = 1.0;
  /// ... minus the network transit above its floor, counted at most this long [s].
  double observation_max_transit_s = 0.100;
  /// Observations are taken once a cycle, so their transit floor's tolerances
  /// are wider than the servo gateway's: later than this above the floor is
  /// off the floor (refused) [s];
  double observation_transit_excess_max_s = 0.100;
  /// a floor lower by less than this is a new floor, not a clock step [s];
  double observation_transit_step_min_s = 0.060;
  /// two off-floor samples within this of each other confirm a clock step [s].
  double observation_transit_agree_s = 0.040;
  /// An intrusion (a second servo gateway or vision source): the controller
  /// exits with status 4 this long after it, its zero commands and the word out [s].
  double intrusion_exit_after_s = 0.5;
};

struct ServoGatewayConfig {
  std::string backend = "sim";         ///< sim | udp
  /// The real servo loop (not the simulated head's section sim_head): its
  /// tick [s], the servos' velocity lag its safety layer brakes for [s], and
  /// its acceleration limit per joint [rad/s^2] (default: model.accel_max_radps2).
  double period_s = 0.001;
  double servo_lag_s = 0.010;
  VecJ accel_max_radps2;
  std::string board_address = "127.0.0.1";  ///< udp backend: the servo board
  int board_port = 47200;
  std::string local_address = "auto";  ///< udp backend: address the state socket binds (IPv4, or auto: the interface toward the board)
  int local_port = 47201;              ///< udp backend: where the board's joint state arrives
  double command_max_age_s = 0.045;    ///< no newer command for this long (monotonic, from receipt): stop [s]
  double handover_after_s = 0.036;     ///< owner silent this long: a standby's command is applied [s] (< command_max_age_s)
  double command_max_transit_excess_s = 0.045;  ///< arrived later than this above its writer's transit floor: stale [s]
  /// A command that would wait longer than apply_on_arrival_min_wait_s for the
  /// next servo tick is applied at its arrival, between two ticks (within the
  /// same limits); false: every command waits for the next tick.
  bool apply_on_arrival = true;
  double apply_on_arrival_min_wait_s = 0.00015;  ///< [s]; shorter waits are left to the tick
  /// A second controller (INTRUSION): exit with status 4 once the head is at rest and this long after [s].
  double intrusion_exit_after_s = 0.5;
  int sched_fifo_priority = 90;
  bool lock_memory = true;
};

struct MonitorConfig {
  std::string prometheus_address = "127.0.0.1:9464";  ///< empty: no exporter
  std::string web_address = "127.0.0.1:9470";  ///< the live web view (docs/RECORDING.md); empty or "off": none
  double web_history_s = 60.0;         ///< cycles the web view keeps and plots [s]
  int batch_cycles = 33;               ///< cycles per SQLite transaction (~1 s)
  double status_period_s = 1.0;        ///< live status line period [s]
  /// Retention (docs/RECORDING.md): disk use of the segments of one recording [MB, 1e6 bytes]; 0: no limit.
  double recording_max_mb = 1000.0;
  double recording_max_age_s = 0.0;    ///< oldest data kept [s]; 0: no limit
  double recording_low_free_mb = 64.0; ///< below this much free space under the recording: health and metric say so [MB]; 0: never
  int recording_joint_state_every_n = 1;  ///< record 1 in N gaze/joint_state samples (1: all, 200 Hz)
  /// MCAP beside the SQLite recording (docs/MONITORING.md, "MCAP recordings"): DIR/recording.mcap.
  bool mcap = true;
  int mcap_chunk_bytes = 1 << 20;      ///< a chunk is finished once its records reach this many bytes [bytes]
  double mcap_chunk_s = 1.0;           ///< ... or once its first message is this old: what a kill -9 loses at most [s]
};

struct ServicesConfig {
  DdsConfig dds;
  VisionGatewayConfig vision;
  ControllerServiceConfig controller;
  ServoGatewayConfig servo;
  MonitorConfig monitor;
};

/// The default robot / head identity (system.robot_id), also used by
/// participants created without one (tests, tools): the shipped file's value.
inline constexpr const char* kDefaultRobotId = "head0";
/// 1 to 31 of [A-Za-z0-9_-]: no DDS partition wildcard (* ? [ ]) can hide in it.
bool valid_robot_id(const std::string& id);

struct GazeConfig {
  std::string source;  ///< the file it came from
  /// This robot's head (system.robot_id; GAZE_ROBOT_ID overrides): the DDS
  /// partition of every reader and writer, so that two robots (or two test
  /// runs) on one domain never see each other (docs/DEPLOY.md).
  std::string robot_id = kDefaultRobotId;
  ModelConfig model;
  std::shared_ptr<const HeadModel> head;  ///< loaded from model.urdf_path
  GazeControllerParams controller;
  SimHeadParams sim_head;
  SimCameraParams camera;
  StereoParams stereo;              ///< the stereo front end and the cameras' calibration (section stereo)
  PaperTrajectoryParams paper_trajectory;
  SimParams sim;
  SimImuParams sim_imu;             ///< the simulated IMU of gaze_sim --base-motion (section sim_imu)
  double control_period_s = 0.030;  ///< T (timing.control_period_s) [s]
  ServicesConfig services;          ///< the distributed system's sections
};

/// Loads and validates the file, then loads the URDF it names. Throws ConfigError
/// (or ModelError for the URDF) with the file, key and expected range.
/// model_variant non-empty: the keys of models.<model_variant> (a map of
/// section -> key -> value) replace those of the sections first (the shipped
/// file has models.6dof, the sections as written, and models.7dof, the
/// two-eye head); an unknown variant fails with the ones the file has.
GazeConfig load_config(const std::string& path, const std::string& model_variant = "");
/// Same from YAML text; `source` names it in messages, `base_dir` resolves the URDF path.
GazeConfig load_config_string(const std::string& yaml, const std::string& source, const std::string& base_dir,
                              const std::string& model_variant = "");

}  // namespace gaze
