# patrol_sim_devices: the simulated laser, pan-tilt, camera and odometry behind the
# hardware/devices interfaces, sampling the simulated world (patrol_sim).
add_library(patrol_sim_devices sim_pan_tilt.cpp sim_rig.cpp)
target_include_directories(patrol_sim_devices PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_sim_devices PUBLIC patrol_sim patrol_hardware PRIVATE patrol_warnings)
