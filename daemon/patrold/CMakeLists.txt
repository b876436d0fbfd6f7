add_executable(patrold main.cpp)
target_compile_definitions(patrold PRIVATE PATROL_VERSION="${PROJECT_VERSION}")
target_link_libraries(patrold PRIVATE patrol_service Boost::program_options patrol_warnings)
# Boost.Program_options' typed_value<std::string>::notify trips GCC 12's null-dereference
# analysis at -O2 (see daemon/patrolctl/CMakeLists.txt).
target_compile_options(patrold PRIVATE -Wno-null-dereference)
install(TARGETS patrold RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
