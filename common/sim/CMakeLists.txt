# The simulator: simulated head, camera, IMU and base motion, trajectories,
# the closed-loop runner and goal scripts. Linked by the in-process simulator
# (services/gaze_sim), the simulated hardware of the distributed system (the
# servo gateway's sim backend, the vision gateway's simulated camera) and the
# tests; never by gaze_controller or gazectl (tests/check-deps.sh). Its
# configuration sections are plain structs of the core (gaze/sim_params.hpp).
add_library(gaze_simulator STATIC
  src/sim_head.cpp
  src/sim_camera.cpp
  src/base_motion_sim.cpp
  src/trajectory.cpp
  src/trajectory_suite.cpp
  src/make_trajectory.cpp
  src/closed_loop.cpp
  src/goal_script.cpp
)
target_include_directories(gaze_simulator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gaze_simulator PUBLIC gaze_core gaze_metrics PRIVATE yaml-cpp)
