#pragma once
// gaze_monitor's DDS side: the readers of every topic, the waitset loop, the
// join of statuses with servo applies, validation, QoS-counter bookkeeping
// and the live status line. One thread owns all of it (the Prometheus
// exporter's threads only read its metrics; the web view's threads only copy
// out of the LiveView it feeds, under the LiveView's mutex).
#include "cycle_join.hpp"
#include "live_view.hpp"
#include "metrics.hpp"
#include "recorder.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/goals.hpp"
#include "gaze/kinematics.hpp"

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <string>

namespace gaze::monitor {

struct MonitorOptions {
  double duration_s = 0.0;          ///< 0: until SIGINT/SIGTERM
  bool quiet = false;               ///< no live status line
  double apply_timeout_s = 0.200;   ///< a cycle without its ServoApply after this long is written incomplete [s]
  double self_health_period_s = 1.0;///< the monitor's own reader counters go into `health` this often [s]
  /// Stop by itself this long after the end of the run (the vision gateway's
  /// last health, state "..., stopped"), so that the services stopping after it
  /// are not recorded; < 0: go on until the duration or a signal [s].
  double stop_after_run_end_s = -1.0;
  /// Called once per loop iteration (at least every 20 ms) with the monotonic
  /// time: the systemd watchdog's proof that the loop runs. May be empty.
  std::function<void(int64_t)> on_iteration;
  /// The web view's state (monitor.web_address); nullptr: no web view. Fed
  /// from this loop: the owner's cycles, every health sample and QoS event.
  LiveView* view = nullptr;
};

class Monitor {
 public:
  Monitor(const GazeConfig& config, const MonitorOptions& options, Recorder& recorder, Metrics& metrics);
  ~Monitor();
  Monitor(const Monitor&) = delete;
  Monitor& operator=(const Monitor&) = delete;

  /// Records until a signal, the duration or (stop_after_run_end_s >= 0) the
  /// end of the run; then writes every pending cycle. Returns "signal",
  /// "duration" or "run end".
  std::string run();
  /// The end of the run (only with stop_after_run_end_s >= 0): the stamp of
  /// the vision gateway's last health (its source stopped) [ns,
  /// CLOCK_REALTIME]; 0 while it runs, and always 0 without. QoS counters of
  /// health snapshots stamped later are recorded (health, qos_events) but not
  /// counted in the live status, the metrics or the summary: what the orderly
  /// shutdown causes (readers of a stopped writer missing deadlines) is no alarm.
  int64_t run_end_ns() const { return run_end_ns_; }
  int effective_domain() const { return domain_; }

 private:
  static constexpr int kBatch = 64;
  void drain();
  void on_status(const gaze_msgs_ControllerStatus& st, int64_t now_ns, int64_t now_mono);
  void on_apply(const gaze_msgs_ServoApply& ap, int64_t now_ns, int64_t now_mono);
  void on_truth(const gaze_msgs_TargetTruth& t, int64_t now_mono);
  void on_observation(const gaze_msgs_TargetObservation& o, int64_t now_ns);
  void on_joint_state(const gaze_msgs_JointState& js);
  void on_base_motion(const gaze_msgs_BaseMotion& b, int64_t now_ns);
  void on_health(const gaze_msgs_ServiceHealth& h, int64_t now_ns);
  void on_goal(const gaze_msgs_GazeGoal& g, int64_t now_ns);
  void on_event(const gaze_msgs_GazeEvent& e, int64_t now_ns);
  /// The goal a status serves, as its application sent it (the goal's own
  /// sample when it was seen; else what the status says of it).
  GazeGoal goal_in_force(const gaze_msgs_ControllerStatus& st) const;
  /// The pointing error of a finished cycle against the goal in force and against target 0, into row.
  void judge(const gaze_msgs_ControllerStatus& st, CycleRow& row);
  void finalize_ready(int64_t now_mono, bool all);
  void finalize(PendingCycle& c);
  void self_health(int64_t now_ns);
  void print_status(int64_t now_mono);
  void reject(dds::EntityCounters& c, const char* why);
  uint32_t owner_id() const;
  bool truth_ready(const PendingCycle& c, int64_t now_mono) const;

  const GazeConfig& config_;
  MonitorOptions options_;
  Recorder& recorder_;
  Metrics& metrics_;
  int domain_ = 0;

  dds::Participant participant_;
  dds::SystemQos qos_;
  dds::Reader<gaze_msgs_ControllerStatus> status_reader_;
  dds::Reader<gaze_msgs_ServoApply> apply_reader_;
  dds::Reader<gaze_msgs_TargetTruth> truth_reader_;
  dds::Reader<gaze_msgs_TargetObservation> observation_reader_;
  dds::Reader<gaze_msgs_JointState> joint_state_reader_;
  dds::Reader<gaze_msgs_JointCommand> command_reader_;
  dds::Reader<gaze_msgs_ServiceHealth> health_reader_;
  dds::Reader<gaze_msgs_BaseMotion> base_motion_reader_;  ///< a moving base's motion (egomotion), when one is published
  dds::Reader<gaze_msgs_GazeGoal> goal_reader_;    ///< what applications ask for (the goal a status names)
  dds::Reader<gaze_msgs_GazeEvent> event_reader_;  ///< what the controllers answer
  dds::ShutdownSignal shutdown_;
  dds_entity_t waitset_ = 0;

  // Take buffers, reused.
  std::array<gaze_msgs_ControllerStatus, kBatch> status_buf_{};
  std::array<gaze_msgs_ServoApply, kBatch> apply_buf_{};
  std::array<gaze_msgs_TargetTruth, kBatch> truth_buf_{};
  std::array<gaze_msgs_TargetObservation, kBatch> observation_buf_{};
  std::array<gaze_msgs_JointState, kBatch> joint_state_buf_{};
  std::array<gaze_msgs_JointCommand, kBatch> command_buf_{};
  std::array<gaze_msgs_ServiceHealth, 8> health_buf_{};
  std::array<gaze_msgs_BaseMotion, kBatch> base_motion_buf_{};
  std::array<gaze_msgs_GazeGoal, 16> goal_buf_{};
  std::array<gaze_msgs_GazeEvent, kBatch> event_buf_{};
  std::array<dds_sample_info_t, kBatch> infos_{};

  PendingCycles pending_;
  /// gaze/target_truth per simulated target id (0: the default target; more are not judged).
  static constexpr size_t kTruthTargets = 8;
  std::array<TruthBuffer, kTruthTargets> truth_;
  /// The last goals seen (a ring): the geometry of the goal a status names.
  struct SeenGoal {
    uint32_t client_id = 0;
    uint64_t goal_seq = 0;
    GazeGoal goal;
  };
  std::array<SeenGoal, 64> goals_{};
  size_t goals_next_ = 0;
  JointStateBuffer joint_states_;
  KinematicsData kin_;
  int64_t truth_last_mono_ns_ = 0;
  uint32_t owner_id_ = 0;          ///< controller whose commands were last applied (0: none seen)
  uint32_t first_controller_id_ = 0;

  // Cumulative QoS counters of every (service, instance, topic), last seen.
  struct TopicCounters {
    uint64_t deadline_missed = 0, liveliness_lost = 0, sample_lost = 0, incompatible_qos = 0, rejected = 0;
  };
  std::map<std::string, TopicCounters> counters_;
  std::map<std::string, TopicCounters> run_counters_;  ///< the same, only snapshots up to the end of the run
  int64_t snapshot_id_ = 0;
  int64_t run_end_ns_ = 0, run_end_mono_ns_ = 0;

  // Live statistics (owner cycles).
  struct AliveController {
    uint32_t id = 0;
    int64_t last_mono_ns = 0;
  };
  std::array<AliveController, 16> alive_{};
  LogHistogram capture_to_command_ms_, command_to_servo_ms_;
  uint64_t cycles_ = 0, cycles_incomplete_ = 0, rejected_ = 0;
  double error_sq_sum_deg2_ = 0.0;
  uint64_t error_count_ = 0;
  double error_now_deg_ = std::nan("");
  uint32_t last_status_ = 0;
  uint32_t last_goal_client_ = 0;  ///< 0: the default goal (track target 0)
  uint64_t last_goal_seq_ = 0;
  uint32_t last_goal_mode_ = 0;
  uint32_t last_goal_state_ = 0;
  double last_goal_error_deg_ = 0.0;    ///< the controller's own goal error
  double target0_error_now_deg_ = std::nan("");
  bool have_status_ = false;
  int64_t last_status_line_mono_ns_ = 0, last_self_health_mono_ns_ = 0;
  std::array<int64_t, 8> last_reject_log_mono_ns_{};
  double truth_first_s_ = std::nan(""), truth_last_s_ = std::nan("");

 public:
  double truth_first_trajectory_time_s() const { return truth_first_s_; }
  double truth_last_trajectory_time_s() const { return truth_last_s_; }
  uint64_t cycles() const { return cycles_; }
  uint64_t rejected() const { return rejected_; }
};

}  // namespace gaze::monitor
