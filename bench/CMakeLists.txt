# Google Benchmark programs: run by hand (see docs/benchmarks.md), never by ctest.

add_executable(bench_registration bench_registration.cpp)
target_link_libraries(bench_registration PRIVATE patrol_core patrol_dataset opencv_imgcodecs
  benchmark::benchmark patrol_warnings)
target_compile_definitions(bench_registration PRIVATE
  PATROL_TESTDATA_DIR="${PROJECT_SOURCE_DIR}/../shared/testdata")

add_executable(bench_storage bench_storage.cpp)
target_link_libraries(bench_storage PRIVATE patrol_storage benchmark::benchmark patrol_warnings)

# bench_ndt: Colour 3D-NDT build/query throughput (docs/ndt.md). PCL is an optional peer
# (scripts/install-deps.sh pcl); without it the Pcl* cases are simply absent.
add_executable(bench_ndt bench_ndt.cpp)
target_link_libraries(bench_ndt PRIVATE patrol_core benchmark::benchmark Threads::Threads
  patrol_warnings)
find_package(PCL 1.10 QUIET COMPONENTS common filters)
if(PCL_FOUND)
  target_compile_definitions(bench_ndt PRIVATE PATROL_HAVE_PCL)
  target_include_directories(bench_ndt SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(bench_ndt PRIVATE ${PCL_LIBRARIES})
  message(STATUS "bench_ndt: PCL ${PCL_VERSION} found, Pcl* peer cases enabled")
else()
  message(STATUS "bench_ndt: PCL not found, peer cases disabled")
endif()

# Evaluation driver (plain main): colourise's occlusion test against simulated ground truth.
add_executable(colourise_visibility colourise_visibility.cpp)
target_link_libraries(colourise_visibility PRIVATE patrol_sim_devices patrol_warnings)

add_executable(sim_preview sim_preview.cpp)
target_link_libraries(sim_preview PRIVATE patrol_sim opencv_imgcodecs patrol_warnings)

add_executable(sim_scene_check sim_scene_check.cpp)
target_link_libraries(sim_scene_check PRIVATE patrol_sim opencv_features2d opencv_imgcodecs
  patrol_warnings)

# bench_detection: visibility map build cost and bytes, detection of one scan
# (docs/visibility.md, docs/detection.md).
add_executable(bench_detection bench_detection.cpp)
target_link_libraries(bench_detection PRIVATE patrol_core benchmark::benchmark patrol_warnings)

# drivers_vs_sim: one stop through the real drivers on the protocol emulators against the
# simulated devices (docs/acquisition.md).
add_executable(drivers_vs_sim drivers_vs_sim.cpp)
target_link_libraries(drivers_vs_sim PRIVATE patrol_sim_devices patrol_drivers patrol_emulators
  opencv_imgcodecs patrol_warnings)
