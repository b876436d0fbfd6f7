# systemd-analyze verify and security on the unit, with ExecStart at the built binary.
add_test(NAME systemd_unit
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_unit.sh
          ${PROJECT_SOURCE_DIR}/systemd/patrold.service.in $<TARGET_FILE:patrold> 2.0)
set_tests_properties(systemd_unit PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
