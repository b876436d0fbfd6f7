#include "hardware/devices/clock.hpp"

#include <chrono>
#include <thread>

namespace patrol {
namespace {
long long steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

SteadyClock::SteadyClock() : epoch_ns_(steady_ns()) {}

double SteadyClock::now_s() const { return 1e-9 * static_cast<double>(steady_ns() - epoch_ns_); }

void SteadyClock::sleep_until(double t_s) {
  const double dt = t_s - now_s();
  if (dt > 0.0) std::this_thread::sleep_for(std::chrono::duration<double>(dt));
}

}  // namespace patrol
