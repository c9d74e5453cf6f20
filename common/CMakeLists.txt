# The libraries of common/ (docs/CORE.md "Libraries"), none with middleware:
#   gaze_core       the product's core (common/include, common/src): head model,
#                   kinematics, estimation, control, IK, the configuration loader;
#   gaze_metrics    run metrics (common/metrics): the summaries of a run from its
#                   per-cycle records, for the simulator and the monitor's report;
#   gaze_simulator  the simulator (common/sim): simulated head, camera, IMU and
#                   base motion, trajectories, the closed-loop runner, goal scripts.
# gaze_core never includes or links the other two (tests/check-deps.sh).
add_library(gaze_core STATIC
  src/head_model.cpp
  src/urdf_tree.cpp
  src/kinematics.cpp
  src/target_estimator.cpp
  src/control_law.cpp
  src/inverse_kinematics.cpp
  src/gaze_controller.cpp
  src/target_bank.cpp
  src/goal_checker.cpp
  src/goal_manager.cpp
  src/motion_profile.cpp
  src/egomotion_state.cpp
  src/goals.cpp
  src/config.cpp
  src/config_schema.cpp
  src/servo_limiter.cpp
  src/servo_core.cpp
  src/servo_node.cpp
  src/clock_watch.cpp
  src/joint_state_gate.cpp
  src/sole_source.cpp
  src/posture.cpp
  src/vergence.cpp
  src/egomotion.cpp
  src/controller_node.cpp
  src/target_position.cpp
  src/stereo_camera.cpp
  src/stereo_calibration_io.cpp
)
target_include_directories(gaze_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# The version of every executable's --version, in one place: project(VERSION).
configure_file(version/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/gaze/version.hpp @ONLY)
configure_file(version/install.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/gaze/install.hpp @ONLY)
target_include_directories(gaze_core PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/generated)
set_target_properties(gaze_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Also linked into the shared gaze_client; no interposition: the core stays as fast as in an executable.
target_compile_options(gaze_core PRIVATE -fno-semantic-interposition)
target_link_libraries(gaze_core
  PUBLIC Eigen3::Eigen
  PRIVATE urdfdom::urdfdom_model yaml-cpp)
# Eigen's own code trips -Wconversion/-Wshadow; treat its headers as system headers.
get_target_property(_eigen_inc Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(gaze_core SYSTEM PUBLIC ${_eigen_inc})

add_subdirectory(metrics)
add_subdirectory(sim)
add_subdirectory(dds)
add_subdirectory(vision)
