# End-to-end browser tests: Playwright (playwright-core from the npm registry, pinned in
# web_static/package-lock.json) drives Debian's Chromium headless against the real patrold
# on a free loopback port with a temporary state directory, serving the staged dashboard.
# Skipped (exit 77) when Chromium or the staged dashboard is missing, with a message saying so.
add_executable(browser_fixture fixture.cpp)
target_link_libraries(browser_fixture PRIVATE patrol_storage patrol_sim patrol_core patrol_warnings)
target_compile_options(browser_fixture PRIVATE -Wno-mismatched-new-delete)

find_program(PATROL_NODE node)
if(PATROL_NODE)
  # The dashboard's pure modules (PLY reader, colour ramp) in Node, no browser needed.
  add_test(NAME web_modules COMMAND ${PATROL_NODE} --test-reporter=spec
           ${CMAKE_CURRENT_SOURCE_DIR}/ply.test.mjs)
  set_tests_properties(web_modules PROPERTIES TIMEOUT 30)
endif()
if(NOT PATROL_NODE OR NOT PATROL_WEB_STAGED)
  message(STATUS "browser tests: node or the staged dashboard is missing; not registered")
  return()
endif()
set(env
  PATROLD=$<TARGET_FILE:patrold> PATROLCTL=$<TARGET_FILE:patrolctl>
  BROWSER_FIXTURE=$<TARGET_FILE:browser_fixture> PATROL_WEB_DIR=${PATROL_WEB_DIR}
  PATROL_NPM_DIR=${PATROL_NPM_DIR} PATROL_SOURCE_DIR=${PROJECT_SOURCE_DIR}
  PATROL_ARTIFACTS=${CMAKE_CURRENT_BINARY_DIR}/artifacts)
# browser_tour teaches and patrols five stops each in simulation: minutes on 2 cores.
foreach(suite dashboard scene tour)
  add_test(NAME browser_${suite}
    COMMAND ${PATROL_NODE} --test-reporter=spec ${CMAKE_CURRENT_SOURCE_DIR}/${suite}.test.mjs)
  set_tests_properties(browser_${suite} PROPERTIES ENVIRONMENT "${env}" SKIP_RETURN_CODE 77)
endforeach()
set_tests_properties(browser_dashboard PROPERTIES TIMEOUT 240)
set_tests_properties(browser_scene PROPERTIES TIMEOUT 300)
set_tests_properties(browser_tour PROPERTIES TIMEOUT 900)
