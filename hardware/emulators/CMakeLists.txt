# patrol_emulators: LMS 200 and PTU protocol emulators on pseudo-terminals (plain POSIX:
# openpty from libutil, termios, poll), for driver tests and hardware-less development;
# the LMS emulator can take its ranges from the simulated world (patrol_sim).
add_library(patrol_emulators
  serial_emulator.cpp
  lms200_emulator.cpp
  ptu_emulator.cpp
  powercube_emulator.cpp
  world_ranges.cpp)
target_include_directories(patrol_emulators PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_emulators
  PUBLIC patrol_sick patrol_ptu patrol_powercube patrol_sim Threads::Threads
  PRIVATE util patrol_warnings)
