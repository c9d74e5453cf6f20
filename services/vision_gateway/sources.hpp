#pragma once
/// The three observation sources of vision_gateway, without DDS: the UDP
/// receiver of the vision computer's datagrams, the simulated camera on a
/// trajectory, and the replay of a recorded log. The gateway (gateway.hpp)
/// turns what they deliver into DDS samples.
#include "replay_log.hpp"
#include "wire.hpp"

#include "gaze/base_motion_sim.hpp"
#include "gaze/sim_camera.hpp"
#include "gaze/trajectory.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace gaze::vision {

/// An observation of a clocked source (sim, replay): times relative to the
/// gateway's epoch (the instant its clock started).
struct TimedObservation {
  int64_t capture_offset_ns = 0;       ///< capture instant after the epoch [ns]
  uint64_t seq = 0;                    ///< increasing per target
  std::array<double, 3> position_m{};  ///< frame B [m]
  uint32_t target_id = 0;
};

/// A source that runs on the gateway's clock (sim and replay).
class TimedSource {
 public:
  virtual ~TimedSource() = default;
  /// Pops the next observation due for publication at t_ns (time since the
  /// epoch), the earliest captured first; false if none is due yet.
  virtual bool deliver(int64_t t_ns, TimedObservation& out) = 0;
  /// Nothing more will ever be delivered.
  virtual bool exhausted() const = 0;
  /// How many targets the source knows the truth of (sim: all; replay: none).
  virtual size_t truth_targets() const = 0;
  /// The k-th of them (k < truth_targets()) at t_ns: its true position in
  /// frame B [m] in p_m; returns its target id.
  virtual uint32_t truth(int64_t t_ns, size_t k, std::array<double, 3>& p_m) const = 0;
  /// Observations delivered so far.
  virtual uint64_t delivered() const = 0;
};

/// The core's SimCamera (period, phase, noise, latency, dropouts) on one
/// trajectory per target: target 0 from the constructor, targets 1, 2, ...
/// from add_target, each seen by its own camera with the same parameters and
/// the seed camera.seed + target id.
///
/// With a moving base (`base`, vision_gateway --base-motion; docs/CORE.md
/// "Egomotion compensation", "In the distributed system") the trajectories
/// are in the world frame W and each camera sees them from the moving head
/// base B, as gaze_sim does: p_B(t) = R_wb(t)^T (p_W(t) - p_wb(t)), t the
/// time since the gateway's epoch (the servo gateway's simulated base uses
/// the same origin, learnt from gaze/target_truth). The truth is the target
/// in B at its instant. `base` must outlive the source.
class SimSource : public TimedSource {
 public:
  SimSource(std::unique_ptr<Trajectory> trajectory, double settle_s, const SimCameraParams& camera,
            const BaseMotionSource* base = nullptr);
  /// Adds the next target (after the same lead-in); returns its id (1, 2, ...).
  uint32_t add_target(std::unique_ptr<Trajectory> trajectory);
  bool deliver(int64_t t_ns, TimedObservation& out) override;
  bool exhausted() const override { return false; }  // the targets hold their last positions
  size_t truth_targets() const override { return targets_.size(); }
  uint32_t truth(int64_t t_ns, size_t k, std::array<double, 3>& p_m) const override;
  uint64_t delivered() const override { return delivered_; }
  size_t targets() const { return targets_.size(); }
  /// Target `id`'s trajectory, with the lead-in, as seen from B (id < targets()).
  const Trajectory& target(size_t id = 0) const { return targets_[id]->seen; }
  /// The camera parameters of target `id` (its own seed).
  const SimCameraParams& camera(size_t id = 0) const { return targets_[id]->camera.params(); }
  uint64_t dropped() const;

 private:
  /// A trajectory of W seen from the moving base (the identity without one).
  class SeenFromBase final : public Trajectory {
   public:
    SeenFromBase(const Trajectory& world, const BaseMotionSource* base) : world_(world), base_(base) {}
    Eigen::Vector3d position_m(double t_s) const override {
      return base_ != nullptr ? to_base(base_->at(t_s), world_.position_m(t_s)) : world_.position_m(t_s);
    }
    double duration_s() const override { return world_.duration_s(); }
    std::string name() const override { return world_.name(); }

   private:
    const Trajectory& world_;
    const BaseMotionSource* base_;
  };
  struct Target {
    Target(std::unique_ptr<Trajectory> t, double settle_s, const SimCameraParams& params, const BaseMotionSource* base);
    std::unique_ptr<Trajectory> trajectory;
    DelayedTrajectory delayed;  ///< trajectory after the lead-in settle_s (in W with a moving base)
    SeenFromBase seen;          ///< `delayed` as seen from B: what the camera samples and the truth
    SimCamera camera;
    bool has_pending = false;   ///< `pending` is delivered but not yet handed out
    Measurement pending;
  };
  double settle_s_;
  SimCameraParams camera_;      ///< target 0's
  const BaseMotionSource* base_ = nullptr;
  std::vector<std::unique_ptr<Target>> targets_;  ///< index = target id; stable addresses (camera -> delayed -> trajectory)
  uint64_t delivered_ = 0;
};

/// A recorded log, each row published latency_s after its capture offset, in
/// order of capture time (rows of equal times in log order).
class ReplaySource : public TimedSource {
 public:
  ReplaySource(std::vector<ReplayRow> rows, double latency_s);
  bool deliver(int64_t t_ns, TimedObservation& out) override;
  bool exhausted() const override { return next_ >= rows_.size(); }
  size_t truth_targets() const override { return 0; }
  uint32_t truth(int64_t, size_t, std::array<double, 3>&) const override { return 0; }
  uint64_t delivered() const override { return next_; }
  size_t size() const { return rows_.size(); }

 private:
  std::vector<ReplayRow> rows_;
  int64_t latency_ns_;
  size_t next_ = 0;
};

/// Rejection counters of the UDP path with a rate-limited log: at most one
/// line per second per reason, each with the counts so far.
class RejectionLog {
 public:
  /// Counts the result; logs a rejection (rate limited) at warn level.
  void record(const ParseResult& r, const char* from, int64_t mono_ns);
  const WireCounters& counters() const { return counters_; }
  /// "12 rejected (seq 5, size 3, ...)": nonzero reasons, most frequent first.
  std::string summary() const;
  /// Every reason with its count ("wrong size 3, bad magic 0, ...").
  std::string full_summary() const;

 private:
  WireCounters counters_;
  std::array<int64_t, kRejectReasonCount> last_log_ns_{};
  std::array<uint64_t, kRejectReasonCount> suppressed_{};
};

/// A UDP socket bound to address:port, non-blocking, with poll() waits.
class UdpReceiver {
 public:
  /// Throws std::runtime_error naming the address and the system error.
  UdpReceiver(const std::string& address, int port);
  ~UdpReceiver();
  UdpReceiver(const UdpReceiver&) = delete;
  UdpReceiver& operator=(const UdpReceiver&) = delete;
  /// Waits up to timeout_ms for a datagram; true if one is readable.
  bool wait(int timeout_ms) const;
  /// Receives one datagram without blocking: its length (the real one, also
  /// when larger than the buffer), or -1 if none is pending. `from` gets "ip:port".
  long receive(uint8_t* buf, size_t cap, std::string& from) const;
  int port() const { return port_; }

 private:
  int fd_ = -1;
  int port_ = 0;
};

}  // namespace gaze::vision
