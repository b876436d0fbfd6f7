add_subdirectory(webhooks)
