# Multi-process tests of gaze_controller and servo_gateway: the real
# executables, driven and observed over DDS by the test process on the
# loopback configuration, each test in a DDS domain of its own.
foreach(_t servo_gateway_test gaze_controller_service_test)
  add_executable(${_t} ${_t}.cpp)
  target_link_libraries(${_t} PRIVATE gaze_dds GTest::gtest_main)
  target_compile_definitions(${_t} PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    SERVO_GATEWAY="$<TARGET_FILE:servo_gateway>" GAZE_CONTROLLER="$<TARGET_FILE:gaze_controller>")
  target_include_directories(${_t} PRIVATE ${PROJECT_SOURCE_DIR}/services/servo_gateway)
  add_dependencies(${_t} servo_gateway gaze_controller)
  gtest_discover_tests(${_t} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endforeach()

# Benchmark (not a test): scripts/bench-dds.sh runs it against ddsperf.
add_executable(bench_dds_hop bench_dds_hop.cpp)
target_link_libraries(bench_dds_hop PRIVATE gaze_dds CLI11::CLI11)
target_compile_definitions(bench_dds_hop PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The stall budget of the timing tests (tests/support/stall_budget.hpp), on fixed stalls.
add_executable(stall_budget_test stall_budget_test.cpp)
target_link_libraries(stall_budget_test PRIVATE GTest::gtest_main)
target_compile_definitions(stall_budget_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}")
gtest_discover_tests(stall_budget_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)

# The machine's scheduling stalls, without any of our code (a benchmark, not a test).
add_executable(bench_stall_probe bench_stall_probe.cpp)

# Every service with a broken configuration or model: exit status 2, a clear message.
add_executable(config_startup_test config_startup_test.cpp)
target_link_libraries(config_startup_test PRIVATE GTest::gtest_main)
target_compile_definitions(config_startup_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(config_startup_test vision_gateway gaze_controller servo_gateway gaze_monitor gaze_sim_base gazectl)
gtest_discover_tests(config_startup_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

# Application goals against the running system, with gaze::Client and gazectl (docs/GOALS.md).
add_executable(goals_system_test goals_system_test.cpp)
target_link_libraries(goals_system_test PRIVATE gaze_dds gaze_simulator GTest::gtest_main)
target_compile_definitions(goals_system_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(goals_system_test servo_gateway gaze_controller vision_gateway gaze_sim_base gazectl)
gtest_discover_tests(goals_system_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

# Benchmark (not a test): the 30 ms loop without and with a flood of goals (scripts/bench-goal-flood.sh).
add_executable(bench_goal_flood bench_goal_flood.cpp)
target_link_libraries(bench_goal_flood PRIVATE gaze_dds CLI11::CLI11)
target_compile_definitions(bench_goal_flood PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The servo gateway's simulated backend (its commands between ticks), without DDS.
add_executable(servo_backend_test servo_backend_test.cpp ${PROJECT_SOURCE_DIR}/services/servo_gateway/backend.cpp)
target_link_libraries(servo_backend_test PRIVATE gaze_dds gaze_simulator GTest::gtest_main)
target_include_directories(servo_backend_test PRIVATE ${PROJECT_SOURCE_DIR}/services/servo_gateway)
target_compile_definitions(servo_backend_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(servo_backend_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
