# gaze_monitor: recording (SQLite), Prometheus exporter, live status, report.
find_package(SQLite3 REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
# The web view's HTTP server: civetweb, the server prometheus-cpp's exporter is built on (libcivetweb-dev).
find_package(civetweb CONFIG REQUIRED)

# The recording and its report, also linked by tests/gaze_monitor_recorder_test.cpp.
add_library(gaze_monitor_recording STATIC recorder.cpp report.cpp sqlite.cpp cycle_join.cpp live_view.cpp)
target_include_directories(gaze_monitor_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The report's tracking figures are the run metrics of the simulator (gaze_metrics).
target_link_libraries(gaze_monitor_recording PUBLIC gaze_dds gaze_metrics SQLite::SQLite3 nlohmann_json::nlohmann_json)

add_executable(gaze_monitor
  main.cpp
  monitor.cpp
  metrics.cpp
  web_server.cpp)
target_link_libraries(gaze_monitor PRIVATE
  gaze_monitor_recording
  gaze_dds
  CLI11::CLI11
  SQLite::SQLite3
  prometheus-cpp::pull
  civetweb::civetweb
  nlohmann_json::nlohmann_json)
# The repository (default config, plot script) is found through the source dir.
install(TARGETS gaze_monitor RUNTIME DESTINATION bin)

# The web view's page and its charting library (uPlot, from npm: the
# package.json and package-lock.json of web/, installed by
# scripts/install-deps.sh with `npm ci`), copied into the build tree
# (build/share/gaze/web, found by the executable beside its bin/) and
# installed. Nothing is downloaded at build or run time.
set(GAZE_WEB_SRC ${CMAKE_CURRENT_SOURCE_DIR}/web)
set(GAZE_WEB_OUT ${PROJECT_BINARY_DIR}/share/gaze/web)
set(GAZE_UPLOT_DIST ${GAZE_WEB_SRC}/node_modules/uplot/dist)
if(NOT EXISTS ${GAZE_UPLOT_DIST}/uPlot.iife.min.js)
  message(WARNING "gaze_monitor web view: ${GAZE_UPLOT_DIST}/uPlot.iife.min.js not found; run "
                  "scripts/install-deps.sh (npm ci --prefix services/gaze_monitor/web), then cmake again. "
                  "gaze_monitor starts without it only with --web off.")
endif()
set(_gaze_web_files ${GAZE_WEB_SRC}/index.html ${GAZE_WEB_SRC}/app.js)
foreach(_f uPlot.iife.min.js uPlot.min.css LICENSE)
  if(EXISTS ${GAZE_UPLOT_DIST}/${_f})
    list(APPEND _gaze_web_files ${GAZE_UPLOT_DIST}/${_f})
  elseif(EXISTS ${GAZE_UPLOT_DIST}/../${_f})
    list(APPEND _gaze_web_files ${GAZE_UPLOT_DIST}/../${_f})
  endif()
endforeach()
set(_gaze_web_outputs)
foreach(_src ${_gaze_web_files})
  get_filename_component(_f ${_src} NAME)
  if(_f STREQUAL "LICENSE")
    set(_f uPlot.LICENSE)  # uPlot's MIT licence, installed beside it
  endif()
  add_custom_command(OUTPUT ${GAZE_WEB_OUT}/${_f}
                     COMMAND ${CMAKE_COMMAND} -E make_directory ${GAZE_WEB_OUT}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${_src} ${GAZE_WEB_OUT}/${_f}
                     DEPENDS ${_src} VERBATIM)
  list(APPEND _gaze_web_outputs ${GAZE_WEB_OUT}/${_f})
endforeach()
add_custom_target(gaze_monitor_web ALL DEPENDS ${_gaze_web_outputs})
add_dependencies(gaze_monitor gaze_monitor_web)
install(DIRECTORY ${GAZE_WEB_OUT}/ DESTINATION share/gaze/web)
