# The application SDK's examples (README "Write an application"), built
# against an installed gaze prefix, never the project's build tree:
#   cmake --install build --prefix /opt/gaze
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=/opt/gaze && cmake --build build-examples
# CI: tests/sdk_install_test.sh (CTest sdk.install_and_examples).
cmake_minimum_required(VERSION 3.16)
project(gaze_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(gaze_client 0.1 CONFIG REQUIRED)
add_executable(look_around look_around.cpp)
target_link_libraries(look_around PRIVATE gaze::client)
target_compile_options(look_around PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror)
