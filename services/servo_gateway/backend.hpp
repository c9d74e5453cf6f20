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
  /// Counters for the health line: state messages refused (wrong size, out of order).
  virtual uint64_t rejected() const { return 0; }

 protected:
  Lifecycle lifecycle_ = Lifecycle::kInactive;
};

/// The core's simulated head (first-order lag, acceleration limit, hard stops).
std::unique_ptr<Backend> make_sim_backend(const HeadModel& model, const SimHeadParams& params);

/// UDP to the servo boards (docs/WIRE_FORMATS.md, "Servo boards"): a velocity
/// datagram every tick to board_address:board_port; joint-state datagrams from
/// the board arrive on local_port. read() is kNoStateYet until the first one
/// and kStateStale when the newest arrived longer than max_age_s ago (on this
/// computer's monotonic clock).
std::unique_ptr<Backend> make_udp_backend(const HeadModel& model, const std::string& board_address, int board_port,
                                          int local_port, double max_age_s);

}  // namespace gaze::servo
