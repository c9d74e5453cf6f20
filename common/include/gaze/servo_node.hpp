#pragma once
/// The servo gateway as a node without middleware: gaze::servo::ServoCore
/// (validation, freshness, arbitration, the stop) plus what the service's
/// loop decides around it, so that the service's main is only the wiring of
/// DDS, the backend and the clocks (as MoveIt Servo's ServoNode owns its
/// Servo core). Unit tested tick by tick in tests/servo_node_test.cpp.
///
/// What it owns:
///  - The intrusion trackers: one gaze::SoleSource per ownership strength and
///    one per controller id (a primary and its hot standbys differ in both).
///    Two live command writers with the same strength (once it is known) or
///    the same controller id: INTRUSION, latched; every command is refused
///    from then on (the stream goes stale and the core stops the head), and
///    once at rest and 0.5 s after the intrusion the node asks to exit
///    (status 4). No alive command writer at a regular tick: both trackers
///    forget their writers (a controller started then is a restart).
///  - The apply-on-arrival decision (servo_gateway.apply_on_arrival): a
///    command arriving between two ticks is applied at once when the next
///    regular tick is more than apply_on_arrival_min_wait_s away, at most
///    once between two regular ticks; it is taken (aged) as of the next
///    regular tick, so that applying it early does not make it look older
///    than a command another writer has taken at that tick; the ramp
///    fraction of each tick is the part of a period since the core's
///    previous tick.
///  - The apply records (ApplyRecord, the IDL's ServoApply as plain data),
///    the joint-state decimation (one in js_every regular ticks), the health
///    text and the shutdown ramp.
/// Per regular tick the adapter: watch_clock, begin_tick, offer every
/// received command, tick. Between ticks (applies_on_wake true): watch_clock,
/// begin_between, offer, tick_between. It logs from the returned flags.
/// Pure, no allocation after construction.
#include "gaze/config.hpp"
#include "gaze/servo_core.hpp"
#include "gaze/sole_source.hpp"

#include <cstddef>
#include <cstdint>

namespace gaze::servo {

struct ServoNodeParams {
  ServoCoreParams core;                          ///< core.period_s: the servo tick
  double liveliness_lease_s = 0.100;             ///< a command writer silent this long is gone (intrusion trackers) [s]
  bool apply_on_arrival = true;                  ///< servo_gateway.apply_on_arrival
  double apply_on_arrival_min_wait_s = 0.00015;  ///< shorter waits for the tick are left to the tick [s]
  double joint_state_period_s = 0.005;           ///< joint state every this long (a whole number of ticks, >= 1) [s]
  double intrusion_exit_after_s = 0.5;           ///< an intrusion: exit once at rest and this long after [s]
};

/// The node's parameters from the configuration (section servo_gateway, and
/// the DDS liveliness lease and joint-state period).
ServoNodeParams servo_node_params(const GazeConfig& cfg);

/// One apply record (the IDL's ServoApply). Times: this computer's realtime
/// [ns], the command stamp the sender's.
struct ApplyRecord {
  uint64_t command_seq = 0;
  uint32_t controller_id = 0;
  int64_t command_stamp_ns = 0;
  int64_t receive_time_ns = 0;  ///< its arrival (the listener's stamp), or its take
  /// Refusals: the take. Applied commands: the tick's realtime; the adapter
  /// stamps the record with the realtime at its write instead (the latency chain's end).
  int64_t apply_time_ns = 0;
  Verdict result = Verdict::kOk;
  int64_t tick_wait_ns = 0;     ///< applied: the wait from its receipt to the next regular tick, >= 1; refusals: 0
};

/// What became of one received command (offer).
struct CommandOutcome {
  bool taken = false;              ///< accepted by the core (applied at a tick if its writer owns the head)
  bool intrusion_began = false;    ///< this sample revealed a second controller (intrusion_tracker() says which)
  bool refused_intrusion = false;  ///< refused: an intrusion is latched (count it as rejected; no record)
  OfferResult offer;               ///< the core's verdict, when offered
  bool record = false;             ///< a standby or a refusal: publish `apply`
  ApplyRecord apply;
};

/// The backend's state at this tick, as the adapter read it.
struct NodeTickInput {
  int64_t mono_ns = 0;       ///< now, this process's monotonic clock
  int64_t rt_ns = 0;         ///< now, this computer's realtime
  int64_t step_mono_ns = 0;  ///< the tick's instant for the ramp: the scheduled time of a regular tick; now between ticks
  bool have_state = false;   ///< the backend has a fresh state (or reports a fault with one)
  bool backend_fault = false;
  const VecJ* q_rad = nullptr;
  const VecJ* qd_radps = nullptr;
  int32_t alive_writers = 0;  ///< command writers alive now (DDS liveliness)
  uint64_t missed_ticks = 0;  ///< regular ticks not run since the last one (a stall)
};

struct NodeOutput {
  const TickOutput* tick = nullptr;  ///< the core's output (velocity, mode, ownership and stop events)
  bool record = false;               ///< the command first used at this tick: publish `apply`
  ApplyRecord apply;
  bool publish_state = false;        ///< a joint-state tick (decimation) with a state to publish
  Mode state_mode = Mode::kIdle;     ///< for the joint state
  uint64_t state_command_seq = 0;    ///< the command in use (0: none, or not active)
  uint32_t state_controller_id = 0;
  bool health_due = false;           ///< publish the health now (every second, at once after an intrusion)
  bool exit_requested = false;       ///< stopped for an intrusion, at rest, 0.5 s on: leave (exit_status 4)
  double period_fraction = 1.0;      ///< between ticks: the part of the period gone since its regular tick (write_between)
};

/// One tick of the shutdown ramp.
struct ShutdownStep {
  const VecJ* velocity_radps = nullptr;
  bool publish_state = false;  ///< decimated as the regular ticks; mode STOPPING, no command
};

/// The backend's side of the health text.
struct BackendHealth {
  bool fault = false;              ///< the board reports a fault
  const char* fault_text = "";     ///< its flags in words
  uint32_t fault_code = 0;
  unsigned long long rejected = 0; ///< state datagrams refused
  int64_t silent_ns = 0;           ///< no valid state for this long (0: fresh)
  const char* peer = "";
};

class ServoNode {
 public:
  /// Intrusion: exit this long after it was found (once at rest) [ns].
  /// The shutdown ramp gives up after this long [ns].
  static constexpr int64_t kShutdownRampMaxNs = 2000000000;

  ServoNode(const HeadModel& model, const VecJ& accel_max_radps2, const ServoNodeParams& p);

  /// This computer's clocks, once per tick (mono, realtime, mono): the step [ns] or 0.
  int64_t watch_clock(int64_t mono_before_ns, int64_t rt_ns, int64_t mono_after_ns) {
    return core_.watch_clock(mono_before_ns, rt_ns, mono_after_ns);
  }
  /// A wake-up by a command's arrival: apply between ticks now? (Enabled,
  /// no tick between since the last regular one, the next one more than
  /// the minimum wait away.)
  bool applies_on_wake(int64_t next_tick_mono_ns, int64_t now_mono_ns) const;
  bool apply_on_arrival() const { return p_.apply_on_arrival; }
  /// A regular tick begins: newest_arrival_rt_ns is the newest command's
  /// arrival (the listener's stamp); alive_writers == 0 forgets the writers.
  void begin_tick(int64_t now_mono_ns, int64_t now_rt_ns, int64_t newest_arrival_rt_ns, int32_t alive_writers);
  /// A tick between two regular ones begins: commands are taken as of the next regular tick.
  void begin_between(int64_t next_tick_mono_ns, int64_t now_rt_ns, int64_t newest_arrival_rt_ns);
  /// One received command (strength_known: its writer's discovery is complete).
  CommandOutcome offer(const CommandSample& c, bool strength_known);
  /// The instant commands are taken at (monotonic): now, or the next regular tick.
  int64_t offer_mono_ns() const { return offer_mono_ns_; }
  const NodeOutput& tick(const NodeTickInput& in);
  /// The tick between two: nullptr when nothing is to be applied (no command
  /// taken since begin_between, or no regular tick yet).
  const NodeOutput* tick_between(const NodeTickInput& in);
  /// The health text for this tick ("TRACKING acc ..", "INTRUSION ..", "FAULT ..", "NO_BOARD_REPLY ..").
  const char* health_text(const BackendHealth& b);
  ShutdownStep shutdown_tick(bool have_state, const VecJ& q_rad);
  const char* final_health_text() const { return intrusion_ ? "stopped: INTRUSION" : "stopped"; }
  int exit_status() const { return intrusion_ ? 4 : 0; }

  const SoleSource* intrusion_tracker() const { return intrusion_; }
  const char* intrusion_role() const { return intrusion_role_; }
  const ServoCore& core() const { return core_; }
  bool at_rest() const { return core_.at_rest(); }
  uint64_t between_ticks() const { return between_ticks_; }
  long js_every() const { return js_every_; }
  int64_t period_ns() const { return period_ns_; }

 private:
  int64_t arrival_since_last_tick(int64_t now_rt_ns, int64_t newest_arrival_rt_ns);
  TickInput core_input(const NodeTickInput& in) const;
  /// The apply record of the command the core first used: its tick wait is
  /// wait_base_ns (the time left to the next regular tick) + now_rt - its receipt.
  void fill_record(const TickOutput& o, int64_t now_rt_ns, int64_t wait_base_ns);

  ServoNodeParams p_;
  ServoCore core_;
  SoleSource by_strength_, by_id_;
  const SoleSource* intrusion_ = nullptr;
  const char* intrusion_role_ = "";
  int64_t intrusion_mono_ns_ = 0;
  int64_t period_ns_, min_wait_ns_, intrusion_exit_after_ns_;
  long js_every_;
  long tick_count_ = 0;
  int64_t offer_mono_ns_ = 0, offer_rt_ns_ = 0;
  int64_t arrival_rt_ns_ = 0;    ///< this tick's arrival (the newest one's, or now)
  int64_t prev_tick_rt_ns_ = 0;
  int64_t last_step_mono_ns_ = 0;  ///< the core's last tick, regular or between (0: none yet)
  int64_t between_before_tick_ns_ = 0;  ///< the regular tick the last tick between preceded
  int taken_ = 0;                  ///< commands taken since begin_*
  uint64_t between_ticks_ = 0;
  int64_t next_health_ns_ = 0;
  NodeOutput out_;
  char health_[64] = {};
};

}  // namespace gaze::servo
