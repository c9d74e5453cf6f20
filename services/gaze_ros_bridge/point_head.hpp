#pragma once
/// control_msgs/action/PointHead on the bridge: ROS head clients (PR2's,
/// TIAGo's, Fetch's point_head clients, rclcpp_action / rclpy clients) steer
/// the gaze unchanged. The action /<ns>/point_head is served over
/// rcl_action's three services and two topics in rmw_cyclonedds's mapping
/// (idl/ros2/ros2_msgs.idl; docs/ROS2.md "PointHead action"):
///   rq/<ns>/point_head/_action/send_goalRequest   -> rr/.../send_goalReply
///   rq/<ns>/point_head/_action/cancel_goalRequest -> rr/.../cancel_goalReply
///   rq/<ns>/point_head/_action/get_resultRequest  -> rr/.../get_resultReply
///   rt/<ns>/point_head/_action/feedback  PointHead_FeedbackMessage, every controller cycle of the goal
///   rt/<ns>/point_head/_action/status    GoalStatusArray on every change (transient local, keep last 1)
/// A goal becomes a LOOK_AT_POINT goal of the bridge's gaze::Client: target in
/// the frames of look_at_goal, max_velocity the gaze speed limit [rad/s],
/// min_duration the movement time. The pointing axis must be the camera's
/// optical axis (pointing_frame "" or the camera link with axis (1, 0, 0), or
/// its optical frame with (0, 0, 1); a zero axis means that one); other axes
/// are refused. The send_goal reply waits for the controller's answer
/// (GOAL_ACCEPTED: accepted, EXECUTING; GOAL_REJECTED: not accepted, its
/// reason logged; none within 1 s: not accepted). MOTION_DONE: SUCCEEDED; a
/// newer goal (ours or another application's): the older one ABORTED (PR2's
/// preemption); cancel: the head holds where it is, CANCELED.
#include "ros_bridge.hpp"

#include "gaze/client.hpp"

#include <array>
#include <string>
#include <vector>

namespace gaze::ros_bridge {

/// Which pointing axis a PointHead goal may ask for: "" when the camera's
/// optical axis, else the refusal.
std::string check_pointing_axis(const std::string& pointing_frame, const Eigen::Vector3d& axis,
                                const std::string& camera_link);

class PointHeadServer {
 public:
  PointHeadServer(dds::Participant& p, const std::string& ns, const GazeConfig& cfg,
                  const std::vector<UrdfTreeJoint>& tree, Client& client);
  ~PointHeadServer();
  PointHeadServer(const PointHeadServer&) = delete;
  PointHeadServer& operator=(const PointHeadServer&) = delete;
  /// Attaches the request readers to the waitset.
  void attach(dds_entity_t waitset);
  /// Takes the requests and times out unanswered goals. q_rad: the newest joint state (frames).
  void poll(const std::vector<double>& q_rad, int64_t now_mono_ns);
  /// The controller's events about this client's goals.
  void on_event(const Event& e, int64_t now_mono_ns);
  /// Feedback for the goal in force.
  void on_status(const gaze_msgs_ControllerStatus& s);

  struct Counts {
    uint64_t goals = 0, accepted = 0, refused = 0, succeeded = 0, aborted = 0, canceled = 0, feedback = 0;
  };
  const Counts& counts() const { return c_; }

 private:
  enum Status : uint8_t { kUnknown = 0, kAccepted = 1, kExecuting = 2, kCanceling = 3, kSucceeded = 4, kCanceled = 5, kAborted = 6 };
  struct Header {
    uint64_t guid = 0;
    int64_t seq = 0;
  };
  struct Goal {
    std::array<uint8_t, 16> uuid{};
    builtin_interfaces_msg_dds__Time_ stamp{};
    uint64_t seq = 0;               ///< the gaze goal's sequence number (0: none sent)
    Status status = kUnknown;
    bool answered = false;          ///< the send_goal reply was written
    bool accepted = false;          ///< ... saying accepted (only those are in the status array)
    Header send_goal;               ///< the request to answer
    int64_t sent_mono_ns = 0;
    std::vector<Header> results;    ///< get_result requests waiting for the end
  };
  Goal* find(const uint8_t uuid[16]);
  Goal* find_seq(uint64_t seq);
  void take_send_goal(const std::vector<double>& q_rad, int64_t now_mono_ns);
  void take_cancel(int64_t now_mono_ns);
  void take_get_result();
  void answer_send_goal(Goal& g, bool accepted);
  void finish(Goal& g, Status s);
  void reply_result(const Header& h, Status s);
  void publish_status();
  bool terminal(const Goal& g) const { return g.status >= kSucceeded; }

  const GazeConfig& cfg_;
  std::string ns_;
  const std::vector<UrdfTreeJoint>& tree_;
  std::vector<std::string> names_;
  Client& client_;
  dds_entity_t send_rq_ = 0, send_rr_ = 0, cancel_rq_ = 0, cancel_rr_ = 0, result_rq_ = 0, result_rr_ = 0;
  RosWriter feedback_, status_;
  std::vector<Goal> goals_;  ///< newest last, at most kMaxGoals
  static constexpr size_t kMaxGoals = 16;
  uint64_t active_seq_ = 0;  ///< the gaze goal in force that is one of ours (0: none)
  Counts c_;
};

}  // namespace gaze::ros_bridge
