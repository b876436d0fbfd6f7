# patrol_ptu: the FLIR / Directed Perception pan-tilt ASCII protocol, pure.
add_library(patrol_ptu ptu_protocol.cpp)
target_include_directories(patrol_ptu PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_ptu PRIVATE patrol_warnings)
