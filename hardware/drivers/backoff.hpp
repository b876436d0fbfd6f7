#pragma once

#include <algorithm>
#include <cstdio>
#include <string>

namespace patrol::drivers {

/// When to try reopening a device that went away: the first attempt at once, then after
/// waits that double from `initial_s` up to `max_s`, so an unplugged device costs a few
/// failed opens per minute, not a busy loop, and a device plugged back in is found fast.
class Backoff {
 public:
  Backoff(double initial_s, double max_s) : initial_s_(initial_s), max_s_(max_s) {}

  /// True when an attempt may be made at time `now_s`.
  bool ready(double now_s) const { return now_s >= next_s_; }
  /// Records a failed attempt at `now_s`.
  void failed(double now_s) {
    wait_s_ = wait_s_ <= 0.0 ? initial_s_ : std::min(2.0 * wait_s_, max_s_);
    next_s_ = now_s + wait_s_;
    ++failures_;
  }
  /// Records success: the next failure starts the schedule from the beginning.
  void reset() {
    wait_s_ = 0.0;
    next_s_ = 0.0;
    failures_ = 0;
  }
  double next_attempt_s() const { return next_s_; }
  /// "; next reopening in 1.6 s", for the error a caller gets while waiting.
  std::string wait_text(double now_s) const {
    char text[64];
    std::snprintf(text, sizeof text, "; next reopening in %.1f s", next_s_ - now_s);
    return text;
  }
  int failures() const { return failures_; }

 private:
  double initial_s_;
  double max_s_;
  double wait_s_ = 0.0;
  double next_s_ = 0.0;
  int failures_ = 0;
};

}  // namespace patrol::drivers
