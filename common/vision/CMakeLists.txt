# The vision side's image processing (docs/VISION.md), the only code that
# links OpenCV (Debian's libopencv-dev): linked by vision_gateway, its tools
# (gaze_calibrate, gaze_locate) and their tests; never by gaze_core, the
# controller, the servo gateway, the monitor or gazectl (scripts/check-deps.sh).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs videoio)
