# hardware/: device interfaces, drivers and emulators; sim/ is the simulated world (the
# default hardware). One sub-folder per device family.
# patrol_hardware: device interfaces, the clock abstraction and the acquisition routine
# that drives them (DESIGN.md section 1: hardware -> core).
add_library(patrol_hardware)
target_include_directories(patrol_hardware PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_hardware PUBLIC patrol_core PRIVATE patrol_warnings)
target_sources(patrol_hardware PRIVATE
  devices/clock.cpp devices/device_error.cpp devices/device_health.cpp
  acquisition/stop_acquisition.cpp)

add_subdirectory(dataset)
add_subdirectory(sim)
add_subdirectory(sim/devices)
add_subdirectory(sick)
add_subdirectory(ptu)
add_subdirectory(powercube)
add_subdirectory(emulators)
add_subdirectory(drivers)
