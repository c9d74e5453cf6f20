# gaze_monitor: recording (SQLite), Prometheus exporter, live status, report.
find_package(SQLite3 REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)

# The recording and its report, also linked by tests/gaze_monitor_recorder_test.cpp.
add_library(gaze_monitor_recording STATIC recorder.cpp report.cpp sqlite.cpp cycle_join.cpp)
target_include_directories(gaze_monitor_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gaze_monitor_recording PUBLIC gaze_dds SQLite::SQLite3 nlohmann_json::nlohmann_json)

add_executable(gaze_monitor
  main.cpp
  monitor.cpp
  metrics.cpp)
target_link_libraries(gaze_monitor PRIVATE
  gaze_monitor_recording
  gaze_dds
  CLI11::CLI11
  SQLite::SQLite3
  prometheus-cpp::pull
  nlohmann_json::nlohmann_json)
# The repository (default config, plot script) is found through the source dir.
install(TARGETS gaze_monitor RUNTIME DESTINATION bin)
