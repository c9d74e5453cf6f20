# gaze_monitor: recording (SQLite), Prometheus exporter, live status, report.
find_package(SQLite3 REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)

add_executable(gaze_monitor
  main.cpp
  monitor.cpp
  cycle_join.cpp
  recorder.cpp
  metrics.cpp
  report.cpp
  sqlite.cpp)
target_link_libraries(gaze_monitor PRIVATE
  gaze_dds
  CLI11::CLI11
  SQLite::SQLite3
  prometheus-cpp::pull
  nlohmann_json::nlohmann_json)
# The repository (default config, plot script) is found through the source dir.
target_compile_definitions(gaze_monitor PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
install(TARGETS gaze_monitor RUNTIME DESTINATION bin)
