add_executable(patrolctl main.cpp cli.cpp cloud_commands.cpp dataset_commands.cpp db_commands.cpp
  emulate_commands.cpp model_commands.cpp scan_commands.cpp token_commands.cpp
  detect_commands.cpp patrol_run.cpp model_source.cpp)
target_include_directories(patrolctl PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(patrolctl PRIVATE patrol_dataset patrol_storage patrol_api patrol_core
  patrol_emulators Boost::program_options nlohmann_json::nlohmann_json opencv_imgproc
  opencv_imgcodecs patrol_warnings)
if(TARGET patrol_sim_devices)
  target_sources(patrolctl PRIVATE sim_commands.cpp eval_commands.cpp)
  target_link_libraries(patrolctl PRIVATE patrol_sim_devices patrol_hardware opencv_imgcodecs)
else()
  target_sources(patrolctl PRIVATE sim_unavailable.cpp)
endif()
# GCC 12 reports a "potential null pointer dereference" inside Boost.Program_options'
# typed_value<std::string>::notify (libstdc++ basic_string inlined at -O2), a false
# positive in third-party code that no change of ours avoids; only this tool is exempt.
# (Source-file options come after the target's, so they win over patrol_warnings.)
get_target_property(patrolctl_sources patrolctl SOURCES)
set_source_files_properties(${patrolctl_sources} PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
install(TARGETS patrolctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
