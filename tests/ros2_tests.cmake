# gaze_ros_bridge on the wire (tests/ros2_wire_test.cpp): servo_gateway and the
# bridge on DDS domain 95, the payloads of rt/<ns>/joint_states and
# rt/<ns>/robot_description decoded by npm's @foxglove/rosmsg2-serialization
# (tests/ros2_wire/decode.js, modules from tests/ros2_wire/package-lock.json,
# installed by scripts/install-deps.sh); discovery's topic and type names.
if(TARGET gaze_ros_bridge AND TARGET servo_gateway)
  add_executable(ros2_wire_test ros2_wire_test.cpp)
  target_link_libraries(ros2_wire_test PRIVATE gaze_dds ros2_msgs GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(ros2_wire_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}" GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(ros2_wire_test gaze_ros_bridge servo_gateway)
  gtest_discover_tests(ros2_wire_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "ros2."
                       PROPERTIES TIMEOUT 120 RESOURCE_LOCK gaze_dds_domain_95
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()

# The bridge's conversions alone (tests/ros_bridge_test.cpp): no DDS traffic.
if(TARGET gaze_ros_bridge_lib)
  add_executable(ros_bridge_test ros_bridge_test.cpp)
  target_link_libraries(ros_bridge_test PRIVATE gaze_ros_bridge_lib GTest::gtest_main)
  target_compile_definitions(ros_bridge_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(ros_bridge_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60 TEST_PREFIX "ros2.")
endif()

# The bridge's latency (scripts/bench-ros-bridge.sh; docs/BENCHMARKS.md).
if(TARGET gaze_ros_bridge)
  add_executable(bench_ros_bridge bench_ros_bridge.cpp)
  target_link_libraries(bench_ros_bridge PRIVATE gaze_dds ros2_msgs CLI11::CLI11)
  target_compile_definitions(bench_ros_bridge PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# control_msgs/action/PointHead as a ROS 2 action client drives it
# (tests/ros2_action_test.cpp, DDS domain 119; decoded by tests/ros2_wire/decode_action.js).
if(TARGET gaze_ros_bridge AND TARGET servo_gateway AND TARGET gaze_controller AND TARGET vision_gateway)
  add_executable(ros2_action_test ros2_action_test.cpp)
  target_link_libraries(ros2_action_test PRIVATE gaze_dds ros2_msgs GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(ros2_action_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}" GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(ros2_action_test gaze_ros_bridge servo_gateway gaze_controller vision_gateway)
  gtest_discover_tests(ros2_action_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "ros2."
                       PROPERTIES TIMEOUT 180 RESOURCE_LOCK gaze_dds_domain_119
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()

# The bridge's Foxglove WebSocket server and npm's @foxglove/ws-protocol client
# (tests/ros2_foxglove_test.cpp, DDS domain 110; tests/ros2_wire/foxglove_client.js).
if(TARGET gaze_ros_bridge AND TARGET servo_gateway)
  add_executable(ros2_foxglove_test ros2_foxglove_test.cpp)
  target_link_libraries(ros2_foxglove_test PRIVATE gaze_dds ros2_msgs GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(ros2_foxglove_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}" GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(ros2_foxglove_test gaze_ros_bridge servo_gateway)
  gtest_discover_tests(ros2_foxglove_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "ros2."
                       PROPERTIES TIMEOUT 120 RESOURCE_LOCK gaze_dds_domain_110
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()
