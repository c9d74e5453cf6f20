# The DDS layer: the IDL types (generated C, compiled once into gaze_msgs) and
# the thin C++ wrapper (gaze_dds). The core (gaze_core) never links these.
find_package(CycloneDDS REQUIRED)
find_package(spdlog REQUIRED)
# sd_notify (Type=notify units, watchdog): Debian libsystemd-dev.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
idlc_generate(TARGET gaze_msgs_idl FILES ${PROJECT_SOURCE_DIR}/idl/gaze_msgs.idl WARNINGS no-implicit-extensibility)
add_library(gaze_msgs STATIC)
# PRIVATE: the generated .c is compiled here only, not in every consumer.
target_link_libraries(gaze_msgs PRIVATE gaze_msgs_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(gaze_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(gaze_msgs PROPERTIES LINKER_LANGUAGE C)

add_library(gaze_dds STATIC src/dds.cpp src/service.cpp src/goal_convert.cpp src/convert.cpp src/client.cpp src/sd_notify.cpp)
target_include_directories(gaze_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gaze_dds PUBLIC gaze_msgs gaze_core spdlog::spdlog Threads::Threads CLI11::CLI11
                               PRIVATE PkgConfig::LIBSYSTEMD)
