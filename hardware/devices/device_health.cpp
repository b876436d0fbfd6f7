#include "hardware/devices/device_health.hpp"

#include <cstdio>
#include <utility>

namespace patrol {

DeviceHealth::DeviceHealth(std::string device, DeviceHealthParams params)
    : device_(std::move(device)), params_(params) {}

std::optional<DeviceHealthEvent> DeviceHealth::failed(const DeviceError& error, double now_s) {
  ++counters_.failures;
  if (down_) return std::nullopt;
  const bool transient =
      error.kind() == DeviceErrorKind::kTimeout || error.kind() == DeviceErrorKind::kProtocol;
  if (transient && ++transient_in_a_row_ < params_.transient_failures_for_fault) {
    return std::nullopt;
  }
  down_ = true;
  down_since_s_ = now_s;
  transient_in_a_row_ = 0;
  ++counters_.faults;
  DeviceHealthEvent e;
  e.kind = DeviceHealthEvent::Kind::kFault;
  e.device = device_;
  e.error = error.kind();
  e.message = error.what();
  e.stamp_s = now_s;
  return e;
}

std::optional<DeviceHealthEvent> DeviceHealth::succeeded(double now_s) {
  transient_in_a_row_ = 0;
  if (!down_) return std::nullopt;
  down_ = false;
  ++counters_.recoveries;
  DeviceHealthEvent e;
  e.kind = DeviceHealthEvent::Kind::kRecovered;
  e.device = device_;
  e.stamp_s = now_s;
  e.down_for_s = now_s - down_since_s_;
  char text[64];
  std::snprintf(text, sizeof text, "back after %.1f s", e.down_for_s);
  e.message = text;
  return e;
}

}  // namespace patrol
