# The vision side's image processing (docs/VISION.md), the only code that
# links OpenCV (Debian's libopencv-dev): linked by vision_gateway, its tools
# (gaze_calibrate, gaze_locate) and their tests; never by gaze_core, the
# controller, the servo gateway, the monitor or gazectl (scripts/check-deps.sh).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs videoio)

# gaze_vision: the stereo colour detector (HSV segmentation, blobs, epipolar
# pairing, triangulation with covariance; docs/VISION.md "The stereo colour detector").
add_library(gaze_vision STATIC
  src/stereo_detector.cpp
  src/blob_ops.cpp
)
target_include_directories(gaze_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(gaze_vision SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(gaze_vision PUBLIC gaze_core opencv_core opencv_imgproc opencv_calib3d)
# The pixel loops are written for the vectorizer, which GCC runs fully at -O3
# only (measured: threshold 6x, erode/dilate 9x faster than at -O2).
set_source_files_properties(src/blob_ops.cpp PROPERTIES COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")

# gaze_vision_render: the simulated stereo camera (StereoRenderer: the wall
# texture through each camera's homography, ray-cast balls through the lens
# distortion, motion blur, pixel noise), for the vision gateway's `render`
# source and the tests (docs/VISION.md "The rendered camera").
add_library(gaze_vision_render STATIC src/stereo_renderer.cpp)
target_include_directories(gaze_vision_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(gaze_vision_render SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(gaze_vision_render PUBLIC gaze_core opencv_core opencv_imgproc)
