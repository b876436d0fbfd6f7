# The unit as installed (ExecStart at the install prefix) and the user it runs as.
set(PATROLD_BINARY ${CMAKE_INSTALL_FULL_SBINDIR}/patrold)
configure_file(patrold.service.in ${CMAKE_CURRENT_BINARY_DIR}/patrold.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/patrold.service DESTINATION lib/systemd/system)
install(FILES patrold.sysusers.conf DESTINATION lib/sysusers.d RENAME patrold.conf)
install(FILES ${PROJECT_SOURCE_DIR}/config/patrold.example.yaml
              ${PROJECT_SOURCE_DIR}/docs/configuration.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR})
