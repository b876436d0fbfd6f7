add_subdirectory(patrolctl)
