#pragma once

#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace patrol::api {

/// Counters, gauges and histograms exposed at /metrics in the Prometheus text format
/// (version 0.0.4). Names carry the patrol_ prefix; labels are few and bounded (route
/// patterns, never raw paths or ids). Thread-safe.
class Metrics {
 public:
  using Labels = std::vector<std::pair<std::string, std::string>>;
  enum class Type { kCounter, kGauge, kHistogram };

  /// Declares a family once; `buckets` (upper bounds, ascending) for histograms only.
  void describe(const std::string& name, Type type, const std::string& help,
                std::vector<double> buckets = {});
  void increment(const std::string& name, const Labels& labels = {}, double by = 1.0);
  void set(const std::string& name, const Labels& labels, double value);
  void observe(const std::string& name, const Labels& labels, double value);
  /// `collect` runs before each render to set gauges read from elsewhere (storage, pool).
  void add_collector(std::function<void(Metrics&)> collect);

  std::string render();

  /// Prometheus' default buckets for durations in seconds (5 ms .. 10 s).
  static std::vector<double> default_seconds_buckets();

 private:
  struct Series {
    double value = 0.0;                 ///< counter or gauge; histogram sum
    std::vector<double> bucket_counts;  ///< histograms: per bucket, not cumulative
    double count = 0.0;
  };
  struct Family {
    Type type = Type::kCounter;
    std::string help;
    std::vector<double> buckets;
    std::map<Labels, Series> series;
  };
  Family& family(const std::string& name);

  std::mutex mutex_;
  std::map<std::string, Family> families_;
  std::vector<std::function<void(Metrics&)>> collectors_;
};

}  // namespace patrol::api
