#pragma once
/// The trajectory named on a command line (gaze_sim --trajectory, the vision
/// gateway's simulated camera, the tests), built from the configuration's
/// paper_trajectory section and vision_gateway.max_range_m.
#include "gaze/config.hpp"
#include "gaze/trajectory.hpp"

#include <memory>
#include <string>

namespace gaze {

/// Builds the trajectory named on a command line: "paper", "static", "step", "figure8",
/// "point:X,Y,Z" or a CSV path. Throws TrajectoryError for an unknown name (listing the
/// named ones) and for a position check_target_position refuses (limit: vision max_range_m).
std::unique_ptr<Trajectory> make_trajectory(const std::string& spec, const GazeConfig& config);

}  // namespace gaze
