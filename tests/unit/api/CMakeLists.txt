patrol_unit_test(test_api_router router_test.cpp LIBS patrol_api patrol_service)
patrol_unit_test(test_api_server server_test.cpp LIBS patrol_api patrol_service)
patrol_unit_test(test_api_parts target_test.cpp metrics_test.cpp LIBS patrol_api)
