cmake_minimum_required(VERSION 3.25)
project(patrold VERSION 0.1.0 LANGUAGES CXX)

# Build type is the caller's choice (no forced default); scripts/run-tests.sh picks one.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(PATROL_WERROR "Treat compiler warnings as errors (CI sets this)" OFF)
option(PATROL_BUILD_TESTS "Build the unit and integration tests" ON)
option(PATROL_BUILD_BENCH "Build the Google Benchmark programs in bench/" ON)
option(PATROL_CCACHE "Compile through ccache when it is installed" ON)

# A clean clone rebuilds every object; ccache keeps that to the files that changed since the
# last build on this machine, whichever folder the clone is in (paths hashed relative to the
# source folder, the working directory not hashed).
find_program(PATROL_CCACHE_PROGRAM ccache)
if(PATROL_CCACHE AND PATROL_CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR}
    CCACHE_NOHASHDIR=true ${PATROL_CCACHE_PROGRAM})
endif()

# Every dependency is a Debian 12 package; scripts/install-deps.sh installs them.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d flann)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(SQLite3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBSERIAL REQUIRED IMPORTED_TARGET libserial)
find_package(Threads REQUIRED)

include(GNUInstallDirs)
include(cmake/PatrolWarnings.cmake)

# The staged dashboard (web_static/CMakeLists.txt fills it; patrold built here serves it
# when no installed copy exists).
set(PATROL_WEB_DIR ${CMAKE_BINARY_DIR}/web)

add_subdirectory(core)
add_subdirectory(hardware)
add_subdirectory(storage)
add_subdirectory(api)
add_subdirectory(daemon)
add_subdirectory(systemd)
add_subdirectory(web_static)

if(PATROL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()

if(PATROL_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
