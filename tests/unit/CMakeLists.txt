add_subdirectory(core)
add_subdirectory(hardware)
add_subdirectory(storage)
add_subdirectory(daemon)
