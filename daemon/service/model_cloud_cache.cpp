#include "daemon/service/model_cloud_cache.hpp"

#include <cassert>
#include <utility>

namespace patrol::daemon {

std::shared_ptr<const std::string> ModelCloudCache::find(const ModelCloudKey& key) {
  std::lock_guard lock(mutex_);
  const auto it = index_.find(key);
  if (it == index_.end()) {
    ++stats_.misses;
    return nullptr;
  }
  ++stats_.hits;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->ply;
}

void ModelCloudCache::insert(const ModelCloudKey& key, std::shared_ptr<const std::string> ply) {
  assert(ply != nullptr);
  std::lock_guard lock(mutex_);
  if (const auto it = index_.find(key); it != index_.end()) erase(it->second);
  if (ply->size() > params_.max_bytes || params_.max_entries == 0) return;
  stats_.bytes += ply->size();
  lru_.push_front({key, std::move(ply)});
  index_[key] = lru_.begin();
  while (stats_.bytes > params_.max_bytes || lru_.size() > params_.max_entries) {
    erase(std::prev(lru_.end()));
  }
}

void ModelCloudCache::invalidate(std::int64_t model_id) {
  std::lock_guard lock(mutex_);
  for (auto it = lru_.begin(); it != lru_.end();) {
    const auto next = std::next(it);
    if (it->key.model_id == model_id) erase(it);
    it = next;
  }
}

ModelCloudCache::Stats ModelCloudCache::stats() const {
  std::lock_guard lock(mutex_);
  Stats s = stats_;
  s.entries = lru_.size();
  return s;
}

void ModelCloudCache::erase(Lru::iterator it) {
  stats_.bytes -= it->ply->size();
  index_.erase(it->key);
  lru_.erase(it);
}

}  // namespace patrol::daemon
