# hardware/: device interfaces and drivers; sim/ is the simulated world (the default hardware).
add_subdirectory(sim)
