target_sources(patrol_core PRIVATE scan_features.cpp)
