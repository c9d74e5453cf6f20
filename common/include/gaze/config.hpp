#pragma once
/// The configuration file (config/gaze.yaml), read once at start-up with
/// yaml-cpp into the typed parameter structs of the core. Every key is
/// optional (the struct default applies) but, when present, must have the
/// right type and lie in its documented range; unknown keys are errors.
#include "gaze/closed_loop.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/head_model.hpp"
#include "gaze/sim_camera.hpp"
#include "gaze/sim_head.hpp"
#include "gaze/trajectory.hpp"

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze {

/// Raised for a bad configuration: "FILE: KEY: expected RANGE, got VALUE".
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ModelConfig {
  std::string urdf_path;  ///< resolved against the config file's folder
  std::string base_link = "head_base";
  std::string camera_link = "camera";
};

struct GazeConfig {
  std::string source;  ///< the file it came from
  ModelConfig model;
  std::shared_ptr<const HeadModel> head;  ///< loaded from model.urdf_path
  GazeControllerParams controller;
  SimHeadParams sim_head;
  SimCameraParams camera;
  PaperTrajectoryParams paper_trajectory;
  SimParams sim;
};

/// Loads and validates the file, then loads the URDF it names. Throws ConfigError
/// (or ModelError for the URDF) with the file, key and expected range.
GazeConfig load_config(const std::string& path);
/// Same from YAML text; `source` names it in messages, `base_dir` resolves the URDF path.
GazeConfig load_config_string(const std::string& yaml, const std::string& source, const std::string& base_dir);

/// Builds the trajectory named on a command line: "paper", "static", "step" or a CSV path.
std::unique_ptr<Trajectory> make_trajectory(const std::string& spec, const GazeConfig& config);

}  // namespace gaze
