#include "gaze/make_trajectory.hpp"

#include "gaze/trajectory_suite.hpp"

#include <cstdio>
#include <filesystem>
#include <system_error>

namespace gaze {
namespace {

constexpr const char* kNamedTrajectories =
    "paper, static, step, figure8, point:X,Y,Z, the suite's CLASS[:SEED] (multisine, stopgo, steps, depth, elevation, "
    "figure8, drift, walk), depth_near[:SEED]";

}  // namespace

std::unique_ptr<Trajectory> make_trajectory(const std::string& spec, const GazeConfig& config) {
  const PaperTrajectoryParams& p = config.paper_trajectory;
  const Eigen::Vector3d centre(p.plane_x_m, p.centre_y_m, p.centre_z_m);
  const double max_range_m = config.services.vision.max_range_m;
  if (spec == "paper") return make_paper_trajectory(p);
  if (spec == "static") return make_static_trajectory(centre + Eigen::Vector3d(0.0, 0.2, 0.1));
  if (spec == "step") return make_step_trajectory(centre, centre + Eigen::Vector3d(0.0, 0.35, -0.15), 1.0, 5.0);
  // A figure-eight 0.9 m wide at the paper's distance, 2.5 s a lap, for 10 min:
  // the head never stops (joints 0.3-2.5 rad/s), for fault trials during fast motion.
  if (spec == "figure8") return make_figure_eight_trajectory(centre, 0.45, 0.20, 2.5, 600.0);
  if (spec == "depth_near" || spec.rfind("depth_near:", 0) == 0) {
    // The depth class from 2.5 m to 0.3 m (the two-eye head's vergence).
    unsigned long long s = 1;
    char tail = 0;
    if (spec.size() > 10 && (std::sscanf(spec.c_str() + 11, "%llu%c", &s, &tail) != 1 || s > 2000000000ULL)) {
      throw TrajectoryError("trajectory '" + spec + "': expected depth_near:SEED with a seed in [0, 2e9]");
    }
    return make_depth_near_trajectory(s);
  }
  {
    // The trajectory suite (docs/QUALITY.md): CLASS:SEED, or CLASS for seed 1
    // (figure8 alone is the fault trials' long figure-eight above).
    const size_t colon = spec.find(':');
    MotionClass c;
    if (parse_motion_class(spec.substr(0, colon), c)) {
      uint64_t seed = 1;
      if (colon != std::string::npos) {
        char tail = 0;
        unsigned long long s = 0;
        if (std::sscanf(spec.c_str() + colon + 1, "%llu%c", &s, &tail) != 1 || s > 2000000000ULL) {
          throw TrajectoryError("trajectory '" + spec + "': expected CLASS:SEED with a seed in [0, 2e9]");
        }
        seed = s;
      }
      return make_suite_trajectory(c, seed);
    }
  }
  if (spec.rfind("point:", 0) == 0) {
    // point:X,Y,Z  a target at rest at (X, Y, Z) [m, frame B]
    double xyz[3];
    char tail = 0;
    if (std::sscanf(spec.c_str() + 6, "%lf,%lf,%lf%c", &xyz[0], &xyz[1], &xyz[2], &tail) != 3) {
      throw TrajectoryError("trajectory '" + spec + "': expected point:X,Y,Z in metres with X > 0 (in front of the head)");
    }
    const Eigen::Vector3d p_m(xyz[0], xyz[1], xyz[2]);
    if (const TargetPositionFault f = check_target_position(p_m, max_range_m); f != TargetPositionFault::kNone) {
      char why[128];
      throw TrajectoryError("trajectory '" + spec + "': " + describe_target_position_fault(f, p_m, max_range_m, why, sizeof why));
    }
    return make_static_trajectory(p_m);
  }
  std::error_code ec;
  if (!std::filesystem::exists(spec, ec) && spec.find('/') == std::string::npos && spec.find('.') == std::string::npos) {
    throw TrajectoryError("trajectory '" + spec + "': no such trajectory; expected one of " + kNamedTrajectories +
                          ", or a CSV file (header t,x,y,z)");
  }
  return load_csv_trajectory(spec, max_range_m);
}

}  // namespace gaze
