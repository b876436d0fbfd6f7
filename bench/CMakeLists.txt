# Google Benchmark programs: run by hand (see docs/benchmarks.md), never by ctest.
add_executable(bench_registration bench_registration.cpp)
target_link_libraries(bench_registration PRIVATE patrol_core opencv_imgcodecs benchmark::benchmark
  patrol_warnings)
target_compile_definitions(bench_registration PRIVATE
  PATROL_TESTDATA_DIR="${PROJECT_SOURCE_DIR}/../shared/testdata")

# Evaluation driver (plain main): colourise's occlusion test against simulated ground truth.
add_executable(colourise_visibility colourise_visibility.cpp)
target_link_libraries(colourise_visibility PRIVATE patrol_sim_devices patrol_warnings)
