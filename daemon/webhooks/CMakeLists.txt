# patrol_webhooks: signed alarm deliveries from the storage outbox (Standard Webhooks).
find_package(OpenSSL REQUIRED)
add_library(patrol_webhooks signature.cpp destination_policy.cpp dispatcher.cpp)
target_include_directories(patrol_webhooks PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(patrol_webhooks
  PUBLIC patrol_storage Boost::headers OpenSSL::SSL OpenSSL::Crypto Threads::Threads
  PRIVATE patrol_warnings)
# GCC 12 reports Asio's coroutine frame allocator as mismatched new/delete (a false
# positive: the frame's operator new and delete are a matching pair in
# awaitable_frame_base); silenced only where coroutines are used.
target_compile_options(patrol_webhooks PRIVATE -Wno-mismatched-new-delete)
