#pragma once
// The in-memory index of the stored shapes: what List, Match and Retrieve read (features
// without dense data, and the Retrieve prefilter's descriptor), loaded from the store at start
// and kept in step with it by ShapeService. Thread-safe: readers share, writers exclude; entries
// are immutable and shared, so a reader keeps its entry after a replace or delete.

#include <cstdint>
#include <map>
#include <memory>
#include <shared_mutex>
#include <string>
#include <vector>

#include "core/features.hpp"
#include "core/retrieval.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::server {

struct IndexEntry {
  v1::ShapeSummary summary;     // with parameters_match = compatible
  ShapeFeatures features;       // without dense data
  bool compatible = false;      // computed with the server's parameters
  std::vector<float> descriptor;  // the Retrieve prefilter's (retrieval_vector)
};
using EntryPtr = std::shared_ptr<const IndexEntry>;

class ShapeIndex {
 public:
  // `parameters`: the server's, which decide `compatible` and the descriptors.
  explicit ShapeIndex(const FeatureParameters& parameters) : parameters_(parameters) {}

  // An entry for a shape (not yet in the index).
  EntryPtr make_entry(v1::ShapeSummary summary, ShapeFeatures features) const;

  EntryPtr find(const std::string& id) const;  // null when absent
  void put(EntryPtr entry);                    // under entry->summary.id(), replacing
  void erase(const std::string& id);
  int64_t size() const;
  // Up to `size` summaries after id `after` (from the first when empty), in id order, with the
  // next page token (the last id) when more follow, and the total.
  void page(const std::string& after, int size, v1::ListResponse& out) const;
  // Every entry, in id order.
  std::vector<EntryPtr> entries() const;

 private:
  const FeatureParameters parameters_;
  mutable std::shared_mutex mutex_;
  std::map<std::string, EntryPtr> entries_;
};

}  // namespace srd::server
