# The DDS layer: the IDL types (generated C, compiled once into gaze_msgs) and
# the thin C++ wrapper (gaze_dds). The core (gaze_core) never links these.
find_package(CycloneDDS REQUIRED)
find_package(spdlog REQUIRED)
# sd_notify (Type=notify units, watchdog): Debian libsystemd-dev.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
include(GNUInstallDirs)
idlc_generate(TARGET gaze_msgs_idl FILES ${PROJECT_SOURCE_DIR}/idl/gaze_msgs.idl WARNINGS no-implicit-extensibility)
add_library(gaze_msgs STATIC)
# PRIVATE: the generated .c is compiled here only, not in every consumer.
target_link_libraries(gaze_msgs PRIVATE gaze_msgs_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(gaze_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
# Position-independent: also linked into the shared gaze_client.
set_target_properties(gaze_msgs PROPERTIES LINKER_LANGUAGE C POSITION_INDEPENDENT_CODE ON)

# The ROS 2 message types (idl/ros2/ros2_msgs.idl, rmw_cyclonedds's names and
# layout) of the optional gaze_ros_bridge and its wire test only: no service of
# the control loop links them. NO_TYPE_INFO: like rmw_cyclonedds, no XTypes
# type information in discovery (ROS 2 matches by type name).
idlc_generate(TARGET ros2_msgs_idl FILES ${PROJECT_SOURCE_DIR}/idl/ros2/ros2_msgs.idl NO_TYPE_INFO
              WARNINGS no-implicit-extensibility)
add_library(ros2_msgs STATIC)
target_link_libraries(ros2_msgs PRIVATE ros2_msgs_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(ros2_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(ros2_msgs PROPERTIES LINKER_LANGUAGE C)

# The sources the services' layer and the application SDK share; each library
# adds where the DDS layer's log lines go by default (log_spdlog.cpp: spdlog;
# log_none.cpp: nowhere).
set(GAZE_DDS_CLIENT_SOURCES src/dds.cpp src/net_security.cpp src/convert.cpp src/client.cpp)
# The identity certificate's dates (net_security.cpp): libcrypto, which Cyclone's
# libddsc already links (no new library in the closure). Debian libssl-dev.
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(gaze_dds STATIC ${GAZE_DDS_CLIENT_SOURCES} src/service.cpp src/sd_notify.cpp src/start_check.cpp src/log_spdlog.cpp)
target_include_directories(gaze_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gaze_dds PUBLIC gaze_msgs gaze_core spdlog::spdlog Threads::Threads CLI11::CLI11
                               PRIVATE PkgConfig::LIBSYSTEMD OpenSSL::Crypto)

# The application SDK (README "Write an application", docs/GOALS.md
# "gaze::Client"): gaze::Client as a shared library whose link closure is
# Cyclone DDS and what reading the configuration needs (yaml-cpp, urdfdom);
# its header exposes Eigen only. No spdlog, SQLite, CURL, civetweb, systemd
# (scripts/check-deps.sh checks the built library). Shared: an application
# links one library and the loader finds the rest; the version script exports
# the gaze::Client API only, so the core inside cannot clash with an
# application's own symbols; the Python module links the same library.
file(RELATIVE_PATH _gaze_lib_to_data "/p/${CMAKE_INSTALL_LIBDIR}" "/p/${CMAKE_INSTALL_DATADIR}/gaze")
add_library(gaze_client SHARED ${GAZE_DDS_CLIENT_SOURCES} src/log_none.cpp)
add_library(gaze::client ALIAS gaze_client)
target_include_directories(gaze_client PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/common/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gaze_client PUBLIC Eigen3::Eigen PRIVATE gaze_msgs gaze_core Threads::Threads OpenSSL::Crypto ${CMAKE_DL_LIBS})
target_compile_definitions(gaze_client PRIVATE GAZE_CLIENT_LIB_TO_DATA="${_gaze_lib_to_data}")
target_compile_features(gaze_client INTERFACE cxx_std_17)
set_target_properties(gaze_client PROPERTIES EXPORT_NAME client VERSION ${PROJECT_VERSION}
                      SOVERSION ${PROJECT_VERSION_MAJOR}
                      LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gaze_client.map)
target_link_options(gaze_client PRIVATE "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/gaze_client.map"
                    "LINKER:--no-undefined" "LINKER:--as-needed")

install(TARGETS gaze_client EXPORT gaze_client_targets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES include/gaze/client.hpp ${PROJECT_SOURCE_DIR}/common/include/gaze/goal_types.hpp
              ${PROJECT_SOURCE_DIR}/common/include/gaze/log_sink.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gaze)
set(_gaze_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/gaze_client)
install(EXPORT gaze_client_targets NAMESPACE gaze:: FILE gaze_clientTargets.cmake DESTINATION ${_gaze_cmake_dir})
include(CMakePackageConfigHelpers)
configure_package_config_file(gaze_clientConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/gaze_clientConfig.cmake
                              INSTALL_DESTINATION ${_gaze_cmake_dir})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gaze_clientConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gaze_clientConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/gaze_clientConfigVersion.cmake
        DESTINATION ${_gaze_cmake_dir})
# pkg-config: relocatable (the prefix from the .pc file's own folder).
file(RELATIVE_PATH _gaze_pc_to_prefix "/p/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/p")
string(REGEX REPLACE "/$" "" _gaze_pc_to_prefix "${_gaze_pc_to_prefix}")
configure_file(gaze_client.pc.in ${CMAKE_CURRENT_BINARY_DIR}/gaze_client.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gaze_client.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# The Python client (module `gaze`, README "Write an application"): pybind11
# from Debian (python3-pybind11), over the same shared library.
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG QUIET)
if(pybind11_FOUND AND Python3_FOUND)
  pybind11_add_module(gaze_python python/gaze_module.cpp)
  set_target_properties(gaze_python PROPERTIES OUTPUT_NAME gaze LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
  target_link_libraries(gaze_python PRIVATE gaze_client)
  # Debian's layout (on sys.path for the prefix /usr), whatever the multiarch library folder.
  set(GAZE_PYTHON_INSTALL_DIR "lib/python3/dist-packages" CACHE STRING
      "where cmake --install puts the Python module gaze (relative to the prefix)")
  file(RELATIVE_PATH _gaze_py_to_lib "/p/${GAZE_PYTHON_INSTALL_DIR}" "/p/${CMAKE_INSTALL_LIBDIR}")
  set_target_properties(gaze_python PROPERTIES INSTALL_RPATH "$ORIGIN/${_gaze_py_to_lib}")
  install(TARGETS gaze_python LIBRARY DESTINATION ${GAZE_PYTHON_INSTALL_DIR})
else()
  message(WARNING "pybind11 or the Python headers not found (python3-pybind11, python3-dev: scripts/install-deps.sh): "
                  "no Python client, and the CTest sdk.installed_client is not defined")
endif()
