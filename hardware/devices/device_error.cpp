#include "hardware/devices/device_error.hpp"

#include <utility>

namespace patrol {

std::string_view to_string(DeviceErrorKind kind) {
  switch (kind) {
    case DeviceErrorKind::kTimeout:
      return "timeout";
    case DeviceErrorKind::kDisconnected:
      return "disconnected";
    case DeviceErrorKind::kProtocol:
      return "protocol error";
    case DeviceErrorKind::kFault:
      return "device fault";
  }
  return "unknown";
}

DeviceError::DeviceError(DeviceErrorKind kind, std::string device, const std::string& message)
    : std::runtime_error(device + ": " + std::string(to_string(kind)) + ": " + message),
      kind_(kind),
      device_(std::move(device)) {}

}  // namespace patrol
