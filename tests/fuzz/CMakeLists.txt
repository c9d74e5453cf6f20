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
