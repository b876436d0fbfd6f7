# patrol_dataset: the on-disk dataset of raw scans (docs/dataset-format.md).
add_library(patrol_dataset dataset.cpp sweep_file.cpp)
target_include_directories(patrol_dataset PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_dataset
  PUBLIC patrol_core
  PRIVATE opencv_imgcodecs nlohmann_json::nlohmann_json Boost::headers patrol_warnings)
