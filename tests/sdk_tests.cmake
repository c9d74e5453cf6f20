# The application SDK (README "Write an application", docs/GOALS.md
# "gaze::Client"): the client as applications link it (libgaze_client.so),
# against the running system; DDS domains 81-83 (81, 82 are also isolation_test's, which runs alone).
if(TARGET gaze_client)
  # Start failures, event semantics, other clients' events (domains 83, 82, 83).
  add_executable(client_sdk_test client_sdk_test.cpp)
  target_link_libraries(client_sdk_test PRIVATE gaze_client gaze_msgs GTest::gtest_main)
  target_compile_definitions(client_sdk_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(client_sdk_test servo_gateway gaze_controller vision_gateway gazectl)
  gtest_discover_tests(client_sdk_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 120 RESOURCE_LOCK gaze_dds_domains_82_83)
endif()
# The installed SDK: cmake --install, examples/ built against the prefix (CMake
# package and pkg-config), the C++ and Python examples and the Python client's
# test against the system started from the installed launch.sh (domain 81).
if(TARGET gaze_client AND TARGET gaze_python AND TARGET gazectl AND TARGET gaze_monitor)
  add_test(NAME sdk.installed_client COMMAND ${PROJECT_SOURCE_DIR}/tests/sdk_install_test.sh ${PROJECT_BINARY_DIR} 81
           ${Python3_EXECUTABLE})
  set_tests_properties(sdk.installed_client PROPERTIES TIMEOUT 300 RESOURCE_LOCK gaze_dds_domain_81 LABELS deploy)
endif()
