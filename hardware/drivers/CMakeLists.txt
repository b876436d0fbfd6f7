# patrol_drivers: the real devices behind the hardware/devices interfaces: the SICK LMS 200,
# the FLIR / DP pan-tilt and the Amtec PowerCube over libserial, colour cameras through
# OpenCV VideoCapture. The protocols themselves are pure (patrol_sick, patrol_ptu,
# patrol_powercube); these files only move bytes, keep time and recover from faults.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc videoio)
add_library(patrol_drivers serial_link.cpp reconnection.cpp lms200_driver.cpp ptu_driver.cpp
  powercube_driver.cpp opencv_camera.cpp)
target_include_directories(patrol_drivers PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_drivers PUBLIC patrol_hardware patrol_sick patrol_ptu
  patrol_powercube opencv_core opencv_videoio Threads::Threads
  PRIVATE PkgConfig::LIBSERIAL opencv_imgproc patrol_warnings)
