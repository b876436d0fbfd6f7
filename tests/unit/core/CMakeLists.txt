patrol_unit_test(test_point_cloud cloud/point_cloud_test.cpp LIBS patrol_core)
patrol_unit_test(test_ply cloud/ply_test.cpp LIBS patrol_core)
patrol_unit_test(test_illumination colour/illumination_test.cpp LIBS patrol_core)
patrol_unit_test(test_pinhole_camera camera/pinhole_camera_test.cpp LIBS patrol_core)
patrol_unit_test(test_ndt_build ndt/ndt_build_test.cpp LIBS patrol_core Threads::Threads)
patrol_unit_test(test_colour_ndt ndt/colour_ndt_test.cpp LIBS patrol_core)
patrol_unit_test(test_ndt_serialisation ndt/ndt_serialisation_test.cpp LIBS patrol_core Boost::headers)
patrol_unit_test(test_ndt_query_reference ndt/ndt_query_reference_test.cpp LIBS patrol_core)
patrol_unit_test(test_depth_interpolation depth/depth_interpolation_test.cpp LIBS patrol_core)
patrol_unit_test(test_rigid_fit registration/rigid_fit_test.cpp LIBS patrol_core)
patrol_unit_test(test_matching registration/matching_test.cpp LIBS patrol_core)
patrol_unit_test(test_living_room_registration registration/living_room_registration_test.cpp
  LIBS patrol_core opencv_imgcodecs)
patrol_unit_test(test_living_room_depth depth/living_room_depth_test.cpp
  LIBS patrol_core opencv_imgcodecs)
patrol_unit_test(test_registration registration/registration_test.cpp
  LIBS patrol_core opencv_imgcodecs)
patrol_unit_test(test_scan_features features/scan_features_test.cpp
  LIBS patrol_core opencv_imgcodecs)
patrol_unit_test(test_voxel_filter cloud/voxel_filter_test.cpp LIBS patrol_core)
patrol_unit_test(test_model_builder model/model_builder_test.cpp
  LIBS patrol_core opencv_imgcodecs)
patrol_unit_test(test_model_serialisation model/model_serialisation_test.cpp
  LIBS patrol_core opencv_imgcodecs)
patrol_unit_test(test_raw_scan scan/raw_scan_test.cpp LIBS patrol_core)
patrol_unit_test(test_calibration scan/calibration_test.cpp LIBS patrol_core)
patrol_unit_test(test_colourise scan/colourise_test.cpp scan/laser_shadow_test.cpp
  LIBS patrol_core)
patrol_unit_test(test_scan_serialisation scan/scan_serialisation_test.cpp LIBS patrol_core)
patrol_unit_test(test_visibility_map visibility/visibility_map_test.cpp
  visibility/surface_samples_test.cpp visibility/free_space_test.cpp LIBS patrol_core)
patrol_unit_test(test_detection detection/change_detector_test.cpp detection/evaluation_test.cpp
  detection/fusion_test.cpp
  detection/report_test.cpp LIBS patrol_core)
