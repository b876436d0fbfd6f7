# patrol_sick: the SICK LMS 200 telegram protocol, pure (no I/O, no clocks), so the
# driver, the emulator and the fuzz targets share one byte-exact codec.
add_library(patrol_sick
  lms200_telegram.cpp
  lms200_reply.cpp
  lms200_interlace.cpp)
target_include_directories(patrol_sick PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_sick PRIVATE patrol_warnings)
