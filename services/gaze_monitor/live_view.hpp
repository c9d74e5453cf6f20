#pragma once
// What the web view shows (docs/RECORDING.md "Live web view"): the last
// cycles of the owner, every service's last health and the last QoS events,
// in bounded rings allocated once. The monitor's loop thread writes it (a
// copy of a few hundred bytes under a mutex per cycle); the web server's
// threads take a copy under the same mutex and serialise it outside it, so a
// slow browser never holds up the DDS side. The same structure, filled from
// a finished recording, serves `gaze_monitor --view DIR`.
#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "gaze_msgs.h"

namespace gaze::monitor {

/// One control cycle as the page plots it. Angles in degrees, latencies in ms
/// (NaN where the stamp is missing).
struct ViewCycle {
  uint64_t seq = 0;           ///< position in the stream (1, 2, ...): the page asks for seq > its last
  int64_t time_ns = 0;        ///< the cycle's scheduled start t_k [ns, CLOCK_REALTIME]
  uint64_t cycle = 0;
  uint32_t controller_id = 0;
  uint32_t status = 0;
  bool observation_is_new = false;
  double pointing_error_deg = 0.0;  ///< pointing error against the goal in force (NaN: not judged, docs/RECORDING.md)
  double target0_error_deg = 0.0;   ///< true pointing error against target 0 (NaN without truth)
  uint32_t goal_client_id = 0;      ///< the goal in force (0: the default goal, track target 0)
  uint64_t goal_seq = 0;
  uint32_t goal_mode = 0, goal_state = 0;  ///< IDL values
  double goal_error_deg = 0.0;      ///< the controller's own goal error
  double theta_deg[2] = {0, 0};     ///< camera pan / tilt θ = f(q)
  double theta_f_deg[2] = {0, 0};   ///< the target's pan / tilt θ_f
  uint32_t n_joints = 0;
  double q_deg[gaze_msgs_MAX_JOINTS] = {};
  /// capture->publish, publish->controller take, take->command, command->servo receive, servo receive->apply [ms]
  double latency_ms[5] = {0, 0, 0, 0, 0};
};

/// One joint's limits for the page [deg].
struct ViewJoint {
  std::string name;
  double q_min_deg = 0.0, q_max_deg = 0.0;
};

class LiveView {
 public:
  static constexpr size_t kServices = 24;
  static constexpr size_t kEvents = 64;
  /// A service whose last health is older than this is shown down (health is published every 1 s) [s].
  static constexpr double kDownAfterS = 2.5;

  /// capacity: cycles kept (the oldest overwritten); allocated here, once.
  LiveView(size_t capacity, std::vector<ViewJoint> joints, std::string mode);

  /// The owner's finished cycle (s.seq is set here).
  void add_cycle(const ViewCycle& c);
  /// A health sample, received at receive_ns (shown) / receive_mono_ns (judged).
  void health(const gaze_msgs_ServiceHealth& h, int64_t receive_ns, int64_t receive_mono_ns);
  /// A QoS counter change (as recorded in qos_events).
  void qos_event(int64_t time_ns, const std::string& service, uint32_t instance, const std::string& topic,
                 const char* counter, int64_t old_value, int64_t new_value);
  /// A gaze/gaze_event of a controller (the page lists the last kEvents).
  void gaze_event(const gaze_msgs_GazeEvent& e);
  /// Totals of the status line: cycles recorded, incomplete, deadline misses and liveliness losses in the run.
  void totals(uint64_t cycles, uint64_t incomplete, uint64_t deadline_missed, uint64_t liveliness_lost);

  /// The static description: mode ("live" or "recording"), joints and their limits, the ring's size.
  std::string info_json() const;
  /// The cycles with seq > since (at most the ring), services, events and
  /// totals, judged at now_mono_ns (up/down) and stamped now_ns.
  std::string state_json(uint64_t since, int64_t now_ns, int64_t now_mono_ns) const;
  size_t capacity() const { return ring_.size(); }
  /// A finished recording is judged at its end: the time given here (0: live, judged now) [ns].
  void set_reference(int64_t ns) { reference_ns_ = ns; }
  int64_t reference_ns() const { return reference_ns_; }

 private:
  struct Service {
    bool used = false;
    char name[32] = {};
    uint32_t instance = 0;
    char state[64] = {};
    int64_t stamp_ns = 0, receive_ns = 0, receive_mono_ns = 0;
    uint64_t samples = 0;
    uint32_t n_topics = 0;
    gaze_msgs_TopicHealth topics[gaze_msgs_MAX_HEALTH_TOPICS] = {};
  };
  struct Event {
    int64_t time_ns = 0;
    char service[32] = {};
    uint32_t instance = 0;
    char topic[40] = {};
    char counter[20] = {};
    int64_t old_value = 0, new_value = 0;
  };

  struct GoalEvent {
    int64_t stamp_ns = 0;
    uint32_t controller_id = 0, type = 0, client_id = 0, mode = 0, reason = 0, target_id = 0;
    uint64_t goal_seq = 0;
    double error_deg = 0.0;
    char text[96] = {};
  };

  mutable std::mutex mutex_;
  std::array<GoalEvent, kEvents> goal_events_{};
  uint64_t goal_events_total_ = 0;
  std::vector<ViewCycle> ring_;
  uint64_t next_seq_ = 1;
  std::array<Service, kServices> services_{};
  std::array<Event, kEvents> events_{};
  uint64_t events_total_ = 0;
  uint64_t cycles_ = 0, incomplete_ = 0, deadline_missed_ = 0, liveliness_lost_ = 0;
  const std::vector<ViewJoint> joints_;
  const std::string mode_;
  int64_t reference_ns_ = 0;
};

/// A finished recording (DIR/recording.sqlite and its closed segments) in a
/// LiveView: the owner's cycles (decimated to at most max_cycles), the last
/// health of every service and the last QoS events, judged at the
/// recording's end. Throws std::runtime_error when it cannot be read.
std::unique_ptr<LiveView> load_recording_view(const std::string& db_path, size_t max_cycles = 100000);

}  // namespace gaze::monitor
