target_sources(patrol_core PRIVATE colour_ndt.cpp ndt_build.cpp ndt_serialisation.cpp)
#boost / crc.hpp for the checksum of the byte format(header - only).
    target_link_libraries(patrol_core PRIVATE Boost::headers)
