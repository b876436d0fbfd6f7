#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace patrol {

/// What went wrong with a device; callers react differently to each (retry a timeout,
/// reopen after a disconnect, count and resynchronise on a protocol error, stop on a fault).
enum class DeviceErrorKind {
  kTimeout,       ///< no (complete) answer within the allowed time
  kDisconnected,  ///< the device or its port went away
  kProtocol,      ///< an answer that does not parse, a bad checksum, an unexpected reply
  kFault,         ///< the device reports a fault (bad status, limit hit, refused command)
};

std::string_view to_string(DeviceErrorKind kind);

/// The exception every device interface throws for a failure the device (not the
/// program) caused. what() reads "<device>: <kind>: <message>".
class DeviceError : public std::runtime_error {
 public:
  DeviceError(DeviceErrorKind kind, std::string device, const std::string& message);
  DeviceErrorKind kind() const { return kind_; }
  const std::string& device() const { return device_; }

 private:
  DeviceErrorKind kind_;
  std::string device_;
};

}  // namespace patrol
