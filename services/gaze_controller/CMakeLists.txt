add_executable(gaze_controller main.cpp controller_dds.cpp)
target_link_libraries(gaze_controller PRIVATE gaze_dds CLI11::CLI11)
install(TARGETS gaze_controller RUNTIME DESTINATION bin)
