#pragma once
// The servo gateway's backends: the hardware side of the 1 kHz servo loop.
// The gateway's safety layer (gaze::ServoLimiter) sits in front of every
// backend: a backend is only ever given limited, ramped velocities.
#include "gaze/head_model.hpp"
#include "gaze/sim_head.hpp"

#include <cstdint>
#include <memory>
#include <string>

namespace gaze::servo {

class Backend {
 public:
  virtual ~Backend() = default;
  virtual std::string name() const = 0;
  /// Sends this tick's velocity [rad/s] (already limited).
  virtual void command(const VecJ& qd_radps) = 0;
  /// Advances one servo period (the simulated head integrates; hardware: nothing).
  virtual void tick() = 0;
  /// The latest measured state; false if none is available (or it is stale).
  virtual bool state(VecJ& q_rad, VecJ& qd_radps, int64_t& stamp_ns) = 0;
};

/// The core's simulated head (first-order lag, acceleration limit, hard stops).
std::unique_ptr<Backend> make_sim_backend(const HeadModel& model, const SimHeadParams& params);

/// UDP to the servo boards (docs/WIRE_FORMATS.md, "Servo boards"): a velocity
/// datagram every tick to board_address:board_port; joint-state datagrams from
/// the board arrive on local_port. state() is false until the first one and
/// when the newest is older than max_age_s.
std::unique_ptr<Backend> make_udp_backend(const HeadModel& model, const std::string& board_address, int board_port,
                                          int local_port, double max_age_s);

}  // namespace gaze::servo
