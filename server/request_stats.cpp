#include "server/request_stats.hpp"

namespace srd::server {

void RequestStats::record(const std::string& method, bool ok, double ms) {
  std::lock_guard lock(mutex_);
  Method& m = methods_[method];
  ++m.count;
  if (!ok) ++m.errors;
  m.total_ms += ms;
  int b = 0;
  while (ms > kBucketUpperMs[b]) ++b;
  ++m.buckets[b];
}

void RequestStats::fill(v1::StatsResponse& out) const {
  std::lock_guard lock(mutex_);
  for (const auto& [name, m] : methods_) {
    v1::MethodStats* s = out.add_methods();
    s->set_method(name);
    s->set_count(m.count);
    s->set_errors(m.errors);
    s->set_total_ms(m.total_ms);
    for (int b = 0; b < kNumBuckets; ++b) {
      s->add_bucket_upper_ms(kBucketUpperMs[b]);
      s->add_bucket_count(m.buckets[b]);
    }
  }
}

}  // namespace srd::server
