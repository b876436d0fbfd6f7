# patrol_api: the HTTP/1.1 + websocket server (Boost.Beast), its routes and auth.
find_package(OpenSSL REQUIRED)

# The OpenAPI document is written by hand (api/openapi.json) and compiled in, so the
# binary serves exactly the file a test compares with the router.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/openapi.json)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/openapi.json PATROL_OPENAPI_JSON)
configure_file(openapi_document.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/openapi_document.cpp @ONLY)

add_library(patrol_api
  auth.cpp
  event_hub.cpp
  json_input.cpp
  metrics.cpp
  problem.cpp
  router.cpp
  server.cpp
  target.cpp
  routes/alarms.cpp
  routes/jobs.cpp
  routes/pipeline.cpp
  routes/static_files.cpp
  routes/system.cpp
  routes/webhooks.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/openapi_document.cpp
)
target_include_directories(patrol_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_api
  PUBLIC patrol_storage Boost::headers OpenSSL::SSL OpenSSL::Crypto spdlog::spdlog
         nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE patrol_warnings)
