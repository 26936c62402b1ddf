#pragma once
// Request counts and latency histograms per RPC method, what the Stats RPC reports.
// Thread-safe.

#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <mutex>
#include <string>

#include "srd/v1/srd.pb.h"

namespace srd::server {

class RequestStats {
 public:
  // Upper bounds of the latency buckets in ms; the last one is +inf.
  static constexpr double kBucketUpperMs[] = {0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000,
                                              std::numeric_limits<double>::infinity()};
  static constexpr int kNumBuckets = sizeof(kBucketUpperMs) / sizeof(kBucketUpperMs[0]);

  // One answered request of `method`, `ok` or not, that took `ms`.
  void record(const std::string& method, bool ok, double ms);
  // Appends one MethodStats per method, in name order.
  void fill(v1::StatsResponse& out) const;

 private:
  struct Method {
    int64_t count = 0, errors = 0;
    double total_ms = 0;
    std::array<int64_t, kNumBuckets> buckets{};
  };
  mutable std::mutex mutex_;
  std::map<std::string, Method> methods_;
};

}  // namespace srd::server
