# The vision side's offline tools (docs/VISION.md), OpenCV from Debian's
# libopencv-dev: gaze_calibrate (chessboard image pairs -> stereo calibration
# files, docs/VISION.md "Stereo calibration").
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs)
add_executable(gaze_calibrate gaze_calibrate.cpp)
target_include_directories(gaze_calibrate SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(gaze_calibrate PRIVATE gaze_core CLI11::CLI11 opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs)
install(TARGETS gaze_calibrate RUNTIME DESTINATION bin)

# gaze_locate: the vision gateway's detection and triangulation offline, over
# image folders or videos, to CSV (docs/VISION.md "The offline locator"). vision_stereo gives
# detector_params (the configuration's stereo section) and the detector; no DDS.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgcodecs videoio)
add_executable(gaze_locate gaze_locate.cpp)
target_link_libraries(gaze_locate PRIVATE vision_stereo gaze_core CLI11::CLI11 opencv_core opencv_imgcodecs opencv_videoio)
install(TARGETS gaze_locate RUNTIME DESTINATION bin)
