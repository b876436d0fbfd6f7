add_subdirectory(unit)
add_subdirectory(integration)
add_subdirectory(systemd)
add_subdirectory(fuzz)
