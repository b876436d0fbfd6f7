target_sources(patrol_core PRIVATE illumination.cpp)
