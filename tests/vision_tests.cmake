# vision_gateway (test names prefixed vision_wire. / vision_gateway., so that
# `ctest -R vision` selects them): the wire formats (unit and property tests, no DDS), the
# sim and replay sources in-process, and the service as a process (UDP, sim, replay,
# start-up errors) on DDS domain 42.
add_executable(vision_wire_test vision_wire_test.cpp)
target_link_libraries(vision_wire_test PRIVATE vision_wire GTest::gtest_main)
gtest_discover_tests(vision_wire_test TEST_PREFIX "vision_wire." WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 30)

add_executable(vision_gateway_test vision_gateway_test.cpp)
target_link_libraries(vision_gateway_test PRIVATE vision_sources gaze_dds opencv_imgcodecs GTest::gtest_main)
target_compile_definitions(vision_gateway_test PRIVATE
  GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  VISION_GATEWAY="$<TARGET_FILE:vision_gateway>"
  VISION_UDP_SEND="$<TARGET_FILE:vision_udp_send>")
add_dependencies(vision_gateway_test vision_gateway vision_udp_send)
# Every case publishes on gaze/target_observation in domain 42: never two at once.
gtest_discover_tests(vision_gateway_test TEST_PREFIX "vision_gateway." WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 60 RESOURCE_LOCK gaze_dds_domain_42)

# The simulated stereo camera (gaze_vision_render): unit tests against
# OpenCV's own functions and the rig's geometry (no DDS), and its benchmark
# (not a CTest test: run build/bin/bench_stereo_renderer, docs/VISION.md).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d)
add_executable(stereo_renderer_test stereo_renderer_test.cpp)
target_link_libraries(stereo_renderer_test PRIVATE gaze_vision_render opencv_calib3d GTest::gtest_main)
target_compile_definitions(stereo_renderer_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(stereo_renderer_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 120)
add_executable(bench_stereo_renderer bench_stereo_renderer.cpp)
target_link_libraries(bench_stereo_renderer PRIVATE gaze_vision_render benchmark::benchmark)

# The vision gateway's stereo pipeline without DDS: the joint history and
# render -> detect -> triangulate -> B against the true ball.
add_executable(stereo_pipeline_test stereo_pipeline_test.cpp)
target_link_libraries(stereo_pipeline_test PRIVATE vision_stereo opencv_imgcodecs GTest::gtest_main)
target_compile_definitions(stereo_pipeline_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(stereo_pipeline_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
