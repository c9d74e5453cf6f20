# Faults injected for real into the running services (kill -9, SIGSTOP, hot
# standby). GAZE_FAULT_TRIALS (default 3) trials per fault;
# scripts/run-fault-trials.sh runs 20 (its default) and prints the table of docs/FAULTS.md.
find_package(SQLite3 REQUIRED)
# The clock-step test's realtime-clock shifter (LD_PRELOAD into the services).
add_library(gaze_clock_shift MODULE support/clock_shift.c)
target_link_libraries(gaze_clock_shift PRIVATE ${CMAKE_DL_LIBS})
set_target_properties(gaze_clock_shift PROPERTIES C_STANDARD 11 PREFIX "lib")
add_executable(fault_test fault_test.cpp)
target_link_libraries(fault_test PRIVATE gaze_dds GTest::gtest_main SQLite::SQLite3)
target_compile_definitions(fault_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}" GAZE_CLOCK_SHIFT_LIB="$<TARGET_FILE:gaze_clock_shift>")
add_dependencies(fault_test vision_gateway gaze_controller servo_gateway gaze_monitor gaze_clock_shift)
gtest_discover_tests(fault_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
