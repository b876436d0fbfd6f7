# hardware/: device protocols, drivers and emulators. One sub-folder per device family.
add_subdirectory(sick)
add_subdirectory(ptu)
add_subdirectory(emulators)
