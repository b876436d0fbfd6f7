# Integration tests: the real patrold and patrolctl binaries, driven as a client would.
patrol_unit_test(test_patrold_integration patrold_test.cpp LIBS patrol_storage patrol_webhooks)
target_compile_definitions(test_patrold_integration PRIVATE
  PATROLD_BINARY="$<TARGET_FILE:patrold>" PATROLCTL_BINARY="$<TARGET_FILE:patrolctl>")
add_dependencies(test_patrold_integration patrold patrolctl)
target_compile_options(test_patrold_integration PRIVATE -Wno-mismatched-new-delete)
