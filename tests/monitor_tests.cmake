# gaze_monitor as a process: synthetic samples published by the test, the
# real monitor recording them on DDS domain 41 (never two cases at once).
if(TARGET gaze_monitor)
  find_package(SQLite3 REQUIRED)
  add_executable(gaze_monitor_test gaze_monitor_test.cpp)
  target_link_libraries(gaze_monitor_test PRIVATE gaze_dds gaze_metrics GTest::gtest_main SQLite::SQLite3 nlohmann_json::nlohmann_json yaml-cpp)
  target_compile_definitions(gaze_monitor_test PRIVATE
    GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    GAZE_MONITOR="$<TARGET_FILE:gaze_monitor>")
  add_dependencies(gaze_monitor_test gaze_monitor gazectl)
  gtest_discover_tests(gaze_monitor_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "gaze_monitor."
                       PROPERTIES TIMEOUT 30 RESOURCE_LOCK gaze_dds_domain_41)
endif()

# The recording's retention and downsampling, on the Recorder itself (no DDS).
if(TARGET gaze_monitor_recording)
  add_executable(gaze_monitor_recorder_test gaze_monitor_recorder_test.cpp)
  target_link_libraries(gaze_monitor_recorder_test PRIVATE gaze_monitor_recording GTest::gtest_main)
  target_compile_definitions(gaze_monitor_recorder_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(gaze_monitor_recorder_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "gaze_monitor_recorder." PROPERTIES TIMEOUT 60)
endif()

# The web view in headless Chromium (tests/web_view_test.cpp): the four real
# services on DDS domain 47, tests/web_view_driver.mjs with playwright-core
# (services/gaze_monitor/web/node_modules) and /usr/bin/chromium. Skipped,
# with the reason, only where node, the npm modules or chromium are missing.
if(TARGET gaze_monitor AND TARGET vision_gateway AND TARGET gaze_controller AND TARGET servo_gateway)
  add_executable(web_view_test web_view_test.cpp)
  target_link_libraries(web_view_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(web_view_test PRIVATE
    GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(web_view_test gaze_monitor vision_gateway gaze_controller servo_gateway)
  gtest_discover_tests(web_view_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "gaze_monitor."
                       PROPERTIES TIMEOUT 150 RESOURCE_LOCK gaze_dds_domain_47
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()

# The web view's state (LiveView) alone: no DDS, no HTTP, no threads.
if(TARGET gaze_monitor_recording)
  add_executable(live_view_test live_view_test.cpp)
  target_link_libraries(live_view_test PRIVATE gaze_monitor_recording GTest::gtest_main nlohmann_json::nlohmann_json)
  gtest_discover_tests(live_view_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "gaze_monitor." PROPERTIES TIMEOUT 30)
endif()

# Goal-aware monitoring (docs/MONITORING.md): one correct goal run of
# deploy/launch.sh --goals on DDS domain 85, its /metrics scraped, the shipped
# alert rules evaluated over them (tests/support/promql_lite.hpp), the summary
# against gaze_sim --goals, the web view in headless Chromium (that case
# skipped, with the reason, where node, the npm modules or chromium are missing).
if(TARGET gaze_monitor AND TARGET vision_gateway AND TARGET gaze_controller AND TARGET servo_gateway AND TARGET gaze_sim AND TARGET gazectl)
  add_executable(goal_monitoring_test goal_monitoring_test.cpp)
  target_link_libraries(goal_monitoring_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json yaml-cpp)
  target_compile_definitions(goal_monitoring_test PRIVATE
    GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_dependencies(goal_monitoring_test gaze_monitor vision_gateway gaze_controller servo_gateway gaze_sim gazectl)
  gtest_discover_tests(goal_monitoring_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "gaze_monitor."
                       # Alone: its "no alert fires on a correct run" check saw the liveliness
                       # alert fire once at t = 3.5 s with other system tests and chromium
                       # running beside it (2026-12-24 full run; passes alone); it has no stall probe.
                       PROPERTIES TIMEOUT 240 RESOURCE_LOCK gaze_dds_domain_85 RUN_SERIAL TRUE
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()

# The MCAP recording (tests/mcap_test.cpp): the four real services on DDS
# domain 100, then npm's @mcap/core (tests/mcap_reader/check.js, modules from
# tests/mcap_reader/package-lock.json, installed by scripts/install-deps.sh)
# reads DIR/recording.mcap, indexed and streaming, decodes every message with
# its schema and compares with the SQLite rows of the same run; a recording cut
# by kill -9 of the monitor reads up to its last complete chunk; the writer
# alone (McapRecording on synthetic samples: no messages, chunks by size, by
# age, a full disk). Skipped, with
# the reason, only where node or the npm modules are missing.
if(TARGET gaze_monitor AND TARGET vision_gateway AND TARGET gaze_controller AND TARGET servo_gateway)
  add_executable(mcap_test mcap_test.cpp)
  target_link_libraries(mcap_test PRIVATE gaze_monitor_recording gaze_dds GTest::gtest_main SQLite::SQLite3
                        nlohmann_json::nlohmann_json)
  target_compile_definitions(mcap_test PRIVATE
    GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(mcap_test gaze_monitor vision_gateway gaze_controller servo_gateway)
  gtest_discover_tests(mcap_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "gaze_monitor."
                       PROPERTIES TIMEOUT 120 RESOURCE_LOCK gaze_dds_domain_100
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()
