add_subdirectory(webhooks)
add_subdirectory(patrolctl)
