target_sources(patrol_core PRIVATE change_region.cpp cell_clusters.cpp change_detector.cpp
  evidence.cpp evaluation.cpp fusion.cpp report.cpp model_views.cpp)
# The region report is JSON (header-only library, part of the public API).
target_link_libraries(patrol_core PUBLIC nlohmann_json::nlohmann_json)
