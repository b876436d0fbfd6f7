# One interface target carries the project's warning flags, so every target of ours
# links it and third-party headers (included as SYSTEM through imported targets) stay quiet.
add_library(patrol_warnings INTERFACE)
target_compile_options(patrol_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wnon-virtual-dtor
  -Wold-style-cast -Woverloaded-virtual -Wdouble-promotion)
if(PATROL_WERROR)
  target_compile_options(patrol_warnings INTERFACE -Werror)
endif()

# patrol_unit_test(NAME source... LIBS lib...): one GoogleTest binary, its tests
# registered one by one with CTest so that ctest -j runs them in parallel.
# SERIAL: tests paced by wall-clock time (the protocol emulators pace their bytes like the
# real devices, and the tests check stamps and timeouts against that pace) run alone, so
# the suite's own parallel load cannot make them miss their timing.
function(patrol_unit_test name)
  cmake_parse_arguments(ARG "SERIAL" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main patrol_warnings)
  target_compile_definitions(${name} PRIVATE
    PATROL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    PATROL_TESTDATA_DIR="${PROJECT_SOURCE_DIR}/../shared/testdata")
  if(ARG_SERIAL)
    gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 30
      PROPERTIES RUN_SERIAL TRUE)
  else()
    gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 30)
  endif()
endfunction()
