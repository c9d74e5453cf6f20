# The fuzz campaign of the vision UDP parser and the UDP flood of the
# sanitized vision_gateway (docs/FUZZING.md). scripts/run-fuzz.sh builds its own
# clang tree (build-sanitize/, ASan + UBSan; this build is not touched), fuzzes
# for 60 s, then floods the gateway on DDS domain 76. Alone (RUN_SERIAL): it
# measures rates and uses both cores. `ctest -LE fuzz` leaves it out; a long
# campaign is `scripts/run-fuzz.sh 3600`.
add_test(NAME fuzz.parser_and_flood COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-fuzz.sh 60
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(fuzz.parser_and_flood PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE LABELS fuzz)
