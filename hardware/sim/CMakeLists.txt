# patrol_sim: the simulated world (scene file, ray casting, camera rendering, ground truth)
# that the simulated devices of hardware/ sample. Deterministic given the scene and seeds.
add_library(patrol_sim
  geometry.cpp
  texture.cpp
  scene.cpp
  world.cpp
  ground_truth.cpp)
target_include_directories(patrol_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_sim
  PUBLIC patrol_core Eigen3::Eigen opencv_core opencv_imgproc nlohmann_json::nlohmann_json
  PRIVATE patrol_warnings)

# The scenes the daemon's simulated default runs on (daemon/service/config.hpp).
install(DIRECTORY scenes/ DESTINATION ${CMAKE_INSTALL_DATADIR}/patrold/scenes)
