add_subdirectory(webhooks)
add_subdirectory(service)
add_subdirectory(patrold)
add_subdirectory(patrolctl)
