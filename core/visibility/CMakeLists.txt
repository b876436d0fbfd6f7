target_sources(patrol_core PRIVATE visibility_map.cpp visibility_serialisation.cpp
  surface_samples.cpp free_space.cpp)
