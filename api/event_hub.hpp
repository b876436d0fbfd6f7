#pragma once

#include <atomic>
#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

namespace patrol::api {

/// What the hub needs of a websocket client: a wake-up ("there may be new events in the
/// log") and a close. Both may be called from any thread.
class EventSubscriber {
 public:
  virtual ~EventSubscriber() = default;
  virtual void wake() = 0;
  virtual void close_going_away() = 0;
};

/// The websocket clients of the event stream. The hub carries no events itself: every
/// event is in the storage event log before it is announced, and each client reads the
/// log from its own last sequence number. So a client sees every event once and in
/// order, one that falls behind costs no memory here, and a reconnect with ?since=N is
/// the same code path as live delivery.
class EventHub {
 public:
  /// Registers a client; false when `max_clients` are already connected.
  bool join(const std::shared_ptr<EventSubscriber>& client, std::size_t max_clients);
  void leave(const EventSubscriber* client);
  /// Tells every client that events were committed.
  void wake_all();
  /// Closes every client (shutdown: 1001 going away).
  void close_all();
  std::size_t size();
  /// Clients dropped because they did not read fast enough, since start.
  std::size_t dropped() const { return dropped_.load(); }
  void count_drop() { ++dropped_; }

 private:
  std::vector<std::shared_ptr<EventSubscriber>> snapshot();

  std::mutex mutex_;
  std::vector<std::weak_ptr<EventSubscriber>> clients_;
  std::atomic<std::size_t> dropped_{0};
};

}  // namespace patrol::api
