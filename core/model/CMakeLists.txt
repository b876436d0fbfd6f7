target_sources(patrol_core PRIVATE reference_model.cpp model_builder.cpp model_serialisation.cpp)
