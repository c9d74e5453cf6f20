# The fuzz harness of the vision UDP parser and the UDP flood of the gateway
# (docs/FUZZING.md). Only in the sanitizer tree: the top-level project
# configured a second time with clang++ and -DGAZE_FUZZ=ON -DGAZE_SANITIZE=ON,
# which scripts/run-fuzz.sh does in build-sanitize/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GAZE_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++, got ${CMAKE_CXX_COMPILER_ID}")
endif()
if(NOT GAZE_SANITIZE)
  message(WARNING "GAZE_FUZZ without GAZE_SANITIZE: the gateway of the flood test is not sanitized")
endif()
find_package(GTest REQUIRED)
set(_vision_dir ${PROJECT_SOURCE_DIR}/services/vision_gateway)

# libFuzzer harness. wire.cpp is compiled into it (not linked from vision_wire)
# so that it carries libFuzzer's coverage instrumentation; ASan and UBSan come
# from GAZE_SANITIZE and are named here too, for a tree without it.
add_executable(vision_wire_fuzz vision_wire_fuzz.cpp ${_vision_dir}/wire.cpp)
target_include_directories(vision_wire_fuzz PRIVATE ${_vision_dir})
target_link_libraries(vision_wire_fuzz PRIVATE gaze_core)
target_compile_options(vision_wire_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
target_link_options(vision_wire_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)

# Writes the seed corpus (vision_wire_seeds DIR).
add_executable(vision_wire_seeds vision_wire_seeds.cpp)
target_link_libraries(vision_wire_seeds PRIVATE vision_wire)

# The flood of the real gateway (this tree's, i.e. sanitized) on DDS domain 76.
add_executable(vision_flood_test vision_flood_test.cpp)
target_include_directories(vision_flood_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(vision_flood_test PRIVATE vision_wire gaze_dds GTest::gtest_main)
target_compile_definitions(vision_flood_test PRIVATE
  GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  VISION_GATEWAY="$<TARGET_FILE:vision_gateway>")
add_dependencies(vision_flood_test vision_gateway)

# The image-decoding harness (image_decode_fuzz.cpp, docs/FUZZING.md "Image
# decoding"): cv::imdecode (Debian's OpenCV, not instrumented) -> the
# detector, whose sources are compiled in (coverage), with the few core
# sources it needs (not the whole gaze_core: a small build on a shared
# machine). image_decode_seeds writes its seed corpus (--write-seeds DIR) and
# is the same regression test as in normal CTest, here under the sanitizers.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs)
find_package(urdfdom REQUIRED)
get_target_property(_eigen_inc Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
set(_core ${PROJECT_SOURCE_DIR}/common/src)
set(_vis ${PROJECT_SOURCE_DIR}/common/vision/src)
set(_image_core ${_core}/stereo_camera.cpp ${_core}/head_model.cpp ${_core}/kinematics.cpp)
set(_image_incs ${PROJECT_SOURCE_DIR}/common/include ${PROJECT_SOURCE_DIR}/common/vision/include
    ${PROJECT_BINARY_DIR}/common/generated ${CMAKE_CURRENT_SOURCE_DIR})
add_executable(image_decode_fuzz image_decode_fuzz.cpp ${_vis}/stereo_detector.cpp ${_vis}/blob_ops.cpp ${_image_core})
add_executable(image_decode_seeds image_decode_seeds.cpp ${_vis}/stereo_detector.cpp ${_vis}/blob_ops.cpp
               ${_vis}/stereo_renderer.cpp ${_image_core})
target_link_libraries(image_decode_seeds PRIVATE GTest::gtest)
foreach(_t image_decode_fuzz image_decode_seeds)
  target_include_directories(${_t} PRIVATE ${_image_incs})
  target_include_directories(${_t} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS} ${_eigen_inc})
  target_link_libraries(${_t} PRIVATE Eigen3::Eigen urdfdom::urdfdom_model opencv_core opencv_imgproc opencv_calib3d
                        opencv_imgcodecs)
endforeach()
target_compile_options(image_decode_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
target_link_options(image_decode_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
# The detector's pixel loops without comparison tracing (trace-cmp calls back
# into libFuzzer on every compare of every pixel: measured 100x slower); their
# edges are still counted.
set_source_files_properties(${_vis}/blob_ops.cpp ${_vis}/stereo_detector.cpp TARGET_DIRECTORY image_decode_fuzz
                            PROPERTIES COMPILE_OPTIONS "-fno-sanitize-coverage=trace-cmp")
