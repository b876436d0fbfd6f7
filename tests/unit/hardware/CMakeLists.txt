patrol_unit_test(test_dataset dataset/dataset_test.cpp LIBS patrol_dataset opencv_imgcodecs)
patrol_unit_test(test_sim_geometry sim/geometry_test.cpp LIBS patrol_sim)
patrol_unit_test(test_sim_scene sim/scene_test.cpp LIBS patrol_sim)
patrol_unit_test(test_sim_world sim/world_test.cpp LIBS patrol_sim)
patrol_unit_test(test_stop_acquisition acquisition/stop_acquisition_test.cpp
  LIBS patrol_sim_devices nlohmann_json::nlohmann_json)
