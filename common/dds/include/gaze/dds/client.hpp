#pragma once
/// gaze::Client: what a robot application links to tell the head what to look
/// at (docs/GOALS.md). It writes gaze/gaze_goal, reads gaze/gaze_event and
/// gaze/controller_status, and waits for the answers:
///
///   gaze::Client head(config);
///   if (!head.wait_for_controller(3.0)) { ... no controller ... }
///   const uint64_t g = head.look_at({1.0, 0.1, 0.2});
///   const gaze::Client::Result r = head.wait_motion_done(g, 5.0);
///   if (r.outcome == gaze::Client::Outcome::kDone) { ... the gaze is on the point ... }
///
/// Not real-time: it allocates, and is meant for application threads. One
/// Client per thread (it is not thread-safe).
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/goals.hpp"

#include <deque>
#include <memory>
#include <string>

namespace gaze {

/// Options common to every goal; zero fields mean the controller's defaults.
struct GoalOptions {
  uint32_t lock_mask = 0;          ///< bit i: joint i held where it is
  double max_speed_radps = 0.0;    ///< gaze speed limit [rad/s]
  double movement_time_s = 0.0;    ///< minimum-jerk movement time [s]
  double tolerance_rad = 0.0;      ///< reached tolerance [rad]
  double dwell_s = 0.0;            ///< dwell before MOTION_DONE [s]
  SaccadeOption saccades = SaccadeOption::kDefault;
};

class Client {
 public:
  using Options = GoalOptions;
  /// Joins the configuration's DDS domain (GAZE_DDS_DOMAIN overrides) as
  /// client_id (0: one chosen from the process id and the time, nonzero).
  /// Throws gaze::dds::DdsError.
  explicit Client(const GazeConfig& config, uint32_t client_id = 0);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  uint32_t client_id() const { return client_id_; }
  /// Waits until a controller reads the goal topic (and its status is seen). False on timeout.
  bool wait_for_controller(double timeout_s);

  /// Each returns the goal's sequence number (its identity with client_id()).
  uint64_t look_at(const Eigen::Vector3d& point_m, const Options& o = {}, GoalFrame frame = GoalFrame::kHeadBase);
  uint64_t look_at_angles(double pan_rad, double tilt_rad, bool relative, const Options& o = {});
  uint64_t look_at_pixel(double u_px, double v_px, double depth_m, const Options& o = {});
  uint64_t look_at_stereo_pixels(double ul_px, double vl_px, double ur_px, double vr_px, const Options& o = {});
  uint64_t track(uint32_t target_id, const Options& o = {});
  uint64_t hold(const Options& o = {});
  uint64_t home(const Options& o = {});
  uint64_t relax();
  /// Sends a goal as given (client id and sequence are filled in).
  uint64_t send(GazeGoal goal);

  enum class Outcome { kAccepted, kDone, kRejected, kPreempted, kTimeout };
  struct Result {
    Outcome outcome = Outcome::kTimeout;
    GoalRejectReason reason = GoalRejectReason::kNone;
    std::string text;         ///< the controller's words (rejection reason, ...)
    double error_rad = 0.0;   ///< gaze error at the event [rad]
  };
  /// Waits for GOAL_ACCEPTED or GOAL_REJECTED of goal_seq.
  Result wait_accepted(uint64_t goal_seq, double timeout_s);
  /// Waits for MOTION_DONE of goal_seq (or its rejection or preemption).
  Result wait_motion_done(uint64_t goal_seq, double timeout_s);

  /// The newest controller status seen within timeout_s; false if none.
  bool status(gaze_msgs_ControllerStatus& out, double timeout_s);
  /// The next event (of any client, oldest first, late-joiner history
  /// included) within timeout_s; false if none.
  bool next_event(gaze_msgs_GazeEvent& out, double timeout_s);
  /// Stops a blocking wait from another thread or a signal handler's thread.
  void interrupt();

 private:
  void pump(double timeout_s);  ///< waits for data up to timeout_s and moves events into the queue
  Result wait_for(uint64_t goal_seq, double timeout_s, bool until_done);

  uint32_t client_id_;
  uint64_t last_seq_ = 0;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::Writer<gaze_msgs_GazeGoal>> goal_writer_;
  std::unique_ptr<dds::Reader<gaze_msgs_GazeEvent>> event_reader_;
  std::unique_ptr<dds::Reader<gaze_msgs_ControllerStatus>> status_reader_;
  dds_entity_t waitset_ = 0;
  dds_entity_t guard_ = 0;
  std::deque<gaze_msgs_GazeEvent> events_;
  gaze_msgs_ControllerStatus last_status_{};
  bool have_status_ = false;
};

/// Event type and goal mode names as in the IDL ("MOTION_DONE", ...).
const char* event_name(uint32_t type);

}  // namespace gaze
