# patrol_powercube: the Amtec / SCHUNK PowerCube M5 protocol over RS-232, pure
# (docs/protocols.md, "Amtec PowerCube").
add_library(patrol_powercube powercube_protocol.cpp)
target_include_directories(patrol_powercube PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_powercube PRIVATE patrol_warnings)
