# The simulator's moving base and IMU (gaze/base_motion), a process of its own: not part of the product.
add_executable(gaze_sim_base main.cpp)
target_link_libraries(gaze_sim_base PRIVATE gaze_dds gaze_simulator CLI11::CLI11)
install(TARGETS gaze_sim_base RUNTIME DESTINATION bin)
