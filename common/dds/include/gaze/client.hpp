#pragma once
/// gaze::Client: what a robot application links to tell the head what to look
/// at (docs/GOALS.md, "gaze::Client"). Installed by `cmake --install` as the
/// application SDK: this header, libgaze_client.so, the CMake package
/// gaze_client (target gaze::client) and gaze_client.pc. It writes
/// gaze/gaze_goal, reads gaze/gaze_event and gaze/controller_status:
///
///   gaze::Client head;                       // configuration found as below
///   if (!head.ok()) { std::cerr << head.error() << "\n"; return 2; }
///   if (!head.wait_for_controller(3.0)) { ... no controller ... }
///   const uint64_t g = head.look_at({1.0, 0.1, 0.2});
///   const gaze::Client::Result r = head.wait_motion_done(g, 5.0);
///   if (r.outcome == gaze::Client::Outcome::kDone) { ... the gaze is on the point ... }
///   gaze::Event e;
///   while (head.next_event(e, 0.1)) { ... every event, those the wait saw included ... }
///
/// Errors: no call throws an exception of its own. The constructor records
/// why it could not start in error() (ok() false; every call then fails
/// quietly: goals return 0, waits Outcome::kError). A goal that could not be
/// written returns 0 (error() says why). An exception thrown by your own
/// event or log callback passes through the call that invoked it.
///
/// Logging: nothing, unless ClientOptions::log is set (lines at
/// ClientOptions::log_level and above).
///
/// Events: every event the controller publishes reaches next_event() or, when
/// set, the on_event() callback, exactly once and in order -- the waits look
/// at events without taking them. Events of goals sent by other clients are
/// there too, with Event::mine false. A new client first gets the recent
/// history (the event topic keeps the last 64 for late joiners).
///
/// Not real-time: it allocates, and is meant for application threads. One
/// Client per thread (it is not thread-safe); interrupt() is the exception.
#include "gaze/goal_types.hpp"
#include "gaze/log_sink.hpp"

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

// The raw IDL samples, for the project's own tools (gazectl, tests: they
// include gaze/dds/client.hpp, which defines them). Applications use
// gaze::Event and gaze::Status.
struct gaze_msgs_GazeEvent;
struct gaze_msgs_ControllerStatus;

namespace gaze {

struct GazeConfig;  // the project's configuration (gaze/config.hpp; project tools only)

/// Options common to every goal; zero fields mean the controller's defaults.
struct GoalOptions {
  uint32_t lock_mask = 0;          ///< bit i: joint i held where it is (Client::lock_mask from names)
  double max_speed_radps = 0.0;    ///< gaze speed limit [rad/s]
  double movement_time_s = 0.0;    ///< minimum-jerk movement time [s]
  double tolerance_rad = 0.0;      ///< reached tolerance [rad]
  double dwell_s = 0.0;            ///< dwell before MOTION_DONE [s]
  SaccadeOption saccades = SaccadeOption::kDefault;
};

/// How a Client finds its system. Empty / negative fields: the rule given.
struct ClientOptions {
  /// The configuration file (DDS domain, robot id, QoS periods, head model).
  /// Empty: $GAZE_CONFIG; else PREFIX/share/gaze/config/gaze.yaml of the
  /// installed SDK (PREFIX/lib/libgaze_client.so); else the one gazectl
  /// uses (PREFIX/share/gaze of the running executable, else the source tree
  /// the library was built from).
  std::string config_path;
  /// Head model variant (models.NAME of the configuration: 6dof, 7dof).
  /// Empty: $GAZE_MODEL; else the configuration's model section as written.
  std::string model;
  /// DDS domain. Negative: $GAZE_DDS_DOMAIN; else dds.domain_id of the configuration.
  int domain_id = -1;
  /// Robot id (DDS partition). Empty: $GAZE_ROBOT_ID; else system.robot_id.
  std::string robot_id;
  /// Nonzero client id; 0: one chosen from the process id and the time.
  uint32_t client_id = 0;
  /// Where the client's log lines go (any thread: DDS listener threads too).
  /// Null: nowhere.
  std::function<void(LogLevel level, const std::string& line)> log;
  LogLevel log_level = LogLevel::kInfo;  ///< the lowest level handed to log
};

/// One event of the controller (gaze/gaze_event), in the client's terms.
struct Event {
  GazeEventType type = GazeEventType::kGoalAccepted;
  int64_t stamp_ns = 0;      ///< the controller's clock (CLOCK_REALTIME) [ns]
  uint64_t event_seq = 0;    ///< per controller, increasing
  uint32_t controller_id = 0;
  uint32_t client_id = 0;    ///< the client whose goal it is about (0: the default goal)
  uint64_t goal_seq = 0;
  GoalMode mode = GoalMode::kTrackTarget;
  GoalRejectReason reason = GoalRejectReason::kNone;  ///< GOAL_REJECTED: why
  std::string text;          ///< the controller's words
  double error_rad = 0.0;    ///< gaze error at the event [rad]
  uint32_t target_id = 0;    ///< TARGET_* and TRACK_TARGET goals: the target
  bool mine = false;         ///< about a goal this client sent
  bool is_mine() const { return mine; }
  const char* type_name() const { return to_string(type); }  ///< "MOTION_DONE", ...
};

/// The controller's newest status (gaze/controller_status), in the client's terms.
struct Status {
  int64_t stamp_ns = 0;       ///< the cycle's scheduled start (controller clock) [ns]
  uint64_t cycle = 0;
  uint32_t controller_id = 0;
  uint32_t code = 0;          ///< 0 WAITING_FOR_TARGET, 1 TRACKING, 2 COASTING, 3 TARGET_LOST, 4 NO_JOINT_STATE
  std::string text;           ///< the code in words
  uint32_t goal_client_id = 0;  ///< the goal in force (0: the default goal, track target 0)
  uint64_t goal_seq = 0;
  GoalMode goal_mode = GoalMode::kTrackTarget;
  GoalState goal_state = GoalState::kMoving;
  bool goal_is_mine = false;  ///< the goal in force is one this client sent
  double goal_error_rad = 0.0;  ///< angle between the camera axis and the goal direction [rad]
  uint32_t tracked_target_id = 0;
  bool saccade_active = false;
  std::array<double, 3> fixation_point_m{};  ///< head base frame [m]
  std::vector<double> q_rad;  ///< joint positions [rad]
  uint64_t goals_accepted = 0, goals_rejected = 0;
};

class Client {
 public:
  using Options = GoalOptions;
  /// Finds the configuration and the head model (ClientOptions), checks
  /// CYCLONEDDS_URI like every service and gazectl (unset: refused, as the
  /// shipped configuration's dds.require_config_uri says) and joins the DDS
  /// domain. Never throws: on failure ok() is false and error() says why.
  explicit Client(const ClientOptions& options = {});
  /// For the project's tools (gazectl, tests) that already hold a loaded
  /// configuration: GAZE_DDS_DOMAIN and GAZE_ROBOT_ID override it; throws
  /// gaze::dds::DdsError; logs to the DDS layer's default sink.
  explicit Client(const GazeConfig& config, uint32_t client_id = 0);
  ~Client();
  /// Movable; a moved-from Client may only be destroyed or assigned to.
  Client(Client&&) noexcept;
  Client& operator=(Client&&) noexcept;
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  bool ok() const;
  /// Why the client could not start, or why the last goal was not sent ("" if none).
  const std::string& error() const;
  uint32_t client_id() const;
  const std::string& config_path() const;  ///< the configuration used ("" for the GazeConfig constructor)
  int domain_id() const;                   ///< the DDS domain joined (-1 if none)
  const std::string& robot_id() const;
  /// The head model's joint names, in lock-mask bit order.
  std::vector<std::string> joint_names() const;
  /// Joints by name -> lock mask: "neck" (every joint whose name has no
  /// "eye"), "eyes", joint numbers or names. 0 and *why set on an unknown item.
  uint32_t lock_mask(const std::vector<std::string>& items, std::string* why = nullptr) const;

  /// Waits until a controller reads the goal topic (and its status is seen). False on timeout.
  bool wait_for_controller(double timeout_s);

  /// Each returns the goal's sequence number (its identity with client_id()),
  /// 0 if it was not sent (error() says why).
  uint64_t look_at(const Eigen::Vector3d& point_m, const Options& o = {}, GoalFrame frame = GoalFrame::kHeadBase);
  uint64_t look_at_angles(double pan_rad, double tilt_rad, bool relative, const Options& o = {});
  uint64_t look_at_pixel(double u_px, double v_px, double depth_m, const Options& o = {});
  uint64_t look_at_stereo_pixels(double ul_px, double vl_px, double ur_px, double vr_px, const Options& o = {});
  uint64_t track(uint32_t target_id, const Options& o = {});
  uint64_t hold(const Options& o = {});
  uint64_t home(const Options& o = {});
  uint64_t relax();

  enum class Outcome { kAccepted, kDone, kRejected, kPreempted, kTimeout, kError };
  struct Result {
    Outcome outcome = Outcome::kTimeout;
    GoalRejectReason reason = GoalRejectReason::kNone;
    std::string text;         ///< the controller's words (rejection reason, ...); "interrupted"; the error
    double error_rad = 0.0;   ///< gaze error at the event [rad]
  };
  /// Waits for GOAL_ACCEPTED or GOAL_REJECTED of goal_seq (an answer that
  /// came before the call counts). Takes no event from the queue.
  Result wait_accepted(uint64_t goal_seq, double timeout_s);
  /// Waits for MOTION_DONE of goal_seq (or its rejection or preemption).
  /// Takes no event from the queue.
  Result wait_motion_done(uint64_t goal_seq, double timeout_s);

  /// The newest controller status within timeout_s; false if none.
  bool status(Status& out, double timeout_s);
  bool status(gaze_msgs_ControllerStatus& out, double timeout_s);  ///< raw (project tools)
  /// The next event (of any client, oldest first, late-joiner history
  /// included) within timeout_s; false if none (or with on_event set).
  bool next_event(Event& out, double timeout_s);
  bool next_event(gaze_msgs_GazeEvent& out, double timeout_s);  ///< raw (project tools)
  /// Events go to `callback` instead of the queue (those queued first, now),
  /// on the calling thread, from inside any call of this client that waits
  /// (the waits, next_event, status, wait_for_controller, poll). Null: back to the queue.
  void on_event(std::function<void(const Event&)> callback);
  /// Takes what has arrived, waiting up to timeout_s for something; delivers
  /// callbacks. Returns the number of events taken.
  size_t poll(double timeout_s);
  /// Events queued for next_event (at most kMaxQueuedEvents; the oldest go first, counted).
  size_t queued_events() const;
  uint64_t dropped_events() const;
  static constexpr size_t kMaxQueuedEvents = 4096;

  /// Ends a blocking wait, now and from then on (from another thread or a
  /// signal-handling thread): the waits return kTimeout with text "interrupted".
  void interrupt();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Event type names as in the IDL ("MOTION_DONE", ...; "UNKNOWN" beyond them).
const char* event_name(uint32_t type);
/// "ACCEPTED", "DONE", "REJECTED", "PREEMPTED", "TIMEOUT", "ERROR".
const char* to_string(Client::Outcome o);

}  // namespace gaze
