# The libFuzzer targets need clang; the main build uses g++, so one CTest entry runs a
# script that builds them with clang++ and fuzzes each for a bounded time (label "fuzz",
# so `ctest -LE fuzz` skips it).
find_program(PATROL_CLANGXX NAMES clang++-14 clang++)
if(PATROL_CLANGXX)
  add_test(NAME fuzz_protocol_parsers
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-fuzz.sh ${CMAKE_CURRENT_BINARY_DIR} 20)
  set_tests_properties(fuzz_protocol_parsers PROPERTIES
    LABELS fuzz TIMEOUT 300 ENVIRONMENT "CLANGXX=${PATROL_CLANGXX}")
else()
  message(STATUS "clang++ not found: fuzz_protocol_parsers not registered")
endif()
