# Faults injected for real into the running services (kill -9, SIGSTOP, hot
# standby). GAZE_FAULT_TRIALS (default 3) trials per fault;
# scripts/run-fault-trials.sh runs 10 and prints the table of docs/FAULTS.md.
find_package(SQLite3 REQUIRED)
add_executable(fault_test fault_test.cpp)
target_link_libraries(fault_test PRIVATE gaze_dds GTest::gtest_main SQLite::SQLite3)
target_compile_definitions(fault_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(fault_test vision_gateway gaze_controller servo_gateway gaze_monitor)
gtest_discover_tests(fault_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
