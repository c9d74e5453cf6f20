# DDS Security (docs/SECURITY.md): the PKI is made at test time into the
# build tree (the fixture security_pki: deploy/security/make-pki.sh and the
# attackers' credentials), never committed. Then the four services with
# identities, the launcher's --secure, and attackers that must get nothing
# applied (tests/security_attacker.cpp), and goals that only the application identity may send. DDS domains 71-76; RUN_SERIAL:
# timing is part of what is judged.
find_package(SQLite3 REQUIRED)
set(GAZE_PKI_DIR ${PROJECT_BINARY_DIR}/security-pki)

add_executable(security_attacker security_attacker.cpp)
target_link_libraries(security_attacker PRIVATE gaze_dds CLI11::CLI11)
target_compile_definitions(security_attacker PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(security_test security_test.cpp)
target_link_libraries(security_test PRIVATE gaze_dds gaze_simulator GTest::gtest_main SQLite::SQLite3 nlohmann_json::nlohmann_json)
target_compile_definitions(security_test PRIVATE GAZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAZE_BINARY_DIR="${PROJECT_BINARY_DIR}"
  GAZE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}" GAZE_PKI_DIR="${GAZE_PKI_DIR}"
  SERVO_GATEWAY="$<TARGET_FILE:servo_gateway>" GAZE_CONTROLLER="$<TARGET_FILE:gaze_controller>"
  VISION_GATEWAY="$<TARGET_FILE:vision_gateway>" GAZE_MONITOR="$<TARGET_FILE:gaze_monitor>"
  SECURITY_ATTACKER="$<TARGET_FILE:security_attacker>" GAZECTL="$<TARGET_FILE:gazectl>")
add_dependencies(security_test servo_gateway gaze_controller vision_gateway gaze_monitor gaze_sim security_attacker gazectl)

add_test(NAME security_pki
  COMMAND /bin/sh -c "'${PROJECT_SOURCE_DIR}/deploy/security/make-pki.sh' '${GAZE_PKI_DIR}' --force && \
'${PROJECT_SOURCE_DIR}/deploy/security/make-test-attackers.sh' '${GAZE_PKI_DIR}' '${GAZE_PKI_DIR}/attackers'")
set_tests_properties(security_pki PROPERTIES FIXTURES_SETUP gaze_security_pki TIMEOUT 60)
gtest_discover_tests(security_test TEST_PREFIX "security." WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 400 RUN_SERIAL TRUE FIXTURES_REQUIRED gaze_security_pki)  # three tries (stall_budget.hpp)
