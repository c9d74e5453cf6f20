# The vision side's offline tools (docs/VISION.md), OpenCV from Debian's
# libopencv-dev: gaze_calibrate (chessboard image pairs -> stereo calibration
# files, docs/VISION-calib.md).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs)
add_executable(gaze_calibrate gaze_calibrate.cpp)
target_include_directories(gaze_calibrate SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(gaze_calibrate PRIVATE gaze_core CLI11::CLI11 opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs)
install(TARGETS gaze_calibrate RUNTIME DESTINATION bin)
