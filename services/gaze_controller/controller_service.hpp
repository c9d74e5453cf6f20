#pragma once
// gaze_controller: the estimation-and-control service (the paper's Fig. 3).
//
// Every control period T (30 ms, timing.control_period_s) on absolute-time
// sleeps (clock_nanosleep TIMER_ABSTIME, SCHED_FIFO + mlockall when allowed):
// takes every new target observation and the newest joint state, runs one
// step of the core gaze::GazeController (adaptive Kalman filter fused at the
// capture time, feedback + feedforward control law, weighted damped
// pseudoinverse with self-motion), publishes the joint velocity command and
// the cycle's full status, and measures its own compute time.
//
// Topics (QoS: gaze::dds::system_qos, docs/TOPICS.md):
//   reads  gaze/target_observation  TargetObservation  50 ms   best effort, deadline 1.5 x 50 ms
//   reads  gaze/joint_state         JointState         5 ms    best effort, deadline 1.5 x T, liveliness 100 ms
//   writes gaze/joint_command       JointCommand       T       best effort, deadline, liveliness 100 ms (manual by
//                                                              topic, asserted by every write), lifespan 45 ms,
//                                                              ownership strength (hot standby: lower; the servo
//                                                              gateway arbitrates, docs/TOPICS.md)
//   writes gaze/controller_status   ControllerStatus   T       reliable, keep last 256 (the monitor's records)
//   writes gaze/health              ServiceHealth      1 s     reliable, transient local
//   reads  gaze/gaze_goal           GazeGoal           any     reliable, volatile, keep last 16 (at most 16 a cycle)
//   writes gaze/gaze_event          GazeEvent          events  reliable, transient local, keep last 64
//   reads  gaze/base_motion         BaseMotion         5 ms    best effort, keep last 16, deadline 1.5 x T, automatic
//                                                              liveliness: the head base's motion in a world frame; every
//                                                              sample offered to the core's gaze::BaseMotionGate
//                                                              (GazeController::add_base_motion), as in gaze_sim
// Egomotion (docs/CORE.md "Egomotion compensation", "In the distributed system"):
//   no base motion ever accepted (or --egomotion-compensation off)
//                                   -> OFF: the paper's controller, unchanged
//   bad base-motion sample (NaN, not a rotation, absurd rate or speed, stamp
//     back, duplicate, in the future)
//                                   -> rejected, counted (status, health), logged once per second
//   the stream stops (nothing accepted for egomotion.max_age_s)
//                                   -> STALE: falls back to no compensation (base held where last
//                                      seen), EGOMOTION_LOST event, a warning; COMPENSATING again
//                                      with EGOMOTION_RESUMED when it comes back
// Goals (docs/GOALS.md): every received goal is validated by the core at once
// (against the last joint state) and answered by GOAL_ACCEPTED or
// GOAL_REJECTED with a reason; the newest accepted one preempts the goal in
// force from the next cycle. With no goal ever received the controller tracks
// target 0 as the paper does.
// Failure reactions:
//   no valid joint state (none yet, writer not alive, older than
//     joint_state_max_age_s; samples with a wrong size, non-finite values, a
//     seq going back, a stamp behind or in the future are rejected, counted)
//                                   -> status NO_JOINT_STATE, zero velocity command
//   observations missing            -> COASTING on the prediction for supervisor.coast_s,
//                                      then TARGET_LOST: zero command, gaze held
//   bad observation (not finite, out of order, duplicate, too old, future)
//                                   -> rejected and counted, never fused
//   overrun                         -> missed ticks skipped (counted), never a burst
//   a second source for this head: joint state from a second live servo gateway, observations
//     from a second live vision source (gaze::SoleSource: two writers alive within the
//     liveliness lease / two camera periods)
//                                   -> INTRUSION: its samples refused (counted); zero command
//                                      (status NO_JOINT_STATE, text INTRUSION), an error line, a
//                                      SUSPENDED event, INTRUSION in the health; exits with
//                                      status 4 after controller_service.intrusion_exit_after_s
//                                      (0.5 s; never resumes by itself)
// The joint state (5 ms period) is extrapolated to the cycle instant with its
// measured velocity (at most controller_service.joint_state_carry_max_s, 10 ms); the status carries it as measured.
// The policy (all of the above) is gaze::ControllerNode
// (common/include/gaze/controller_node.hpp, unit tested cycle by cycle in
// tests/controller_node_test.cpp); this service is its adapter: DDS in and
// out (ControllerDds below), the periodic timer, the log (main.cpp).
// Time: the core runs on this process's CLOCK_MONOTONIC; every age and
// timeout is measured on it (joint states from their arrival,
// gaze::JointStateGate). An observation's capture instant is its arrival
// minus its age: the vision computer's own capture -> publish time plus the
// network transit seen when the clocks agreed (gaze::TransitTracker). A clock
// step of this computer or of another is detected and logged, never taken
// for motion or for staleness.
#include "gaze/controller_node.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <cstdint>
#include <vector>

namespace gaze::controller_service {

/// The service's DDS side: its participant, readers and writers, the
/// samples' buffers (allocated once), and the conversions to and from the
/// node's plain samples (gaze/dds/convert.hpp). No policy here.
class ControllerDds {
 public:
  /// strength: the command writer's ownership strength.
  ControllerDds(const GazeConfig& cfg, int strength);
  dds::Participant& participant() { return participant_; }
  dds::ShutdownSignal& shutdown() { return shutdown_; }
  /// Every new observation, joint state, base-motion sample and goal (at
  /// most 16 a cycle) offered to the node; an intrusion's event at once.
  void take_inputs(ControllerNode& node);
  /// Stamps (the node's clock watch) and writes the cycle's command.
  void publish_command(ControllerNode& node);
  /// The servo's apply records of this controller's commands to the node.
  void take_applies(ControllerNode& node);
  /// Status, events and (when due) health of the finished cycle.
  void publish_cycle(ControllerNode& node, const CycleReport& r);
  /// The last word: a zero command, the writer closed, the final health.
  void publish_final(ControllerNode& node);
  uint64_t command_deadlines_missed() const { return cmd_writer_.counters().deadline_missed.load(); }

 private:
  void write_event(const GazeEvent& e, int64_t stamp_rt_ns);
  void take_observations(ControllerNode& node);
  void take_joint_states(ControllerNode& node);
  void take_base_motion(ControllerNode& node);
  void take_goals(ControllerNode& node);

  uint32_t id_;
  dds::SystemQos qos_;
  dds::Participant participant_;
  dds::Reader<gaze_msgs_TargetObservation> obs_reader_;
  dds::Reader<gaze_msgs_JointState> js_reader_;
  dds::Writer<gaze_msgs_JointCommand> cmd_writer_;
  dds::Writer<gaze_msgs_ControllerStatus> status_writer_;
  dds::Writer<gaze_msgs_ServiceHealth> health_writer_;
  dds::Reader<gaze_msgs_GazeGoal> goal_reader_;
  dds::Writer<gaze_msgs_GazeEvent> event_writer_;
  dds::Reader<gaze_msgs_BaseMotion> bm_reader_;
  dds::Reader<gaze_msgs_ServoApply> apply_reader_;
  dds::ShutdownSignal shutdown_;
  std::vector<const dds::EntityCounters*> endpoints_;
  gaze_msgs_TargetObservation obs_[16];
  gaze_msgs_JointState js_[8];
  gaze_msgs_BaseMotion bm_[16];
  gaze_msgs_GazeGoal goals_[16];
  gaze_msgs_ServoApply applies_[16];
  dds_sample_info_t info_[16];
  gaze_msgs_JointCommand cmd_{};
  gaze_msgs_ControllerStatus status_{};
  gaze_msgs_ServiceHealth health_{};
  gaze_msgs_GazeEvent event_{};
  uint64_t event_seq_ = 0;
};

}  // namespace gaze::controller_service
