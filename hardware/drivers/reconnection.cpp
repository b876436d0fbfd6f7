#include "hardware/drivers/reconnection.hpp"

#include <utility>

#include "hardware/devices/device_error.hpp"

namespace patrol::drivers {

Reconnection::Reconnection(std::string device, double initial_s, double max_s)
    : device_(std::move(device)), backoff_(initial_s, max_s) {}

void Reconnection::opening() { connected_ = true; }

void Reconnection::opened() {
  backoff_.reset();
  if (ever_connected_) ++reconnects_;
  ever_connected_ = true;
}

void Reconnection::open_failed() { connected_ = false; }

void Reconnection::lost(const std::string& why) {
  if (connected_) ++disconnects_;
  connected_ = false;
  last_error_ = why;
}

void Reconnection::require(const char* what, Clock& clock, const std::function<void()>& connect) {
  if (connected_) return;
  const double now = clock.now_s();
  if (!backoff_.ready(now)) {
    throw DeviceError(
        DeviceErrorKind::kDisconnected, device_,
        std::string(what) + ": device absent (" + last_error_ + ")" + backoff_.wait_text(now));
  }
  try {
    connect();
  } catch (const DeviceError& e) {
    backoff_.failed(clock.now_s());
    ++reconnect_failures_;
    last_error_ = e.what();
    throw;
  }
}

bool Reconnection::ensure(Clock& clock, const std::function<void()>& connect) {
  try {
    require("reconnect", clock, connect);
  } catch (const DeviceError&) {
    return false;
  }
  return connected_;
}

}  // namespace patrol::drivers
