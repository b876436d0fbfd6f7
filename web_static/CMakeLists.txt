# The dashboard: the files of web_static/ as they are, plus three.js's build output from
# the npm registry (package-lock.json pins the version and its integrity hash), staged into
# one folder, PATROL_WEB_DIR (<build>/web). patrold serves it under /ui/ (api.web_root;
# by default the installed copy, else this build's), the browser tests serve it, and
# `cmake --install` copies it to <datadir>/patrold/web. No third-party file is committed.
option(PATROL_BUILD_WEB "Stage the dashboard, with three.js from the npm registry" ON)
set(PATROL_NPM_DIR ${CMAKE_BINARY_DIR}/web_npm CACHE INTERNAL "node_modules of the dashboard")
set(PATROL_WEB_STAGED OFF CACHE INTERNAL "")
if(NOT PATROL_BUILD_WEB)
  return()
endif()
find_program(PATROL_NPM npm)
if(NOT PATROL_NPM)
  message(WARNING "npm not found: the dashboard is not staged and the browser tests are "
                  "skipped (scripts/install-deps.sh installs Node.js and npm)")
  return()
endif()
set(PATROL_WEB_STAGED ON CACHE INTERNAL "")

file(MAKE_DIRECTORY ${PATROL_NPM_DIR})
set(installed ${PATROL_NPM_DIR}/node_modules/.package-lock.json)
add_custom_command(
  OUTPUT ${installed}
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/package.json
          ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json ${PATROL_NPM_DIR}
  # ci: exactly the lock file's versions, checked against its integrity hashes.
  COMMAND ${PATROL_NPM} ci --no-audit --no-fund --loglevel=error
  WORKING_DIRECTORY ${PATROL_NPM_DIR}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
  COMMENT "npm ci: three.js and playwright-core as package-lock.json pins them"
  VERBATIM)

file(GLOB_RECURSE web_files CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/*.html ${CMAKE_CURRENT_SOURCE_DIR}/*.css
     ${CMAKE_CURRENT_SOURCE_DIR}/js/*.js ${CMAKE_CURRENT_SOURCE_DIR}/*.svg)
set(stamp ${CMAKE_CURRENT_BINARY_DIR}/web.stamp)
add_custom_command(
  OUTPUT ${stamp}
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR} -DNODE_MODULES=${PATROL_NPM_DIR}/node_modules
          -DOUT=${PATROL_WEB_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/stage.cmake
  COMMAND ${CMAKE_COMMAND} -E touch ${stamp}
  DEPENDS ${web_files} ${installed} ${CMAKE_CURRENT_SOURCE_DIR}/stage.cmake
  COMMENT "Staging the dashboard in ${PATROL_WEB_DIR}"
  VERBATIM)
add_custom_target(patrol_web ALL DEPENDS ${stamp})

install(DIRECTORY ${PATROL_WEB_DIR}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/patrold/web)
