#pragma once
/// The estimation-and-control service's policy, without middleware (the
/// service, services/gaze_controller/, is a thin adapter: DDS in and out,
/// the periodic timer, the log). Everything the service decides is here and
/// unit tested cycle by cycle with synthetic clocks
/// (tests/controller_node_test.cpp):
///  - observations: a second live vision source is an intrusion; the capture
///    instant is rebuilt on this process's monotonic clock (arrival minus the
///    vision computer's capture -> publish time minus the network transit as
///    it was before any clock step: TransitTracker per writer); bad frames,
///    stamps and transits are refused and counted; the rest goes to the
///    GazeController's filters;
///  - joint states: a second live servo gateway is an intrusion; every sample
///    through the JointStateGate (joint count, finite values, sequence,
///    lateness), the newest carried to the cycle instant;
///  - base motion, goals: offered to the GazeController at their arrival;
///  - the loop delay (LoopDelayMeter) and the cycle's phase to the servo tick
///    (ServoPhaseAligner, from the servo's apply records);
///  - an intrusion latches: zero command (status NO_JOINT_STATE, text
///    INTRUSION), a SUSPENDED event, INTRUSION in the health, and an exit
///    request (status 4) intrusion_exit_after_s later;
///  - the cycle's command, status, events and health text.
/// Per cycle the adapter calls begin_cycle, offers every sample taken from
/// DDS, calls step, stamp_command, offers the servo's apply records,
/// phase_shift_ns, finish_cycle, then publishes what they return.
/// Times: *_mono_ns this process's CLOCK_MONOTONIC, *_rt_ns its realtime
/// clock (CLOCK_REALTIME), both [ns]; the core's clock is seconds since the
/// monotonic epoch given at construction. No allocation after construction.
#include "gaze/clock_watch.hpp"
#include "gaze/config.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/joint_state_gate.hpp"
#include "gaze/log_sink.hpp"
#include "gaze/loop_delay.hpp"
#include "gaze/servo_phase.hpp"
#include "gaze/sole_source.hpp"

#include <array>
#include <cstdint>
#include <string>

namespace gaze {

constexpr int kMaxWireJoints = 8;  ///< MAX_JOINTS of the IDL

/// One gaze/target_observation sample as the adapter took it.
struct ObservationSample {
  uint64_t writer = 0;             ///< the DDS writer (publication handle)
  uint64_t seq = 0;
  uint32_t target_id = 0;
  uint32_t frame_id = 0;           ///< 0: head base frame B (the only one accepted)
  int64_t capture_time_ns = 0;     ///< the vision computer's realtime stamps [ns]
  int64_t publish_time_ns = 0;
  std::array<double, 3> position_m{};  ///< [m, B]
  std::array<double, 6> covariance_m2{};  ///< of position_m: xx, xy, xz, yy, yz, zz [m^2]; all 0: not given
  int64_t rx_rt_ns = 0;            ///< taken from DDS at (this computer) [ns]
  int64_t rx_mono_ns = 0;
};

/// One gaze/joint_state sample.
struct JointStateSample {
  uint64_t writer = 0;
  uint64_t seq = 0;
  uint32_t n_joints = 0;
  const double* position_rad = nullptr;  ///< kMaxWireJoints values
  const double* velocity_radps = nullptr;
  int64_t stamp_rt_ns = 0;          ///< the servo computer's realtime stamp
  int64_t sender_clock_steps_ns = 0;
};

/// One gaze/base_motion sample (the head base in a world frame W).
struct BaseMotionSample {
  uint64_t seq = 0;
  int64_t stamp_rt_ns = 0;          ///< its sampling instant on the sender's realtime clock
  std::array<double, 9> orientation_wb{};  ///< R_WB, row-major
  std::array<double, 3> position_m{}, angular_velocity_w_radps{}, linear_velocity_w_mps{};
  int64_t rx_rt_ns = 0, rx_mono_ns = 0;
};

/// One gaze/servo_apply record (the servo's word on a command).
struct ServoApplySample {
  uint32_t controller_id = 0;
  uint32_t result = 0;       ///< servo::Verdict value; 0 OK, 1 CLAMPED: applied
  int64_t receive_time_ns = 0, apply_time_ns = 0, tick_wait_ns = 0;
};

/// The joint velocity command of a cycle (gaze/joint_command).
struct CommandReport {
  int64_t stamp_rt_ns = 0;
  uint64_t seq = 0;
  uint32_t controller_id = 0;
  uint32_t n_joints = 0;
  std::array<double, kMaxWireJoints> velocity_radps{};
  uint64_t observation_seq = 0;
  int64_t observation_capture_time_ns = 0;
  uint32_t status = 0;
  int64_t clock_steps_ns = 0;
};

/// The cycle's status (gaze/controller_status; the fields of the IDL's
/// ControllerStatus, docs/TOPICS.md).
struct StatusReport {
  int64_t cycle_time_ns = 0, wake_time_ns = 0, command_publish_time_ns = 0;
  uint64_t cycle = 0;
  uint32_t controller_id = 0;
  uint32_t status = 0;
  const char* status_text = "";
  double compute_time_us = 0.0;
  bool observation_is_new = false;
  uint64_t observation_seq = 0;
  int64_t observation_capture_time_ns = 0, observation_publish_time_ns = 0, observation_receive_time_ns = 0;
  double observation_age_s = 0.0;
  std::array<double, 3> estimate_m{}, prediction_m{};
  std::array<double, 2> theta_rad{}, theta_f_rad{}, dtheta_rad{}, kp_per_s{}, kff{};
  double k0 = 0.0, h0 = 0.0;
  uint32_t n_joints = 0;
  std::array<double, kMaxWireJoints> w{}, q_rad{}, qd_cmd_radps{};
  int64_t joint_state_stamp_ns = 0;
  uint64_t observations_accepted = 0, observations_rejected = 0, joint_states_rejected = 0;
  uint32_t goal_client_id = 0;
  uint64_t goal_seq = 0;
  uint32_t goal_mode = 0, goal_state = 0;
  uint32_t tracked_target_id = 0;
  bool saccade_active = false;
  std::array<double, 3> fixation_point_m{};
  double goal_error_rad = 0.0;
  uint64_t goals_accepted = 0, goals_rejected = 0;
  uint32_t egomotion_state = 0;
  double base_motion_age_s = -1.0;
  uint64_t base_motion_accepted = 0, base_motion_rejected = 0;
};

/// What the adapter publishes after a cycle.
struct CycleReport {
  CommandReport command;
  StatusReport status;
  bool health_due = false;       ///< publish health_text now (once a second, and at once on an intrusion)
  char health_text[64] = {};
  bool exit_requested = false;   ///< leave the loop (an intrusion, once its word is out)
  int exit_code = 0;
};

/// The service's parameters: the configuration's sections it uses.
struct ControllerNodeParams {
  uint32_t controller_id = 1;
  std::string robot_id = kDefaultRobotId;  ///< for the log lines
  double control_period_s = 0.030;
  ControllerServiceConfig service;
  double liveliness_lease_s = 0.100;   ///< dds.liveliness_lease_s: a second servo gateway alive within it intrudes
  double camera_period_s = 0.050;      ///< a second vision source alive within two periods intrudes
  double servo_period_s = 0.001;       ///< the servo loop's tick (servo_gateway.period_s) [s]
  double deadline_margin = 1.5;        ///< for the summary's lateness bound
};
ControllerNodeParams controller_node_params(const GazeConfig& cfg, uint32_t controller_id);

class ControllerNode {
 public:
  /// epoch_mono_ns: the core's time 0. log: may be null (no lines).
  ControllerNode(const HeadModel& model, const GazeControllerParams& controller, const ControllerNodeParams& params,
                 int64_t epoch_mono_ns, LogSink* log);

  /// The cycle's instants: the scheduled tick and the wake-up, read as
  /// monotonic, realtime, monotonic (a realtime step between is detected).
  void begin_cycle(int64_t tick_mono_ns, int64_t wake_mono_ns, int64_t wake_rt_ns, int64_t wake_mono2_ns);
  /// false: refused (counted; an intrusion, a bad frame, stamp or transit,
  /// or the filter's verdict).
  bool offer_observation(const ObservationSample& s);
  /// Joint states taken this cycle all arrived by arrival_*: the newest one's
  /// arrival (stamped by the DDS listener). false: refused, counted.
  bool offer_joint_state(const JointStateSample& s, int64_t arrival_mono_ns, int64_t arrival_rt_ns);
  bool offer_base_motion(const BaseMotionSample& s);
  bool offer_goal(const GazeGoal& g);
  /// The number of alive joint-state writers (DDS liveliness) now.
  void set_joint_state_writers_alive(int32_t n) { js_alive_ = n; }
  /// Runs the GazeController; the command (unstamped) and the cycle number are set.
  const CycleReport& step();
  /// Stamps the command: monotonic, realtime, monotonic readings around its stamp.
  const CommandReport& stamp_command(int64_t mono0_ns, int64_t rt_ns, int64_t mono1_ns);
  void offer_servo_apply(const ServoApplySample& a);
  /// How much later the next cycle should run [ns] (0: as scheduled).
  int64_t phase_shift_ns();
  /// compute_end_rt_ns: the realtime when step() returned. Fills the status,
  /// the health (when due) and the exit request; logs state changes.
  const CycleReport& finish_cycle(int64_t compute_end_rt_ns, uint64_t skipped_ticks);
  /// Events to publish, in order, with their realtime stamps: an
  /// intrusion's at once (after the intake), the controller's after
  /// finish_cycle() (pop_event gives a pending intrusion's first).
  bool pop_intrusion_event(GazeEvent& e, int64_t& stamp_rt_ns);
  bool pop_event(GazeEvent& e, int64_t& stamp_rt_ns);
  /// The last word: a zero command (TARGET_LOST), stamped at rt_ns.
  const CommandReport& final_command(int64_t rt_ns);
  /// The stop's log lines (counters of the run).
  void log_summary(uint64_t skipped_ticks) const;

  bool intrusion() const { return intrusion_what_ != nullptr; }
  const char* intrusion_what() const { return intrusion_what_; }
  uint64_t intrusion_refused() const { return js_source_.refused() + obs_source_.refused(); }
  uint64_t cycles() const { return cycle_; }
  /// Vision writers whose clock was found off this computer's (> observation_max_transit_s).
  uint64_t observation_clock_offsets() const { return obs_clock_offsets_; }
  uint64_t clock_steps() const { return clock_watch_.steps() + obs_clock_steps_ + js_gate_.writer_clock_steps(); }
  double to_s(int64_t mono_ns) const { return static_cast<double>(mono_ns - epoch_mono_ns_) * 1e-9; }
  GazeController& controller() { return controller_; }
  const GazeController& controller() const { return controller_; }
  const ControllerNodeParams& params() const { return p_; }
  const ServoPhaseAligner& servo_phase() const { return servo_phase_; }
  const JointStateGate& joint_state_gate() const { return js_gate_; }
  double loop_delay_s() const { return loop_delay_.delay_s(); }
  uint64_t observations_accepted() const { return obs_accepted_; }
  uint64_t observations_rejected() const { return obs_rejected_; }
  uint64_t joint_states_rejected() const { return js_rejected_; }

 private:
  void intruded(const char* what, const char* topic, const SoleSource& src, int64_t mono_ns, int64_t rt_ns);
  void reject_observation(const ObservationSample& s, const char* why);
  void fill_status(int64_t compute_end_rt_ns);
  void log_changes();
  void fill_health(uint64_t skipped_ticks);

  ControllerNodeParams p_;
  int n_;
  int64_t epoch_mono_ns_;
  LogSink* log_;
  GazeController controller_;
  ClockStepDetector clock_watch_;
  TransitParams obs_transit_params_;
  TransitTracker obs_transit_;
  uint64_t obs_transit_writer_ = 0, obs_clock_steps_ = 0;
  uint64_t obs_clock_offsets_ = 0;  ///< writers whose clock was found off ours (said once each)
  bool obs_offset_warned_ = false;
  int64_t max_transit_ns_, max_on_camera_ns_, intrusion_exit_after_ns_;
  JointStateGate js_gate_;
  int32_t js_alive_ = 0;
  LoopDelayMeter loop_delay_;
  ServoPhaseAligner servo_phase_;
  bool phase_logged_ = false;
  SoleSource js_source_, obs_source_;
  const char* intrusion_what_ = nullptr;
  int64_t intrusion_mono_ns_ = 0;
  bool intrusion_event_pending_ = false;
  GazeEvent intrusion_event_;
  int64_t intrusion_event_rt_ns_ = 0;
  uint64_t jump_resets_seen_ = 0;
  CycleInput in_;
  CycleReport report_;
  const CycleOutput* out_ = nullptr;
  // The cycle's instants.
  int64_t tick_mono_ns_ = 0, wake_mono_ns_ = 0, wake_rt_ns_ = 0, cycle_rt_ns_ = 0;
  double t_s_ = 0.0;
  bool new_obs_ = false;
  uint64_t cycle_ = 0, obs_accepted_ = 0, obs_rejected_ = 0, js_rejected_ = 0;
  // The newest fused observation's latency chain.
  uint64_t last_obs_seq_ = 0;
  int64_t last_obs_capture_ = 0, last_obs_publish_ = 0, last_obs_receive_ = 0;
  GazeStatus last_status_ = GazeStatus::kWaitingForTarget;
  EgomotionState last_ego_ = EgomotionState::kOff;
  int64_t next_health_ns_ = 0;
  LogLimiter obs_log_, js_log_, intrusion_log_, goal_log_, goal_accept_log_, event_log_, bm_log_;
};

}  // namespace gaze
