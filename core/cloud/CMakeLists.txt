target_sources(patrol_core PRIVATE point_cloud.cpp ply.cpp transform.cpp voxel_filter.cpp)
