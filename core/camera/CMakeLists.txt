target_sources(patrol_core PRIVATE pinhole_camera.cpp)
