cmake_minimum_required(VERSION 3.25)
project(gaze_control VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(GAZE_WERROR "Treat warnings as errors (on in CI)" OFF)
option(GAZE_BUILD_TESTS "Build the tests and benchmarks" ON)

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(GAZE_WERROR)
  add_compile_options(-Werror)
endif()

# Sanitizer and fuzz builds: a second tree, never the normal one
# (scripts/run-fuzz.sh: clang++, build-sanitize/; docs/FUZZING.md).
option(GAZE_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GAZE_FUZZ "Build the libFuzzer harness and the UDP flood test of tests/fuzz/ (clang)" OFF)
if(GAZE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()

# Mutation checks (docs/MUTATIONS.md): deliberately broken builds are patches
# (scripts/mutations/*.patch) applied to a scratch copy of the tree by
# scripts/mutation-checks.sh; the product's code holds no hook for them.

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(urdfdom REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(common)
add_subdirectory(services)

if(GAZE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GAZE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# `cmake --install build --prefix /opt/gaze`: executables in bin/, the
# configuration, model and deployment files in share/gaze/ (docs/DEPLOY.md).
install(DIRECTORY config/ DESTINATION share/gaze/config)
install(DIRECTORY deploy/ DESTINATION share/gaze/deploy USE_SOURCE_PERMISSIONS)
install(FILES scripts/plot_recording.py DESTINATION share/gaze/scripts OPTIONAL)
