add_executable(gaze_controller main.cpp)
target_link_libraries(gaze_controller PRIVATE gaze_dds CLI11::CLI11)
target_compile_definitions(gaze_controller PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
install(TARGETS gaze_controller RUNTIME DESTINATION bin)
