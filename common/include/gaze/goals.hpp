#pragma once
/// Application goals of the gaze controller (docs/GOALS.md): what an
/// application asks the head to do (track a target, look at a point, a pixel
/// or angles, hold, go home, relax), why a goal is refused, and the events the
/// controller reports about them. Pure value types, mirrored in the IDL
/// (gaze_msgs::GazeGoal, GazeEvent); no middleware, no allocation.
#include "gaze/goal_types.hpp"
#include "gaze/head_model.hpp"
#include "gaze/types.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace gaze {

/// One goal as the application sent it. Zero options mean "the configured default".
struct GazeGoal {
  uint32_t client_id = 0;  ///< nonzero
  uint64_t goal_seq = 0;   ///< > 0, increasing per client
  GoalMode mode = GoalMode::kTrackTarget;
  uint32_t target_id = 0;  ///< kTrackTarget
  GoalFrame frame = GoalFrame::kHeadBase;
  Eigen::Vector3d point_m = Eigen::Vector3d::Zero();  ///< kLookAtPoint [m]
  uint32_t camera = 0;     ///< kLookAtPixel: camera index (0: the model's camera)
  bool stereo = false;     ///< kLookAtPixel: pixel_px = (uL, vL, uR, vR) of a rectified pair
  std::array<double, 4> pixel_px{};  ///< kLookAtPixel [px]: u to the right, v down
  double depth_m = 0.0;    ///< kLookAtPixel mono: depth along the optical axis [m]
  Eigen::Vector2d angles_rad = Eigen::Vector2d::Zero();  ///< kLookAtAngles: pan, tilt [rad]
  bool relative = false;   ///< kLookAtAngles: relative to the current pointing angles
  uint32_t lock_mask = 0;  ///< bit i: joint i held where it is
  double max_speed_radps = 0.0;  ///< gaze speed limit [rad/s] (0: none)
  double movement_time_s = 0.0;  ///< minimum-jerk movement of this duration [s] (0: feedback gains)
  double tolerance_rad = 0.0;    ///< reached tolerance [rad] (0: default)
  double dwell_s = 0.0;          ///< time within tolerance before MOTION_DONE [s] (0: default)
  SaccadeOption saccades = SaccadeOption::kDefault;
  /// True for the built-in goal in force before any application goal (client 0).
  bool is_default() const { return client_id == 0; }
};

struct GazeEvent {
  double t_s = 0.0;  ///< controller clock [s]
  GazeEventType type = GazeEventType::kGoalAccepted;
  uint32_t client_id = 0;
  uint64_t goal_seq = 0;
  GoalMode mode = GoalMode::kTrackTarget;
  GoalRejectReason reason = GoalRejectReason::kNone;
  uint32_t target_id = 0;
  double error_rad = 0.0;  ///< gaze error at the event [rad]
  std::array<char, 96> text{};  ///< words for people, terminated
};

/// A bounded first-in first-out queue of events: the controller pushes, the
/// service (or the simulator) pops. When full, the oldest is overwritten and
/// counted. No allocation.
class EventQueue {
 public:
  static constexpr size_t kCapacity = 128;
  void push(const GazeEvent& e);
  bool pop(GazeEvent& out);
  size_t size() const { return count_; }
  uint64_t overwritten() const { return overwritten_; }
  uint64_t pushed() const { return pushed_; }

 private:
  std::array<GazeEvent, kCapacity> ring_{};
  size_t head_ = 0, count_ = 0;
  uint64_t overwritten_ = 0, pushed_ = 0;
};

/// Parameters of goals, saccades and the target bank (config `goals:`).
struct GoalParams {
  double tolerance_rad = 0.01;   ///< default reached tolerance [rad]
  double dwell_s = 0.15;         ///< default dwell [s]
  double max_tolerance_rad = 0.2;  ///< largest tolerance a goal may ask for [rad]
  double max_dwell_s = 10.0;     ///< [s]
  double max_movement_time_s = 10.0;  ///< [s]
  double min_distance_m = 0.15;  ///< a goal point closer to the camera is refused [m]
  double max_distance_m = 5.0;   ///< ... farther [m]
  double default_depth_m = 1.0;  ///< fixation depth of angle goals and of HOLD without a point [m]
  double home_distance_m = 1.5;  ///< HOME looks straight ahead at this distance [m]
  double home_gain_per_s = 4.0;  ///< HOME: joint-space proportional gain [1/s]
  double home_speed_fraction = 0.5;  ///< HOME: joint speeds at most this fraction of their limits [-]
  double home_joint_tolerance_rad = 0.01;  ///< HOME reached when every joint is this close [rad]
  /// A goal the gaze law cannot reach from the current posture (it would stop
  /// at a joint limit) goes in joint space to the posture the validation
  /// found, until every free joint is this close, then by the gaze law [rad].
  double route_handover_rad = 0.05;
  double onset_error_rad = 0.005;  ///< MOTION_ONSET when a goal starts with more error than this [rad]
  // Targets
  int max_targets = 4;           ///< estimators kept, one per recently seen target id (fixed at start-up)
  double target_memory_s = 2.0;  ///< a target unseen for this long is forgotten (TRACK_TARGET refused) [s]
  // Saccades (beyond the paper; docs/GOALS.md)
  bool saccades = true;          ///< default for goals that do not say
  double saccade_threshold_rad = 0.0873;  ///< gaze errors above this (5 deg) are closed by a saccade [rad]
  double saccade_peak_speed_radps = 3.6;  ///< peak gaze speed of the planned movement [rad/s]
  double saccade_peak_accel_radps2 = 36.0;  ///< peak gaze acceleration [rad/s^2]
  double saccade_inhibition_s = 0.3;  ///< no new saccade within this time after one ended [s]
  double saccade_gain_per_s = 8.0;   ///< feedback gain on the planned profile during a saccade [1/s]
  double saccade_settle_s = 0.1;      ///< the profile's feedback goes on this long after its end [s]
  double saccade_lead_s = 0.04;       ///< feed-forward: the profile's speed at t + lead (0: its mean over the period) [s]
  VecJ saccade_priority;         ///< IK priority weights during a saccade (neck heavy: eyes lead); empty = the normal ones
  // Pixels, for LOOK_AT_PIXEL: the left camera of the configuration's stereo
  // calibration (section stereo; set by the loader from stereo.calibration).
  // A mono pixel is undistorted with lens_distortion; a stereo pair is of the
  // rectified images (focal_length_px, stereo_baseline_m).
  double image_width_px = 640.0;
  double image_height_px = 480.0;
  double focal_length_px = 500.0;
  double principal_u_px = 320.0;
  double principal_v_px = 240.0;
  double stereo_baseline_m = 0.093;  ///< between the rectified cameras of a stereo pixel pair [m]
  std::array<double, 5> lens_distortion{};  ///< k1, k2, p1, p2, k3 of the left camera (OpenCV's model) [-]
  double focal_length_v_px = 0.0;            ///< fy [px]; 0: focal_length_px
};

/// The goal in words for GOAL_ACCEPTED's text ("look at (1.00, 0.30, 0.25) m
/// in the world frame, joints 0x0f locked", "track target 1", ...); into
/// out (truncated to size). No allocation.
void describe_goal(const GazeGoal& g, char* out, size_t size);

/// Joints to lock, by name: "neck" (every joint whose name has no "eye"),
/// "eyes", a joint number or a joint name -> lock mask bits. Throws
/// std::invalid_argument naming the item and what is allowed. For gazectl and
/// goal scripts (allocates).
uint32_t lock_mask_from_names(const HeadModel& model, const std::vector<std::string>& items);

/// The minimum-jerk profile s(tau) in [0, 1] and its derivative ds/dtau, tau in [0, 1].
double min_jerk(double tau);
double min_jerk_rate(double tau);
/// Duration of a minimum-jerk movement of amplitude a [rad] with the given peak
/// speed and acceleration: max(1.875 a / v, sqrt(5.7735 a / acc)) [s].
double min_jerk_duration(double amplitude_rad, double peak_speed_radps, double peak_accel_radps2);

}  // namespace gaze
