# patrol_service: what patrold is made of (configuration, job pool, operations, systemd
# notification, logging, the run loop), as a library so tests drive it without a process.
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(yaml-cpp REQUIRED)
add_library(patrol_service app.cpp config.cpp job_pool.cpp logging.cpp operations.cpp
  model_cloud_cache.cpp pipeline.cpp sim_hardware.cpp device_hardware.cpp systemd_notify.cpp)
target_include_directories(patrol_service PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(patrol_service PRIVATE PATROL_VERSION="${PROJECT_VERSION}"
  PATROL_INSTALLED_WEB_ROOT="${CMAKE_INSTALL_FULL_DATADIR}/patrold/web"
  PATROL_BUILD_WEB_ROOT="${PATROL_WEB_DIR}"
  PATROL_INSTALLED_SCENE="${CMAKE_INSTALL_FULL_DATADIR}/patrold/scenes/paper_lab.json"
  PATROL_SOURCE_SCENE="${PROJECT_SOURCE_DIR}/hardware/sim/scenes/paper_lab.json")
target_link_libraries(patrol_service
  PUBLIC patrol_api patrol_webhooks patrol_storage patrol_sim_devices patrol_hardware patrol_drivers
         patrol_dataset patrol_core
         yaml-cpp
  PRIVATE opencv_imgcodecs PkgConfig::LIBSYSTEMD patrol_warnings)
target_compile_options(patrol_service PRIVATE -Wno-mismatched-new-delete)
