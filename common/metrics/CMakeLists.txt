# Run metrics: the summaries of a run from its per-cycle records, one code for
# the simulator (gaze_simulator) and the monitor's report (gaze_monitor).
add_library(gaze_metrics STATIC src/run_metrics.cpp)
target_include_directories(gaze_metrics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gaze_metrics PUBLIC gaze_core PRIVATE nlohmann_json::nlohmann_json)
