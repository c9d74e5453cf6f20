#include "gaze/dds/goal_convert.hpp"

#include <cstdio>
#include <cstring>

namespace gaze::dds {

GazeGoal goal_from_idl(const gaze_msgs_GazeGoal& s) {
  GazeGoal g;
  g.client_id = s.client_id;
  g.goal_seq = s.goal_seq;
  const auto mode = static_cast<int64_t>(s.mode);
  g.mode = mode >= 0 && mode < kGoalModeCount ? static_cast<GoalMode>(mode) : static_cast<GoalMode>(kGoalModeCount);
  g.target_id = s.target_id;
  const auto frame = static_cast<int64_t>(s.frame);
  g.frame = frame == 0 ? GoalFrame::kHeadBase : frame == 1 ? GoalFrame::kWorld : static_cast<GoalFrame>(2);
  g.point_m = Eigen::Vector3d(s.point_m[0], s.point_m[1], s.point_m[2]);
  g.camera = s.camera;
  g.stereo = s.stereo;
  for (int i = 0; i < 4; ++i) g.pixel_px[static_cast<size_t>(i)] = s.pixel_px[i];
  g.depth_m = s.depth_m;
  g.angles_rad = Eigen::Vector2d(s.angles_rad[0], s.angles_rad[1]);
  g.relative = s.relative;
  g.lock_mask = s.lock_mask;
  g.max_speed_radps = s.max_speed_rad_s;
  g.movement_time_s = s.movement_time_s;
  g.tolerance_rad = s.tolerance_rad;
  g.dwell_s = s.dwell_s;
  const auto sacc = static_cast<int64_t>(s.saccades);
  g.saccades = sacc >= 0 && sacc <= 2 ? static_cast<SaccadeOption>(sacc) : static_cast<SaccadeOption>(3);
  return g;
}

void goal_to_idl(const GazeGoal& g, gaze_msgs_GazeGoal& s) {
  std::memset(&s, 0, sizeof s);
  s.client_id = g.client_id;
  s.goal_seq = g.goal_seq;
  s.mode = static_cast<gaze_msgs_GoalMode>(g.mode);
  s.target_id = g.target_id;
  s.frame = static_cast<gaze_msgs_GoalFrame>(g.frame);
  for (int i = 0; i < 3; ++i) s.point_m[i] = g.point_m[i];
  s.camera = g.camera;
  s.stereo = g.stereo;
  for (int i = 0; i < 4; ++i) s.pixel_px[i] = g.pixel_px[static_cast<size_t>(i)];
  s.depth_m = g.depth_m;
  s.angles_rad[0] = g.angles_rad[0];
  s.angles_rad[1] = g.angles_rad[1];
  s.relative = g.relative;
  s.lock_mask = g.lock_mask;
  s.max_speed_rad_s = g.max_speed_radps;
  s.movement_time_s = g.movement_time_s;
  s.tolerance_rad = g.tolerance_rad;
  s.dwell_s = g.dwell_s;
  s.saccades = static_cast<gaze_msgs_SaccadeOption>(g.saccades);
}

void event_to_idl(const GazeEvent& e, int64_t t_ns, uint64_t event_seq, uint32_t controller_id, gaze_msgs_GazeEvent& s) {
  std::memset(&s, 0, sizeof s);
  s.stamp_ns = t_ns;
  s.event_seq = event_seq;
  s.controller_id = controller_id;
  s.type = static_cast<gaze_msgs_GazeEventType>(e.type);
  s.client_id = e.client_id;
  s.goal_seq = e.goal_seq;
  const auto mode = static_cast<int>(e.mode);
  s.mode = static_cast<gaze_msgs_GoalMode>(mode < kGoalModeCount ? mode : 0);
  s.reason = static_cast<uint32_t>(e.reason);
  std::snprintf(s.text, sizeof s.text, "%s", e.text.data());
  s.error_rad = e.error_rad;
  s.target_id = e.target_id;
}

}  // namespace gaze::dds
