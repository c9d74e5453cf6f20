# The systemd units of deploy/systemd/ (docs/DEPLOY.md, "systemd units"):
# `systemd-analyze verify` and `systemd-analyze security --offline=yes`,
# exposure at most 4.0 for every unit. Offline, no running systemd needed;
# skipped (status 77) where systemd-analyze is missing.
add_test(NAME deploy.systemd_units COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-units.sh 4.0
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy.systemd_units PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77 LABELS deploy)
