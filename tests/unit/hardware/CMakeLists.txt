patrol_unit_test(test_lms200_telegram sick/lms200_telegram_test.cpp LIBS patrol_sick)
patrol_unit_test(test_lms200_reply sick/lms200_reply_test.cpp LIBS patrol_sick)
patrol_unit_test(test_lms200_interlace sick/lms200_interlace_test.cpp LIBS patrol_sick)
patrol_unit_test(test_ptu_protocol ptu/ptu_protocol_test.cpp LIBS patrol_ptu)
patrol_unit_test(test_lms200_emulator emulators/lms200_emulator_test.cpp LIBS patrol_emulators)
patrol_unit_test(test_ptu_emulator emulators/ptu_emulator_test.cpp LIBS patrol_emulators)
patrol_unit_test(test_libserial_pty emulators/libserial_pty_test.cpp
  LIBS patrol_emulators PkgConfig::LIBSERIAL)
patrol_unit_test(test_dataset dataset/dataset_test.cpp LIBS patrol_dataset opencv_imgcodecs)
patrol_unit_test(test_sim_geometry sim/geometry_test.cpp LIBS patrol_sim)
patrol_unit_test(test_sim_scene sim/scene_test.cpp LIBS patrol_sim)
patrol_unit_test(test_sim_world sim/world_test.cpp LIBS patrol_sim)
patrol_unit_test(test_stop_acquisition acquisition/stop_acquisition_test.cpp
  LIBS patrol_sim_devices nlohmann_json::nlohmann_json)
patrol_unit_test(test_sim_pan_tilt sim/devices/sim_pan_tilt_test.cpp LIBS patrol_sim_devices)
patrol_unit_test(test_sim_rig sim/devices/sim_rig_test.cpp
  LIBS patrol_sim_devices nlohmann_json::nlohmann_json)
patrol_unit_test(test_sim_paper_lab sim/paper_lab_test.cpp LIBS patrol_sim)
