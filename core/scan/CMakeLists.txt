target_sources(patrol_core PRIVATE calibration.cpp colourise.cpp raw_scan.cpp scan_serialisation.cpp)
