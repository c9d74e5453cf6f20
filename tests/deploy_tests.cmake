# The systemd units of deploy/systemd/ (docs/DEPLOY.md, "systemd units"):
# `systemd-analyze verify` and `systemd-analyze security --offline=yes`,
# exposure at most 4.0 for every unit. Offline, no running systemd needed;
# skipped (status 77) where systemd-analyze is missing.
add_test(NAME deploy.systemd_units COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-units.sh 4.0
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy.systemd_units PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77 LABELS deploy)

# Type=notify and WatchdogSec (deploy/README.md): each service started with
# NOTIFY_SOCKET on a socket the test owns sends READY=1, then WATCHDOG=1 from
# its loop, none while SIGSTOPped. Real processes on DDS domain 44.
if(TARGET servo_gateway AND TARGET gaze_controller AND TARGET vision_gateway AND TARGET gaze_monitor)
  add_executable(sd_notify_test sd_notify_test.cpp)
  target_link_libraries(sd_notify_test PRIVATE GTest::gtest_main)
  target_compile_definitions(sd_notify_test PRIVATE
    GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    GAZE_SERVO_GATEWAY="$<TARGET_FILE:servo_gateway>"
    GAZE_CONTROLLER="$<TARGET_FILE:gaze_controller>"
    GAZE_VISION_GATEWAY="$<TARGET_FILE:vision_gateway>"
    GAZE_MONITOR="$<TARGET_FILE:gaze_monitor>")
  add_dependencies(sd_notify_test servo_gateway gaze_controller vision_gateway gaze_monitor)
  gtest_discover_tests(sd_notify_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       TEST_PREFIX "deploy." PROPERTIES TIMEOUT 60 RESOURCE_LOCK gaze_dds_domain_44 LABELS deploy)
endif()

# The installed layout (docs/DEPLOY.md, "Install"): cmake --install into a
# fresh prefix; the executables default to its configuration, the installed
# launch.sh runs the system from another folder. DDS domain 45.
if(TARGET servo_gateway AND TARGET gaze_controller AND TARGET vision_gateway AND TARGET gaze_monitor AND TARGET gaze_sim AND TARGET gazectl)
  add_test(NAME deploy.installed_layout COMMAND ${PROJECT_SOURCE_DIR}/tests/installed_layout_test.sh ${PROJECT_BINARY_DIR} 45)
  set_tests_properties(deploy.installed_layout PROPERTIES TIMEOUT 240 RESOURCE_LOCK gaze_dds_domain_45 LABELS deploy)
endif()

# The shipped units under a real systemd, PID 1 of a container the test makes
# (own PID, mount, UTS, IPC and network namespaces): Type=notify, the user
# gaze without capabilities, the StateDirectory recording, the watchdog
# restart of a frozen servo gateway, no restart after exit 2. Needs root and
# /lib/systemd/systemd (skipped otherwise). DDS domain 46 (inside its own
# network namespace anyway).
if(TARGET servo_gateway AND TARGET gaze_controller AND TARGET vision_gateway AND TARGET gaze_monitor)
  add_test(NAME deploy.systemd_units_running COMMAND ${PROJECT_SOURCE_DIR}/tests/systemd_units_test.sh ${PROJECT_BINARY_DIR} 46)
  set_tests_properties(deploy.systemd_units_running PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77 RESOURCE_LOCK gaze_dds_domain_46 LABELS deploy)
endif()
