#pragma once
/// Topic names and the QoS of each topic of the system, in one place, so that
/// every service (and every test) agrees. docs/TOPICS.md explains each choice.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"

namespace gaze::dds {

template <> struct Type<gaze_msgs_TargetObservation> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_TargetObservation_desc; };
template <> struct Type<gaze_msgs_TargetTruth> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_TargetTruth_desc; };
template <> struct Type<gaze_msgs_JointState> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_JointState_desc; };
template <> struct Type<gaze_msgs_BaseMotion> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_BaseMotion_desc; };
template <> struct Type<gaze_msgs_JointCommand> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_JointCommand_desc; };
template <> struct Type<gaze_msgs_ControllerStatus> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_ControllerStatus_desc; };
template <> struct Type<gaze_msgs_ServoApply> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_ServoApply_desc; };
template <> struct Type<gaze_msgs_GazeGoal> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_GazeGoal_desc; };
template <> struct Type<gaze_msgs_GazeEvent> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_GazeEvent_desc; };
template <> struct Type<gaze_msgs_ServiceHealth> { static constexpr const dds_topic_descriptor_t* desc = &gaze_msgs_ServiceHealth_desc; };

namespace topic {
inline constexpr const char* kObservation = "gaze/target_observation";
inline constexpr const char* kTruth = "gaze/target_truth";
inline constexpr const char* kJointState = "gaze/joint_state";
inline constexpr const char* kBaseMotion = "gaze/base_motion";
inline constexpr const char* kJointCommand = "gaze/joint_command";
inline constexpr const char* kStatus = "gaze/controller_status";
inline constexpr const char* kServoApply = "gaze/servo_apply";
inline constexpr const char* kHealth = "gaze/health";
inline constexpr const char* kGoal = "gaze/gaze_goal";
inline constexpr const char* kEvent = "gaze/gaze_event";
}  // namespace topic

/// The QoS of each topic, from the configuration (periods and margins).
struct SystemQos {
  QosSpec observation;  ///< best effort, keep last 4, deadline margin x camera period
  QosSpec truth;        ///< reliable, keep last 64 (read by the monitor and by gaze_sim_base for the simulated base's time origin)
  QosSpec joint_state;  ///< best effort, keep last 1, deadline margin x T, liveliness lease
  QosSpec base_motion;  ///< best effort, keep last 16, deadline margin x T, automatic liveliness
  QosSpec command;      ///< best effort, keep last 8 (more than the writers of one head), deadline, lease, lifespan, shared ownership with a strength
  QosSpec status;       ///< reliable, keep last 256: the monitor's records must not be lost, deadline margin x T
  QosSpec servo_apply;  ///< reliable, keep last 256
  QosSpec health;       ///< reliable, transient local, keep last 32 (the topic has no key: every service writes the one instance)
  QosSpec goal;         ///< reliable, volatile, keep last 16 (a flood overwrites itself)
  QosSpec event;        ///< reliable, transient local, keep last 64 (late joiners see recent events)
};
SystemQos system_qos(const GazeConfig& c);

}  // namespace gaze::dds
