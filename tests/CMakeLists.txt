find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests of the core (one executable per file), then the paper's
# experiment and the configuration checks. GAZE_SOURCE_DIR lets the tests
# find config/ whatever the working directory. The tests that use the
# simulator (simulated head, trajectories, the closed loop) link it too.
set(_gaze_sim_users inverse_kinematics_test trajectory_test alloc_test egomotion_test
    paper_experiment_test config_test gaze_goals_test quality_test vergence_sim_test)
foreach(_gaze_test
    head_model_test
    kinematics_test
    inverse_kinematics_test
    target_estimator_test
    control_law_test
    gaze_controller_test
    trajectory_test
    servo_limiter_test
    servo_core_test
    servo_node_test
    sole_source_test
    servo_phase_test
    posture_test
    alloc_test
    vergence_test
    egomotion_test
    paper_experiment_test
    config_test
    gaze_goals_test
    quality_test
    vergence_sim_test
    controller_node_test
    target_bank_test
    goal_manager_test
    motion_profile_test
    egomotion_state_test
    goal_checker_test
    urdf_tree_test)
  add_executable(${_gaze_test} ${_gaze_test}.cpp)
  target_link_libraries(${_gaze_test} PRIVATE gaze_core GTest::gtest_main)
  if(_gaze_test IN_LIST _gaze_sim_users)
    target_link_libraries(${_gaze_test} PRIVATE gaze_simulator)
  endif()
  target_compile_definitions(${_gaze_test} PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${_gaze_test} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endforeach()

# docs/CONFIG.md's key tables, generated from the declaration of the keys
# (common/src/config_schema.cpp): scripts/config-doc.sh rewrites them, this
# test fails when they differ.
add_executable(gaze_config_doc config_doc.cpp)
target_link_libraries(gaze_config_doc PRIVATE gaze_core)
add_test(NAME ConfigDoc.TablesMatchTheDeclaration COMMAND gaze_config_doc --root ${PROJECT_SOURCE_DIR} --check)

# gaze_sim run as a separate process.
add_executable(gaze_sim_cli_test gaze_sim_cli_test.cpp)
target_link_libraries(gaze_sim_cli_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(gaze_sim_cli_test PRIVATE GAZE_SIM="$<TARGET_FILE:gaze_sim>" GAZE_VERSION="${PROJECT_VERSION}")
add_dependencies(gaze_sim_cli_test gaze_sim)
gtest_discover_tests(gaze_sim_cli_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)

# Cross-check against Orocos KDL (a test) and the control-cycle benchmark
# (not a CTest test: run build/bin/bench_control_cycle by hand, see
# docs/BENCHMARKS.md). scripts/install-deps.sh installs both packages.
find_package(benchmark REQUIRED)
find_package(orocos_kdl REQUIRED)
add_executable(kdl_crosscheck_test kdl_crosscheck_test.cpp)
target_include_directories(kdl_crosscheck_test SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(kdl_crosscheck_test PRIVATE gaze_core GTest::gtest_main ${orocos_kdl_LIBRARIES})
target_compile_definitions(kdl_crosscheck_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(kdl_crosscheck_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)

add_executable(bench_control_cycle bench_control_cycle.cpp)
target_include_directories(bench_control_cycle SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(bench_control_cycle PRIVATE gaze_core benchmark::benchmark ${orocos_kdl_LIBRARIES})
target_compile_definitions(bench_control_cycle PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The shape of the product code (docs/ARCHITECTURE.md): no function over 150
# lines in common/ and services/; every mutation patch still applies to the
# tree (a patch that rots would leave its mutation check unable to run).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME ProductCode.NoFunctionOver150Lines
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check-function-length.py common services
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
add_test(NAME MutationPatches.ApplyToTheTree COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/mutation-checks.sh --check-patches
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})

# Tests of the distributed system (multi-process on the loopback Cyclone
# configuration), one CMake fragment per area.
foreach(_frag deps_tests dds_tests sdk_tests vision_tests calib_tests locate_tests monitor_tests system_tests fault_tests fuzz_tests security_tests netns_tests deploy_tests ros2_tests)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${_frag}.cmake OPTIONAL)
endforeach()

# The stereo colour detector (common/vision, OpenCV; docs/VISION.md "The stereo colour detector"):
# its tests, its allocation check (malloc and operator new counted) and its
# benchmark (not a CTest test: run build/bin/bench_stereo_detector by hand).
foreach(_gaze_test stereo_detector_test stereo_detector_alloc_test)
  add_executable(${_gaze_test} ${_gaze_test}.cpp)
  target_include_directories(${_gaze_test} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${_gaze_test} PRIVATE gaze_vision opencv_calib3d GTest::gtest_main)
  gtest_discover_tests(${_gaze_test} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endforeach()
add_executable(bench_stereo_detector bench_stereo_detector.cpp)
target_include_directories(bench_stereo_detector PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bench_stereo_detector PRIVATE gaze_vision benchmark::benchmark)
