# Google Benchmark programs: run by hand (see docs/benchmarks.md), never by ctest.
add_executable(bench_registration bench_registration.cpp)
target_link_libraries(bench_registration PRIVATE patrol_core opencv_imgcodecs benchmark::benchmark
  patrol_warnings)
target_compile_definitions(bench_registration PRIVATE
  PATROL_TESTDATA_DIR="${PROJECT_SOURCE_DIR}/../shared/testdata")

# Evaluation driver (plain main): colourise's occlusion test against simulated ground truth.
add_executable(colourise_visibility colourise_visibility.cpp)
target_link_libraries(colourise_visibility PRIVATE patrol_sim_devices patrol_warnings)

add_executable(sim_preview sim_preview.cpp)
target_link_libraries(sim_preview PRIVATE patrol_sim opencv_imgcodecs patrol_warnings)

add_executable(sim_scene_check sim_scene_check.cpp)
target_link_libraries(sim_scene_check PRIVATE patrol_sim opencv_features2d opencv_imgcodecs
  patrol_warnings)
