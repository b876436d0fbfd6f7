#pragma once

namespace patrol {

/// The time base every device stamps its data with. Real devices run on the steady
/// clock; the simulation runs on simulated time, which only advances when somebody waits,
/// so a simulated stop takes milliseconds of wall time and is exactly reproducible.
class Clock {
 public:
  virtual ~Clock() = default;
  /// Seconds since an arbitrary epoch fixed for the clock's lifetime.
  virtual double now_s() const = 0;
  /// Returns once now_s() >= t_s (at once when t_s is already past).
  virtual void sleep_until(double t_s) = 0;
  void sleep_for(double dt_s) { sleep_until(now_s() + dt_s); }
};

/// std::chrono::steady_clock, in seconds since the clock object was made.
class SteadyClock final : public Clock {
 public:
  SteadyClock();
  double now_s() const override;
  void sleep_until(double t_s) override;

 private:
  long long epoch_ns_;
};

/// Simulated time: starts at `start_s` and jumps forward on sleep_until. Not
/// thread-safe: the simulated devices and the code driving them share one thread.
class SimClock final : public Clock {
 public:
  explicit SimClock(double start_s = 0.0) : now_s_(start_s) {}
  double now_s() const override { return now_s_; }
  void sleep_until(double t_s) override {
    if (t_s > now_s_) now_s_ = t_s;
  }

 private:
  double now_s_;
};

}  // namespace patrol
