#pragma once
// The servo gateway's backends: the hardware side of the 1 kHz servo loop.
// The gateway's policy and safety layer (gaze::servo::ServoCore,
// gaze::ServoLimiter) sit in front of every backend: a backend is only ever
// given limited, ramped velocities.
//
// Lifecycle (as ros2_control's hardware interface): constructed = configured
// (sockets bound, addresses checked: errors throw with the reason);
// activate() before the loop; read() at the start of every tick, write() at
// its end; deactivate() after the final stop. read() says what it could do
// in a status, never in a bare bool.
// The simulator (gaze_simulator): the sim backend's head.
#include "gaze/head_model.hpp"
#include "gaze/sim_head.hpp"

#include <cstdint>
#include <memory>
#include <string>

namespace gaze::servo {

enum class BackendStatus : uint8_t {
  kOk,          ///< a fresh measured state
  kNoStateYet,  ///< nothing measured yet (a board that has not answered)
  kStateStale,  ///< the newest state is older than the backend's max age
  kFault,       ///< the hardware reports a fault
};
const char* to_string(BackendStatus s);

/// What the backend refused or noticed on its link, cumulative since start.
struct BackendCounters {
  uint64_t states = 0;                 ///< valid states taken
  uint64_t rejected_malformed = 0;     ///< wrong size or magic, more than 8 joints, a non-finite value
  uint64_t rejected_version = 0;       ///< another protocol version
  uint64_t rejected_joint_count = 0;   ///< a joint count other than the model's
  uint64_t rejected_sender = 0;        ///< not from the configured board address:port
  uint64_t rejected_out_of_order = 0;  ///< seq not above the last one
  uint64_t silences = 0;               ///< times no valid state came for longer than the max age
  uint64_t faults = 0;                 ///< times the hardware reported a fault or its emergency stop
  uint64_t send_errors = 0;            ///< command datagrams the socket refused
  uint64_t rejected() const {
    return rejected_malformed + rejected_version + rejected_joint_count + rejected_sender + rejected_out_of_order;
  }
};

enum class Lifecycle : uint8_t { kInactive, kActive, kFinalized };
const char* to_string(Lifecycle l);

class Backend {
 public:
  virtual ~Backend() = default;
  virtual std::string name() const = 0;
  virtual void activate() { lifecycle_ = Lifecycle::kActive; }
  virtual void deactivate() { lifecycle_ = Lifecycle::kFinalized; }
  Lifecycle lifecycle() const { return lifecycle_; }
  /// The newest measured state (q [rad], qd [rad/s], its sampling stamp on
  /// this computer's realtime clock or the board's [ns]).
  virtual BackendStatus read(VecJ& q_rad, VecJ& qd_radps, int64_t& stamp_ns) = 0;
  /// This tick's velocity [rad/s] (already limited). elapsed_ticks servo
  /// periods have passed since the last write: 1 normally, more after a stall
  /// of the loop. Hardware gets one message whatever elapsed_ticks is (never
  /// a burst of catch-up messages); the simulated head integrates the
  /// elapsed periods on the command it was holding, as a real head moves on.
  virtual void write(const VecJ& qd_radps, uint64_t elapsed_ticks) = 0;
  /// A velocity [rad/s] (already limited) applied now, between two ticks: a
  /// command applied on its arrival. period_fraction: the part of the current
  /// servo period already gone since its tick, in (0, 1). Hardware gets one
  /// more message now; the simulated head moves on the command it held until
  /// this instant and on this one for the rest of the period.
  virtual void write_between(const VecJ& qd_radps, double period_fraction) = 0;
  /// The link's counters (udp: the board), for the health topic and the log; zero for the simulated head.
  virtual const BackendCounters& counters() const;
  /// The peer in words ("board 192.168.10.13:47200"); empty for the simulated head.
  virtual const char* peer() const { return ""; }
  /// How long no valid state has arrived [ns] (since activation when none
  /// ever did); 0 while the state is fresh.
  virtual int64_t silent_ns() const { return 0; }
  /// The hardware's fault flags (servo_wire.hpp: kBoardFault, kBoardEstop) and code; 0: none.
  virtual uint32_t fault_flags() const { return 0; }
  virtual uint32_t fault_code() const { return 0; }

protected:
  Lifecycle lifecycle_ = Lifecycle::kInactive;
};

/// The core's simulated head (first-order lag, acceleration limit, hard stops).
std::unique_ptr<Backend> make_sim_backend(const HeadModel& model, const SimHeadParams& params);

/// UDP to the servo boards (docs/WIRE_FORMATS.md, "Servo boards").
struct UdpBackendParams {
  std::string board_address = "127.0.0.1";  ///< IPv4 of the board
  int board_port = 47200;                   ///< commands go there; state is accepted only from there
  std::string local_address = "auto";       ///< state socket's address: IPv4, or "auto" = the interface toward the board
  int local_port = 47201;
  double max_age_s = 0.010;                 ///< a newer state than this is fresh [s]
};
/// A velocity datagram every tick to board_address:board_port; joint-state
/// datagrams are taken on local_address:local_port from the board's
/// address:port only. read() is kNoStateYet until the first one, kStateStale
/// when the newest arrived longer than max_age_s ago (this computer's
/// monotonic clock), kFault while the board reports a fault or its emergency
/// stop (its state is returned; zero velocity is sent until it clears).
/// Every refused datagram is counted by reason and logged (one line per
/// second per reason); "no reply from board at ADDR:PORT for N ms" is logged
/// from 100 ms of silence on, once per second. Throws with the reason when the
/// addresses are bad or the socket cannot be bound.
std::unique_ptr<Backend> make_udp_backend(const HeadModel& model, const UdpBackendParams& params);

/// The fault flags in words: "FAULT", "E-STOP", "FAULT+E-STOP", "none".
const char* fault_text(uint32_t flags);

}  // namespace gaze::servo
