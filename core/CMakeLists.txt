# patrol_core: the method (paper Sec. III-V), pure and deterministic: no I/O beyond
# parsing streams, no threads of its own, no clocks, no logging. Each sub-folder is one
# idea and adds its sources with target_sources.
add_library(patrol_core)
target_include_directories(patrol_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_core
  PUBLIC Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs opencv_features2d opencv_flann
  PRIVATE patrol_warnings)

add_subdirectory(camera)
add_subdirectory(cloud)
add_subdirectory(colour)
add_subdirectory(ndt)
add_subdirectory(scan)
add_subdirectory(depth)
add_subdirectory(features)
add_subdirectory(registration)
add_subdirectory(serialisation)
add_subdirectory(model)
add_subdirectory(visibility)
add_subdirectory(detection)
