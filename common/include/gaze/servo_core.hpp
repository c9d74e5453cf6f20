#pragma once
/// The servo gateway's policy, without middleware (the service is a thin
/// adapter around it, as MoveIt Servo splits its core from its node): which
/// joint velocity command the 1 kHz servo loop applies, or why it stops.
/// gaze::servo::ServoNode (servo_node.hpp) owns one and adds what the
/// service's loop decides around it (intrusions, when to apply between
/// ticks, records, decimation, health).
///
/// Per servo tick the caller (1) reads the clocks once (watch_clock),
/// (2) offers every received command (offer), (3) calls tick with the
/// backend's state and the number of alive command writers, and sends the
/// returned velocity to the backend. A command may also be applied on its
/// arrival, between two regular ticks: the caller then runs (2) and (3) at
/// that instant with TickInput::ramp_fraction, the part of a period since the
/// previous tick (and the rest at the next regular tick), so that the
/// acceleration limit holds over every period whatever the ticks.
///
/// Rules (docs/FAULTS.md, docs/TOPICS.md):
///  - A command is refused as invalid (wrong joint count, not finite, a
///    sequence number not increasing for its DDS writer) or as stale (it
///    arrived later than transit_excess_max_s above its writer's transit
///    floor: it sat in a queue, the network got slower, or this loop was
///    stalled). The transit is step-free: each end takes its own clock's
///    steps out (ClockStepDetector; the sender sends the sum of its steps
///    with each command), so a clock step of either computer refuses
///    nothing and holds nothing, and is reported.
///  - Ages are measured on this process's CLOCK_MONOTONIC from receipt (the
///    instant offer() is given: the tick that takes the command; for one
///    applied on arrival, ServoNode gives the next regular tick, so that
///    every writer's commands are aged alike).
///  - Arbitration between controllers (a primary and hot standbys): the
///    strongest writer (DDS ownership strength of the writer, as discovered)
///    owns the head; a weaker writer's commands are recorded as STANDBY and
///    not applied. When the owner has been silent for handover_after_s, the
///    freshest command of the strongest other writer is applied at once: the
///    hand-over happens before the stale timeout, so the head does not slow.
///  - No valid command for command_max_age_s, no alive writer or no state
///    from the backend: a controlled stop, every joint ramping to zero within
///    its acceleration limit (ServoLimiter). Never a held velocity, never a jump.
///  - A backend fault (the board reports a fault or its emergency stop): the
///    hardware has stopped the joints itself; mode FAULT, zero commanded at
///    once, no owner, and only a command received after the hardware cleared
///    the fault starts the head again.
///  - After a stall of this loop of kResumeAfterTicks or more, the limiter
///    resumes from the measured velocity, not from what it last sent.
/// Pure, no allocation after construction.
#include "gaze/clock_watch.hpp"
#include "gaze/head_model.hpp"
#include "gaze/seq_book.hpp"
#include "gaze/servo_limiter.hpp"

#include <array>
#include <cstdint>

namespace gaze::servo {

constexpr int kMaxWriters = 8;
/// A stall of the servo loop of at least this many ticks makes the limiter
/// resume from the measured velocity.
constexpr uint64_t kResumeAfterTicks = 10;
constexpr int kMaxJoints = 8;

/// What the servo loop is doing (the values of the IDL's ServoMode).
enum class Mode : uint8_t { kIdle = 0, kTracking = 1, kStopping = 2, kFault = 3 };
/// What became of one command (the values of the IDL's ApplyResult).
enum class Verdict : uint8_t { kOk = 0, kClamped = 1, kRefusedStale = 2, kRefusedInvalid = 3, kStandby = 4 };
/// Why the loop is stopping the head (kNone: it follows a command).
enum class StopCause : uint8_t { kNone, kNoCommand, kCommandTimeout, kNoAliveWriter, kNoState, kBackendFault };

const char* to_string(Mode m);
const char* to_string(Verdict v);    ///< "OK", "CLAMPED", "REFUSED_STALE", "REFUSED_INVALID", "STANDBY"
const char* to_string(StopCause c);
/// Names of raw wire values (unknown values: "UNKNOWN"), for records and logs.
const char* mode_name(uint32_t mode);
const char* verdict_name(uint32_t verdict);

struct ServoCoreParams {
  double period_s = 0.001;              ///< servo tick [s]
  double command_max_age_s = 0.045;     ///< no newer command for this long: stop [s]
  double handover_after_s = 0.036;      ///< owner silent this long: the next-strongest writer takes over [s]
  double transit_excess_max_s = 0.045;  ///< arrived this much later than its writer's floor: stale [s]
  double clock_step_threshold_s = 0.001;///< a jump of realtime vs monotonic above this is a clock step [s]
  double servo_lag_s = 0.0;             ///< the servos' velocity lag: extra room kept before each limit [s]
};

/// One received command, as the adapter took it from DDS.
struct CommandSample {
  uint64_t writer = 0;        ///< the DDS writer (publication handle): the sender's identity
  int32_t strength = 0;       ///< its ownership strength (discovered QoS)
  uint64_t seq = 0;
  uint32_t controller_id = 0; ///< as the payload says (for records and logs only)
  uint32_t n_joints = 0;
  const double* velocity_radps = nullptr;  ///< n_joints values
  int64_t stamp_rt_ns = 0;    ///< the sender's realtime stamp (latency chain, transit floor)
  int64_t sender_clock_steps_ns = 0;  ///< the sum of the sender's own clock steps (its ClockStepDetector)
};

struct OfferResult {
  Verdict verdict = Verdict::kOk;  ///< kOk: taken (applied at the tick if its writer owns the head), or a refusal
  const char* why = "";            ///< for refusals: the reason in words
  int64_t excess_ns = 0;           ///< how late above its writer's transit floor
  bool writer_clock_step = false;  ///< a clock step of the sender (or of this computer) was recognised on this sample
  int64_t step_ns = 0;
};

struct TickInput {
  int64_t mono_ns = 0;
  int64_t rt_ns = 0;                ///< this computer's realtime now (for the records only)
  bool have_state = false;          ///< the backend returned a fresh state
  const VecJ* q_rad = nullptr;      ///< measured, when have_state
  const VecJ* qd_radps = nullptr;
  int32_t alive_writers = 0;        ///< DDS liveliness: command writers alive now
  bool backend_fault = false;
  uint64_t missed_ticks = 0;        ///< ticks this loop did not run since the last one (it was stalled)
  /// The time since the previous tick in servo periods, (0, 1]: below 1 for a
  /// tick between two regular ones (a command applied on its arrival) and for
  /// the regular tick after it. The limiter's ramp scales with it.
  double ramp_fraction = 1.0;
};

/// The command first used at this tick (for its apply record).
struct Applied {
  bool valid = false;
  uint64_t seq = 0;
  uint32_t controller_id = 0;
  int64_t stamp_rt_ns = 0;
  int64_t rx_mono_ns = 0;
  int64_t rx_rt_ns = 0;
  Verdict result = Verdict::kOk;  ///< kOk or kClamped (the safety layer cut it this tick)
};

struct TickOutput {
  const VecJ* velocity_radps = nullptr;  ///< to send to the backend
  Mode mode = Mode::kIdle;
  StopCause cause = StopCause::kNone;
  bool stop_began = false;     ///< the stop started at this tick
  bool came_to_rest = false;   ///< the stop ended at this tick (every joint at zero command)
  int64_t stop_duration_ns = 0;///< with came_to_rest
  bool owner_changed = false;  ///< another writer owns the head from this tick
  uint32_t owner_controller_id = 0;
  uint32_t previous_owner_controller_id = 0;
  bool taken_by_strength = false;  ///< with owner_changed: a stronger writer took the head (else the owner fell silent)
  bool owner_active = false;   ///< a writer owns the head (its command is fresh)
  uint64_t owner_seq = 0;      ///< the command in use (0: none)
  Applied applied;
  bool resumed_from_measured = false;  ///< the loop was stalled: the limiter restarted from the measured velocity
};

struct ServoCoreCounters {
  uint64_t accepted = 0, refused_stale = 0, refused_invalid = 0, standby = 0;
  uint64_t stops = 0, handovers = 0;
  uint64_t local_clock_steps = 0, writer_clock_steps = 0;
  int64_t last_local_step_ns = 0, last_writer_step_ns = 0;
  uint64_t stalls_resumed = 0;
  uint64_t faults = 0;  ///< times the backend reported a fault (each ends only when the hardware clears it)
};

class ServoCore {
 public:
  ServoCore(const HeadModel& model, const VecJ& accel_max_radps2, const ServoCoreParams& p);
  /// This computer's clocks, read once per tick before the offers (mono,
  /// realtime, mono). Returns the step [ns] if realtime stepped, else 0; the
  /// writers' transit floors move with it.
  int64_t watch_clock(int64_t mono_before_ns, int64_t rt_ns, int64_t mono_after_ns);
  /// One received command, at its receipt (monotonic and realtime of this computer).
  OfferResult offer(const CommandSample& c, int64_t mono_ns, int64_t rt_ns);
  /// One servo tick.
  const TickOutput& tick(const TickInput& in);
  /// Shutdown: one tick of a controlled stop (whatever the commands).
  const VecJ& stop_tick(const VecJ& q_rad);
  bool at_rest() const { return limiter_.stopped(); }
  /// The velocity last sent (the safety layer's output) [rad/s].
  const VecJ& output() const { return limiter_.output(); }
  Mode mode() const { return mode_; }
  const ServoCoreCounters& counters() const { return counters_; }
  /// The sum of this computer's clock steps [ns] (sent with the joint state).
  int64_t clock_steps_ns() const { return clock_.total_ns(); }
  const ServoLimiterCounters& limiter_counters() const { return limiter_.counters(); }
  const ServoCoreParams& params() const { return p_; }

 private:
  struct Slot {
    uint64_t writer = 0;
    int32_t strength = 0;
    uint32_t controller_id = 0;
    uint64_t seq = 0;
    std::array<double, kMaxJoints> v{};
    int64_t stamp_rt_ns = 0, rx_mono_ns = 0, rx_rt_ns = 0;
    bool has_command = false;
    bool pending = false;  ///< not yet used by a tick
    TransitTracker transit;
    int64_t sender_steps_ns = 0;
  };
  Slot* slot_for(uint64_t writer);
  int64_t age_ns(const Slot& s, int64_t mono_ns) const { return mono_ns - s.rx_mono_ns; }
  Slot* best_other(const Slot* except, int64_t mono_ns, int64_t max_age_ns);
  /// A writer of this strength may own the head now: none owns it, it is
  /// stronger than the owner, or the owner is silent for the hand-over time.
  bool may_take(int32_t strength, int64_t mono_ns) const;
  void take_ownership(Slot* s, TickOutput& o);

  ServoCoreParams p_;
  TransitParams tp_;
  int n_;
  int64_t max_age_ns_, handover_ns_;
  ServoLimiter limiter_;
  ClockStepDetector clock_;
  SeqBook seqs_;
  std::array<Slot, kMaxWriters> slots_{};
  int next_slot_ = 0;
  Slot* owner_ = nullptr;
  Mode mode_ = Mode::kIdle;
  int64_t stop_began_ns_ = 0;
  VecJ request_;
  VecJ zero_;
  VecJ last_q_;  ///< the last measured position (the limiter's guard without a state)
  TickOutput out_;
  ServoCoreCounters counters_;
};

}  // namespace gaze::servo
