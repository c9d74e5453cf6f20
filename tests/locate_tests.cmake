# The offline locator and the vision gateway's folder source
# (docs/VISION.md "The offline locator"), test names GazeLocate., CameraPairSource. and
# ImageDecode.: gaze_locate run as a process on a rendered sequence whose
# truth is known (no DDS); CameraPairSource on image folders in-process; the
# image-decoding path (cv::imdecode -> StereoDetector) on malformed images,
# the regression side of tests/fuzz/image_decode_fuzz.cpp.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio)
add_executable(gaze_locate_test gaze_locate_test.cpp)
target_include_directories(gaze_locate_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gaze_locate_test PRIVATE gaze_vision gaze_vision_render gaze_core opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio
                      GTest::gtest_main)
target_compile_definitions(gaze_locate_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           GAZE_LOCATE="$<TARGET_FILE:gaze_locate>")
add_dependencies(gaze_locate_test gaze_locate)
gtest_discover_tests(gaze_locate_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 120)

# The regression side of the image-decoding fuzz harness (tests/fuzz/): the
# malformed inputs of image_inputs.hpp through cv::imdecode and the detector.
add_executable(image_decode_seeds fuzz/image_decode_seeds.cpp)
target_include_directories(image_decode_seeds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/fuzz)
target_link_libraries(image_decode_seeds PRIVATE gaze_vision gaze_vision_render opencv_imgcodecs GTest::gtest)
gtest_discover_tests(image_decode_seeds WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 120)

# The vision gateway's CameraPairSource on image folders (in-process, no DDS).
add_executable(camera_pair_source_test camera_pair_source_test.cpp)
target_include_directories(camera_pair_source_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(camera_pair_source_test PRIVATE vision_stereo opencv_imgcodecs GTest::gtest_main)
gtest_discover_tests(camera_pair_source_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 120)

# The image-decoding fuzz campaign (docs/FUZZING.md "Image decoding"): the
# sanitizer tree's two targets, the sanitized regression test, 60 s of
# fuzzing. Label fuzz, as fuzz.parser_and_flood (`ctest -LE fuzz` leaves it out).
add_test(NAME fuzz.image_decode COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-fuzz-image.sh 60
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(fuzz.image_decode PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE LABELS fuzz)
