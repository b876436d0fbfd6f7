target_sources(patrol_core PRIVATE matching.cpp rigid_fit.cpp similarity_index.cpp
  registration.cpp)
