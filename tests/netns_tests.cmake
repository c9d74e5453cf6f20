# The distributed system on the robot network built in network namespaces
# (tests/netns/robot-net.sh: three computers and a bridge, each in a
# namespace of its own), with loss and partitions injected by nftables and
# added delay by tap_delay (a user-space forwarder between two TAP devices:
# this kernel has no netem). Root only (skipped otherwise); docs/NETWORK.md.
# RUN_SERIAL: timing is part of what is judged.
find_package(SQLite3 REQUIRED)
add_executable(tap_delay netns/tap_delay.cpp)
# The test's own reader of gaze/joint_state on the servo computer (servo loop gaps).
add_executable(js_watch netns/js_watch.cpp)
# The machine's stalls during a chaos run (scripts/chaos.sh).
add_executable(stall_watch netns/stall_watch.cpp)
target_include_directories(stall_watch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stall_watch PRIVATE Threads::Threads)
target_link_libraries(js_watch PRIVATE gaze_dds)
target_compile_definitions(js_watch PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(netns_test netns_test.cpp)
target_link_libraries(netns_test PRIVATE gaze_core gaze_simulator GTest::gtest_main SQLite::SQLite3)
target_compile_definitions(netns_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(netns_test vision_gateway gaze_controller servo_gateway gaze_monitor tap_delay js_watch)
# TIMEOUT: three tries of the longest test (a try with a stall above its cap is retried).
gtest_discover_tests(netns_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE)

# The chaos run (issue 22; scripts/chaos.sh, tests/chaos_test.sh): every kind
# of fault and every target at least once in 240 s. Root only (skipped
# otherwise). RUN_SERIAL: it hogs the CPUs and judges timing.
add_test(NAME chaos.every_fault_supervised COMMAND ${PROJECT_SOURCE_DIR}/tests/chaos_test.sh ${PROJECT_BINARY_DIR} 240)
set_tests_properties(chaos.every_fault_supervised PROPERTIES TIMEOUT 700 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE
  LABELS "chaos;netns")
add_dependencies(netns_test stall_watch)
