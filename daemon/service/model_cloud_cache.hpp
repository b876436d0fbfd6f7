#pragma once

// The decimated model clouds GET /api/v1/models/{id}/cloud sends, kept as PLY bytes:
// transforming every reference scan into the model frame and voxel-filtering a model's
// millions of points takes seconds per request, and the dashboard asks for the same one
// or two clouds per model each time an operator switches to it.

#include <cstddef>
#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>

namespace patrol::daemon {

/// What a cloud was made from and how.
struct ModelCloudKey {
  std::int64_t model_id = 0;
  /// Which load of the model (a number the pipeline gives each time it reads a built model
  /// from storage): a rebuilt model is read afresh under a new number, so a cloud of its
  /// previous build is never found for it, even one made while the rebuild finished.
  std::uint64_t model_load = 0;
  double voxel_m = 0.0;        ///< voxel edge of the filter, metres; 0: not filtered
  std::size_t max_points = 0;  ///< cap on the points sent; 0: none
  friend bool operator<(const ModelCloudKey& a, const ModelCloudKey& b) {
    return std::tie(a.model_id, a.model_load, a.voxel_m, a.max_points) <
           std::tie(b.model_id, b.model_load, b.voxel_m, b.max_points);
  }
};

struct ModelCloudCacheParams {
  /// PLY bytes kept in all, bytes: a 300 000-point view (the dashboard's cap) is 4.5 MB,
  /// so this holds the views of about ten models.
  std::size_t max_bytes = std::size_t{64} << 20U;
  std::size_t max_entries = 16;  ///< clouds kept in all
};

/// A bounded least-recently-used cache of model clouds. Thread-safe: the I/O threads look
/// up and insert, the job pool invalidates when a build finishes.
class ModelCloudCache {
 public:
  struct Stats {
    std::uint64_t hits = 0;    ///< find() calls that found a cloud
    std::uint64_t misses = 0;  ///< find() calls that did not
    std::size_t entries = 0;   ///< clouds kept
    std::size_t bytes = 0;     ///< their PLY bytes
  };

  explicit ModelCloudCache(ModelCloudCacheParams params = {}) : params_(params) {}

  /// The cloud made for `key`, or null; counts a hit or a miss, and a hit makes the cloud
  /// the most recently used.
  std::shared_ptr<const std::string> find(const ModelCloudKey& key);
  /// Keeps `ply` for `key` (replacing one kept for it), then drops the least recently used
  /// clouds until both bounds hold. A cloud larger than max_bytes alone is not kept.
  void insert(const ModelCloudKey& key, std::shared_ptr<const std::string> ply);
  /// Drops every cloud of `model_id`: call when the model is rebuilt or deleted.
  void invalidate(std::int64_t model_id);
  Stats stats() const;

 private:
  struct Entry {
    ModelCloudKey key;
    std::shared_ptr<const std::string> ply;
  };
  using Lru = std::list<Entry>;  ///< most recently used first

  void erase(Lru::iterator it);

  ModelCloudCacheParams params_;
  mutable std::mutex mutex_;
  Lru lru_;
  std::map<ModelCloudKey, Lru::iterator> index_;
  Stats stats_;  // entries is lru_.size(), filled in by stats()
};

}  // namespace patrol::daemon
