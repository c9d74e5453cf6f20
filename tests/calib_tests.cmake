# The stereo calibration (docs/VISION.md "Stereo calibration"), test names StereoCalibrationIo.
# and GazeCalibrate.: the core's files (tests/stereo_calibration_test.cpp:
# round trips, OpenCV's cv::FileStorage and cv::stereoRectify as the
# reference, bad files), and gaze_calibrate on Debian's opencv-doc stereo
# pairs next to OpenCV's own stereo_calib sample, built from where
# opencv-doc installs it (never copied into this tree).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs highgui)
add_executable(stereo_calibration_test stereo_calibration_test.cpp)
target_include_directories(stereo_calibration_test SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(stereo_calibration_test PRIVATE gaze_core opencv_core opencv_calib3d GTest::gtest_main)
gtest_discover_tests(stereo_calibration_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)

set(GAZE_OPENCV_EXAMPLES /usr/share/doc/opencv-doc/examples CACHE PATH "opencv-doc's examples (cpp/stereo_calib.cpp, data/left01.jpg...)")
if(EXISTS ${GAZE_OPENCV_EXAMPLES}/cpp/stereo_calib.cpp AND EXISTS ${GAZE_OPENCV_EXAMPLES}/data/stereo_calib.xml)
  # OpenCV's sample as it ships: its warnings are not ours (-w).
  add_executable(opencv_stereo_calib_sample ${GAZE_OPENCV_EXAMPLES}/cpp/stereo_calib.cpp)
  target_compile_options(opencv_stereo_calib_sample PRIVATE -w)
  target_include_directories(opencv_stereo_calib_sample SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(opencv_stereo_calib_sample PRIVATE opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs opencv_highgui)

  add_executable(gaze_calibrate_test gaze_calibrate_test.cpp)
  target_include_directories(gaze_calibrate_test SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(gaze_calibrate_test PRIVATE gaze_core opencv_core opencv_imgcodecs opencv_imgproc opencv_calib3d GTest::gtest_main)
  target_compile_definitions(gaze_calibrate_test PRIVATE
    GAZE_CALIBRATE="$<TARGET_FILE:gaze_calibrate>"
    OPENCV_STEREO_CALIB_SAMPLE="$<TARGET_FILE:opencv_stereo_calib_sample>"
    OPENCV_DATA="${GAZE_OPENCV_EXAMPLES}/data")
  add_dependencies(gaze_calibrate_test gaze_calibrate opencv_stereo_calib_sample)
  gtest_discover_tests(gaze_calibrate_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                       DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
else()
  # Not skipped in silence: the test of the calibration tool needs the data.
  add_test(NAME GazeCalibrate.OpenCvDocIsInstalled
           COMMAND sh -c "echo 'opencv-doc is not installed (${GAZE_OPENCV_EXAMPLES}): run scripts/install-deps.sh'; exit 1")
endif()
