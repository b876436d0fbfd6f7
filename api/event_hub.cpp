#include "api/event_hub.hpp"

#include <algorithm>

namespace patrol::api {

bool EventHub::join(const std::shared_ptr<EventSubscriber>& client, std::size_t max_clients) {
  std::lock_guard lock(mutex_);
  std::erase_if(clients_, [](const auto& w) { return w.expired(); });
  if (clients_.size() >= max_clients) return false;
  clients_.push_back(client);
  return true;
}

void EventHub::leave(const EventSubscriber* client) {
  std::lock_guard lock(mutex_);
  std::erase_if(clients_, [client](const auto& w) {
    const auto s = w.lock();
    return !s || s.get() == client;
  });
}

std::vector<std::shared_ptr<EventSubscriber>> EventHub::snapshot() {
  std::lock_guard lock(mutex_);
  std::vector<std::shared_ptr<EventSubscriber>> out;
  for (const auto& w : clients_) {
    if (auto s = w.lock()) out.push_back(std::move(s));
  }
  return out;
}

void EventHub::wake_all() {
  for (const auto& c : snapshot()) c->wake();
}

void EventHub::close_all() {
  for (const auto& c : snapshot()) c->close_going_away();
}

std::size_t EventHub::size() {
  std::lock_guard lock(mutex_);
  std::erase_if(clients_, [](const auto& w) { return w.expired(); });
  return clients_.size();
}

}  // namespace patrol::api
