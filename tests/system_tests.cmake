# The whole distributed system: the four real executables as separate
# processes on the loopback configuration, judged from the monitor's
# recording. RUN_SERIAL: timing is part of what is judged.
find_package(SQLite3 REQUIRED)
add_executable(system_test system_test.cpp)
target_link_libraries(system_test PRIVATE gaze_core gaze_simulator GTest::gtest_main SQLite::SQLite3 nlohmann_json::nlohmann_json)
target_compile_definitions(system_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(system_test vision_gateway gaze_controller servo_gateway gaze_monitor gaze_sim gazectl)
gtest_discover_tests(system_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 480 RUN_SERIAL TRUE)  # three tries of the paper run (tests/support/stall_budget.hpp)

# The launcher's output folder, Prometheus port and summary (domain 66), and
# --version of every executable: short runs, bounded, each process checked gone.
add_executable(launcher_test launcher_test.cpp)
target_link_libraries(launcher_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(launcher_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}" GAZE_VERSION="${PROJECT_VERSION}")
add_dependencies(launcher_test vision_gateway vision_udp_send gaze_controller servo_gateway gaze_sim_base gaze_monitor gaze_sim gazectl)
gtest_discover_tests(launcher_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 300 RESOURCE_LOCK gaze_dds_domain_66)
# Two launchers on one machine and domain: robot ids keep them apart; the same
# id is refused at start (status 5, the first run undisturbed), so is a second
# service by hand (not a standby); a writer that skips the start check is an
# intrusion (status 4). Domains 81, 82, 106, 107 (docs/FAULTS.md "A second system").
add_executable(isolation_test isolation_test.cpp)
target_link_libraries(isolation_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(isolation_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(isolation_test vision_gateway gaze_controller servo_gateway gaze_monitor gaze_sim gazectl)
gtest_discover_tests(isolation_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
# Egomotion compensation across the services (launch.sh --base-motion, domain
# 72): compensation on against off on a yawing torso, and a base-motion stream
# that stops. Two or three 10 s runs, bounded, each process checked gone.
add_executable(egomotion_system_test egomotion_system_test.cpp)
target_link_libraries(egomotion_system_test PRIVATE GTest::gtest_main SQLite::SQLite3 nlohmann_json::nlohmann_json)
target_compile_definitions(egomotion_system_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(egomotion_system_test vision_gateway gaze_controller servo_gateway gaze_sim_base gaze_monitor gaze_sim gazectl)
gtest_discover_tests(egomotion_system_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 400 RESOURCE_LOCK gaze_dds_domain_72)

# The stereo front end across the services (launch.sh --camera render, domain
# 73): the paper's trajectory through pixels, judged against the true target,
# two image folders of a fixed rig steering the head, and a camera that stalls
# for 2 s. Three runs (27 s, 7 s and 13 s), bounded, each process checked gone.
add_executable(stereo_system_test stereo_system_test.cpp)
target_link_libraries(stereo_system_test PRIVATE gaze_vision_render opencv_imgcodecs GTest::gtest_main SQLite::SQLite3
  nlohmann_json::nlohmann_json)
target_compile_definitions(stereo_system_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(stereo_system_test vision_gateway gaze_controller servo_gateway gaze_monitor gaze_sim gazectl)
gtest_discover_tests(stereo_system_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 300 RESOURCE_LOCK gaze_dds_domain_73)
