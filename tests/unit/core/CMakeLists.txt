patrol_unit_test(test_point_cloud cloud/point_cloud_test.cpp LIBS patrol_core)
patrol_unit_test(test_ply cloud/ply_test.cpp LIBS patrol_core)
patrol_unit_test(test_illumination colour/illumination_test.cpp LIBS patrol_core)
patrol_unit_test(test_pinhole_camera camera/pinhole_camera_test.cpp LIBS patrol_core)
