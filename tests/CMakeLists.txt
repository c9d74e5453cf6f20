find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests of the core (one executable per file). GAZE_SOURCE_DIR lets the
# tests find config/ whatever the working directory.
foreach(_gaze_test
    head_model_test
    kinematics_test
    inverse_kinematics_test
    target_estimator_test
    control_law_test
    gaze_controller_test
    trajectory_test
    alloc_test)
  add_executable(${_gaze_test} ${_gaze_test}.cpp)
  target_link_libraries(${_gaze_test} PRIVATE gaze_core GTest::gtest_main)
  target_compile_definitions(${_gaze_test} PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${_gaze_test} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endforeach()

# The paper's experiment and the configuration checks.
foreach(_gaze_test paper_experiment_test config_test)
  add_executable(${_gaze_test} ${_gaze_test}.cpp)
  target_link_libraries(${_gaze_test} PRIVATE gaze_core GTest::gtest_main)
  target_compile_definitions(${_gaze_test} PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${_gaze_test} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endforeach()

# gaze_sim run as a separate process.
add_executable(gaze_sim_cli_test gaze_sim_cli_test.cpp)
target_link_libraries(gaze_sim_cli_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(gaze_sim_cli_test PRIVATE GAZE_SIM="$<TARGET_FILE:gaze_sim>")
add_dependencies(gaze_sim_cli_test gaze_sim)
gtest_discover_tests(gaze_sim_cli_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
