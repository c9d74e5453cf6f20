# gaze_ros_bridge: our topics as ROS 2 topics on the same DDS domain (docs/ROS2.md).
# Optional: no service of the control loop depends on it or on ros2_msgs.
# The Foxglove WebSocket server: civetweb (already the monitor's web view server).
find_package(civetweb CONFIG REQUIRED)
add_library(gaze_ros_bridge_lib STATIC ros_bridge.cpp point_head.cpp foxglove_ws.cpp)
target_include_directories(gaze_ros_bridge_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gaze_ros_bridge_lib PUBLIC gaze_dds ros2_msgs PRIVATE civetweb::civetweb nlohmann_json::nlohmann_json)
add_executable(gaze_ros_bridge main.cpp)
target_link_libraries(gaze_ros_bridge PRIVATE gaze_ros_bridge_lib CLI11::CLI11)
install(TARGETS gaze_ros_bridge RUNTIME DESTINATION bin)
