# Google Benchmark programs: run by hand (see docs/benchmarks.md), never by ctest.
add_executable(bench_registration bench_registration.cpp)
target_link_libraries(bench_registration PRIVATE patrol_core patrol_dataset opencv_imgcodecs
  benchmark::benchmark patrol_warnings)
target_compile_definitions(bench_registration PRIVATE
  PATROL_TESTDATA_DIR="${PROJECT_SOURCE_DIR}/../shared/testdata")
