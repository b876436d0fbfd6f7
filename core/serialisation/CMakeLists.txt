target_sources(patrol_core PRIVATE byte_io.cpp framed_bytes.cpp geometry_bytes.cpp)
# boost/crc.hpp for the checksum (header-only).
target_link_libraries(patrol_core PRIVATE Boost::headers)
