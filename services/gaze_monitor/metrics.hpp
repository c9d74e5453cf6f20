#pragma once
// What gaze_monitor exports while it runs: Prometheus metrics (pull exporter,
// names in docs/RECORDING.md) and the running statistics of the live status
// line. Per-cycle updates do not allocate; a new label set (a controller, a
// service/topic pair) allocates once.
#include "recorder.hpp"

#include "gaze/gaze_controller.hpp"

#include <prometheus/counter.h>
#include <prometheus/exposer.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>

namespace gaze::monitor {

/// Quantiles of a stream of positive values without keeping them: fixed
/// logarithmic bins of 1 % relative width from 1e-3 to 1e5 (of the caller's unit).
class LogHistogram {
 public:
  void add(double v);
  /// q in [0, 1]; NaN when empty. Accurate to one bin (1 %).
  double quantile(double q) const;
  uint64_t count() const { return count_; }

 private:
  static constexpr double kMin = 1e-3;
  static constexpr double kLogRatio = 0.00995033085;  // ln(1.01)
  static constexpr int kBins = 1853;                  // ln(1e8) / ln(1.01)
  std::array<uint64_t, kBins> bins_{};
  uint64_t count_ = 0;
};

class Metrics {
 public:
  /// address "host:port" ("127.0.0.1:0" picks a free port); "" or "off": no
  /// exporter. Throws std::runtime_error when the address cannot be bound.
  explicit Metrics(const std::string& address);
  /// "http://ADDR:PORT/metrics", or "" without an exporter.
  const std::string& endpoint() const { return endpoint_; }

  /// One finished cycle.
  void cycle(uint32_t controller_id, bool owner, bool chain_complete, uint32_t status, bool observation_is_new,
             const CycleLatencies& l, double compute_time_us);
  /// Tracking of the owner [deg]: the pointing error against the goal in
  /// force (NaN: nothing judged: RELAX, or a tracked target without truth),
  /// against the true target 0 (NaN: no truth), and |dtheta|.
  void tracking(double pointing_error_deg, double target0_pointing_error_deg, double dtheta_pan_deg,
                double dtheta_tilt_deg);
  /// The owner's goal in force: identity, mode and state (IDL values) and the controller's own goal error [deg].
  void goal(uint32_t client_id, uint64_t goal_seq, uint32_t mode, uint32_t state, double goal_error_deg);
  /// A service's endpoint seen for the first time: its deadline, liveliness
  /// and rejected counters are exported at 0 from now on (so that increase()
  /// and rate() see the first event).
  void endpoint_seen(const std::string& service, const std::string& topic);
  /// An increase of a cumulative QoS counter of a service's endpoint.
  void counter_increase(const std::string& service, const std::string& topic, const char* counter, uint64_t delta);
  void alive_controllers(int n);
  /// The recording: 1 while paused (a full disk), the samples dropped so far,
  /// the free space under it [bytes] (UINT64_MAX: not known yet, NaN), and
  /// whether that is below monitor.recording_low_free_mb.
  void recording(bool paused, uint64_t samples_dropped, uint64_t free_bytes, bool disk_low);

 private:
  struct PerController {
    prometheus::Histogram* capture_to_command_s;
    prometheus::Histogram* command_to_servo_s;
    prometheus::Histogram* compute_time_s;
    prometheus::Counter* complete;
    prometheus::Counter* incomplete;
    std::array<prometheus::Gauge*, kGazeStatusCount> state;  ///< a state set: 1 for the last cycle's status, 0 else
    uint32_t status = kNoStatus;
  };
  static constexpr uint32_t kNoStatus = ~0u;
  PerController& controller(uint32_t id);

  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  std::string endpoint_;
  prometheus::Family<prometheus::Histogram>& capture_to_command_;
  prometheus::Family<prometheus::Histogram>& command_to_servo_;
  prometheus::Family<prometheus::Histogram>& compute_time_;
  prometheus::Family<prometheus::Counter>& cycles_;
  prometheus::Family<prometheus::Gauge>& status_;
  prometheus::Family<prometheus::Counter>& deadline_missed_;
  prometheus::Family<prometheus::Counter>& liveliness_lost_;
  prometheus::Family<prometheus::Counter>& rejected_;
  prometheus::Family<prometheus::Gauge>& task_error_;
  prometheus::Gauge& pointing_error_degrees_;
  prometheus::Gauge& target0_pointing_error_degrees_;
  prometheus::Gauge& goal_error_degrees_;
  prometheus::Gauge& goal_client_id_;
  prometheus::Gauge& goal_seq_;
  prometheus::Family<prometheus::Gauge>& goal_mode_;
  prometheus::Family<prometheus::Gauge>& goal_state_;
  std::array<prometheus::Gauge*, kGoalModeCount> goal_modes_{};
  std::array<prometheus::Gauge*, 6> goal_states_{};  ///< GoalState's six values
  uint32_t goal_mode_now_ = kNoStatus, goal_state_now_ = kNoStatus;
  prometheus::Gauge& dtheta_pan_degrees_;
  prometheus::Gauge& dtheta_tilt_degrees_;
  prometheus::Gauge& alive_controllers_;
  prometheus::Gauge& recording_paused_;
  prometheus::Gauge& recording_dropped_;
  prometheus::Gauge& recording_free_bytes_;
  prometheus::Gauge& recording_disk_low_;
  std::map<uint32_t, PerController> controllers_;
};

}  // namespace gaze::monitor
