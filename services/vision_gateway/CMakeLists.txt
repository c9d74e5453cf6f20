# vision_gateway: target observations from UDP, the simulated camera or a
# recorded log onto gaze/target_observation (and gaze/target_truth in sim).
find_package(spdlog REQUIRED)

# The two file formats (UDP datagram v1 and v2, replay CSV log): pure code, no DDS,
# no logging, so that a fuzz harness can link it alone (with the core, whose
# gaze::check_target_position is the one rule for target positions).
add_library(vision_wire STATIC wire.cpp replay_log.cpp)
target_include_directories(vision_wire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(vision_wire PUBLIC gaze_core)

# The sources (UDP socket, sim camera, replay) without DDS; the simulated
# camera is the simulator's (gaze_simulator).
add_library(vision_sources STATIC sources.cpp joint_history.cpp)
target_link_libraries(vision_sources PUBLIC vision_wire gaze_core gaze_simulator spdlog::spdlog)

# The stereo front end's sources and pipeline (docs/VISION.md): cameras, video
# files and folders (OpenCV videoio, imgcodecs), the rendered camera, the
# detector and triangulation into B. No DDS.
add_library(vision_stereo STATIC frame_sources.cpp stereo_pipeline.cpp)
target_link_libraries(vision_stereo PUBLIC vision_sources gaze_vision gaze_vision_render opencv_videoio opencv_imgcodecs)

add_executable(vision_gateway main.cpp gateway.cpp gateway_stereo.cpp)
target_link_libraries(vision_gateway PRIVATE vision_stereo gaze_dds CLI11::CLI11)

# Stand-in for the image-processing computer (manual tests, docs/WIRE_FORMATS.md).
add_executable(vision_udp_send udp_send.cpp)
target_link_libraries(vision_udp_send PRIVATE vision_wire CLI11::CLI11)
install(TARGETS vision_gateway vision_udp_send RUNTIME DESTINATION bin)
