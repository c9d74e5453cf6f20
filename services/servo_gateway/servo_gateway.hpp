#pragma once
// servo_gateway: the 1 kHz servo loop behind DDS.
//
// Every servo period (1 ms, servo_gateway.period_s) on absolute-time sleeps
// (SCHED_FIFO + mlockall when allowed), and (servo_gateway.apply_on_arrival)
// at a command's arrival when the next tick is more than
// apply_on_arrival_min_wait_s away: takes the newest joint velocity
// command, checks it, passes it through its own safety layer
// (gaze::ServoLimiter: velocity clamp, stopping distance to every position
// limit with the servos' lag servo_gateway.servo_lag_s, acceleration ramp
// within servo_gateway.accel_max_radps2) whatever it is sent, drives the
// backend (the simulated head by default, integrated on the same period, or
// UDP servo boards) and publishes joint state.
//
// Topics (QoS: gaze::dds::system_qos, docs/TOPICS.md):
//   reads  gaze/joint_command  JointCommand  30 ms  best effort, keep last 8, deadline 1.5 x T, liveliness
//                                                   100 ms, lifespan 45 ms, shared ownership (arbitrated here
//                                                   on the writers' discovered strength)
//   writes gaze/joint_state    JointState    5 ms   best effort, deadline 1.5 x T, liveliness 100 ms
//   writes gaze/servo_apply    ServoApply    30 ms  reliable (one per command: the latency chain)
//   writes gaze/health         ServiceHealth 1 s    reliable, transient local
// (A moving base under the simulated head, gaze/base_motion, is the
// simulator's: gaze_sim_base, started by deploy/launch.sh --base-motion.)
// The policy (validation, freshness, arbitration between controllers, the
// stop, the intrusion latch, the apply-on-arrival decision, the records,
// the health text) is gaze::servo::ServoNode around gaze::servo::ServoCore
// (common/include/gaze/servo_node.hpp, servo_core.hpp; unit tested in
// tests/servo_node_test.cpp, tests/servo_core_test.cpp); this service is
// the adapter: DDS in and out (servo_gateway.cpp), the backend, the clocks,
// the log.
// Failure reactions (docs/FAULTS.md):
//   command stale: none newer than servo_gateway.command_max_age_s (this
//     process's monotonic clock, from receipt), or no alive command writer
//     (liveliness lease), or it arrived late     -> controlled stop: every joint
//                                                 ramps to zero within its
//                                                 acceleration limit
//   bad command (wrong joint count, not finite, seq not increasing for its
//     DDS writer)                               -> refused, counted, recorded
//   a weaker controller's command while a stronger one commands
//                                               -> STANDBY (recorded, not applied)
//   the owner silent for servo_gateway.handover_after_s, a standby commanding
//                                               -> the standby's newest command at once
//   absurd command (too fast, toward a limit)   -> clamped by the safety layer, counted
//   a clock step (this computer's or a sender's) -> detected, logged, counted in
//                                                 the health; ages never use realtime
//   backend without state (udp)                 -> controlled stop; no joint state published;
//                                                 "no reply from board at ADDR:PORT for N ms" (log,
//                                                 1/s) and NO_BOARD_REPLY in the health
//   a state datagram refused (wrong sender, version, joint count, order)
//                                               -> dropped, counted by reason (health: the board's
//                                                 entry), logged once per second per reason
//   the board reports a fault or its e-stop    -> mode FAULT: zero velocity at once, no owner,
//                                                 logged at error, FAULT in the health; only a
//                                                 command received after the board clears it moves the head
//   a second controller that is not a configured hot standby: two live command writers
//     (within the liveliness lease) with the same ownership strength or the same controller id
//     (a standby has a lower strength and its own id; gaze::SoleSource)
//                                               -> INTRUSION: every command refused from then on,
//                                                 controlled stop, an error line, INTRUSION in
//                                                 the health; exits with status 4 once at rest
//   this loop stalled (late wake-up)            -> skipped ticks counted; the limiter resumes
//                                                 from the measured velocity
#include "backend.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/sd_notify.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/servo_node.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

namespace gaze::servo {

/// The ownership strength of each command writer, looked up once per new
/// writer (the lookup allocates inside Cyclone; a writer appears rarely). A
/// writer whose sample arrives before its discovery is complete is not yet
/// known: it counts as strength 0 and is looked up again with its next
/// command, never cached as 0 (a primary cached as 0 would lose to its
/// standby for good).
class StrengthCache {
 public:
  explicit StrengthCache(const dds::Endpoint& reader) : reader_(reader) {}
  /// known: false while the writer's discovery is not complete (0 returned).
  int32_t get(dds_instance_handle_t w, bool* known);

 private:
  const dds::Endpoint& reader_;
  std::array<dds_instance_handle_t, 16> handle_{};
  std::array<int32_t, 16> strength_{};
  size_t next_ = 0;
};

/// The service: DDS, the backend and the clocks around a ServoNode.
class Gateway {
 public:
  Gateway(const GazeConfig& cfg, Backend& backend, ServoNode& node, dds::Participant& participant);
  /// The loop until SIGINT/SIGTERM, duration_s (0: none) or an intrusion's
  /// exit; then the shutdown ramp and the final log. Returns the exit status.
  int run(double duration_s);

 private:
  /// false: leave the loop (the duration is over, or an intrusion's exit).
  bool regular_tick(int64_t tick_mono, int64_t end_mono);
  void between_tick();
  int take_commands();
  void after_tick(const NodeOutput& o);
  void publish_state(Mode mode, uint64_t cmd_seq, uint32_t cmd_ctl);
  void publish_health(BackendStatus bs);
  void update_board_health(BackendStatus bs);
  void shutdown_and_report();
  NodeTickInput input(int64_t now, int64_t now_rt, int64_t step_mono, uint64_t missed) const;
  void read_clocks(int64_t& now, int64_t& now_rt);
  void watch_clock(int64_t mono_before, int64_t now_rt, int64_t now);

  const GazeConfig& cfg_;
  const ServoGatewayConfig& svc_;
  Backend& backend_;
  ServoNode& node_;
  dds::Participant& participant_;
  const dds::SystemQos qos_;
  dds::Reader<gaze_msgs_JointCommand> cmd_reader_;
  dds::Writer<gaze_msgs_JointState> js_writer_;
  dds::Writer<gaze_msgs_ServoApply> apply_writer_;
  dds::Writer<gaze_msgs_ServiceHealth> health_writer_;
  dds::ShutdownSignal shutdown_;
  StrengthCache strengths_;
  service::SystemdNotifier sd_;
  std::optional<service::PeriodicTimer> timer_;  ///< started by run(), after the backend's activation
  service::LogLimiter refuse_log_, standby_log_;  // a rogue publisher can send every millisecond: one line per second
  gaze_msgs_JointCommand cmds_[8];
  dds_sample_info_t infos_[8];
  gaze_msgs_ServoApply apply_{};
  gaze_msgs_JointState js_{};
  gaze_msgs_ServiceHealth health_{};
  VecJ q_, qd_;
  int64_t state_stamp_ = 0;
  uint64_t js_seq_ = 0, skipped_seen_ = 0;
  BackendStatus last_backend_ = BackendStatus::kOk;
  // The board link in the health as one more "topic": its states, refusals
  // (every reason), silences, and 1 alive writer while it answers without a fault.
  dds::EntityCounters board_health_;
  std::vector<const dds::EntityCounters*> endpoints_;
};

}  // namespace gaze::servo
