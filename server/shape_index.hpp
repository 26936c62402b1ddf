#pragma once
// The in-memory index of the stored shapes (docs/design.md §7.3): what List and the Retrieve
// prefilter read — each shape's summary, whether it was computed with the server's parameters,
// and its global descriptor — about 2 KB a shape with the ANN graph (measured in docs/scale.md).
// The features themselves stay in the store and are read on demand (ShapeService). Loaded from
// the store's index records at start and kept in step with it by ShapeService.
//
// The prefilter: an exact scan of every compatible entry below IndexOptions::ann_threshold
// compatible shapes, an HNSW graph's candidates (server/ann_index.hpp) at or above it; either way
// the candidates are ranked by core retrieval_distance, ties by id.
//
// The graph is saved with the store (ShapeStore::save_ann_graph) and reloaded at start (load):
// rebuilt only when no saved graph is there, or it is stale (another index format, other
// parameters or graph options) or damaged (its digest, or hnswlib's own checks). A loaded graph
// is reconciled with the index records, which are the truth: every compatible entry's vector
// is compared with the graph's (bit for bit) and put again when it differs or is missing, every
// label of the graph that is no longer a compatible entry is marked deleted. So the deletes,
// replaces and adds after the save (or after a crash that lost the save) stay correct.
//
// Thread-safe: readers share, writers exclude; entries are immutable and shared, so a reader
// keeps its entry after a replace or delete.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <shared_mutex>
#include <string>
#include <utility>
#include <vector>

#include "core/features.hpp"
#include "core/retrieval.hpp"
#include "server/ann_index.hpp"
#include "server/shape_store.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::server {

struct IndexEntry {
  v1::ShapeSummary summary;     // with parameters_match = compatible
  bool compatible = false;      // computed with the server's parameters
  std::vector<float> descriptor;  // the Retrieve prefilter's (retrieval_vector)
};
using EntryPtr = std::shared_ptr<const IndexEntry>;

struct IndexOptions {
  // Compatible shapes from which the prefilter asks the ANN graph instead of scanning every one.
  // 20,000: an exact scan of them takes about as long as one rerank match (docs/scale.md).
  int64_t ann_threshold = 20000;
  // The graph proposes max(ann_oversample · count, count + 64) candidates per search.
  int ann_oversample = 1;
  AnnOptions ann;
};

class ShapeIndex {
 public:
  // `parameters`: the server's, which decide `compatible` and the vector the graph holds.
  ShapeIndex(const FeatureParameters& parameters, const IndexOptions& options = {});
  ~ShapeIndex();

  // An entry for a stored shape's index record (not yet in the index).
  EntryPtr make_entry(const v1::IndexRecord& record) const;

  EntryPtr find(const std::string& id) const;  // null when absent
  void put(EntryPtr entry);                    // under entry->summary.id(), replacing
  // Many entries at once (start-up): the graph, when the compatible count reaches the threshold,
  // built once in parallel.
  void put_all(std::vector<EntryPtr> entries);
  // Start-up: put_all, with the graph loaded from `store` (and reconciled) when the threshold is
  // reached and a current saved graph is there, else built and saved. Says on stderr when it
  // rebuilds a graph it could not load, and why.
  struct LoadReport {
    enum class Graph { kNone, kLoaded, kBuilt } graph = Graph::kNone;
    std::string why_built;     // with kBuilt: why no saved graph served
    int64_t reconciled = 0;    // with kLoaded: vectors put again or labels deleted
    double graph_s = 0;        // seconds to load (digest, read, reconcile) or build the graph
    double save_s = 0;         // seconds to save it after a build
  };
  LoadReport load(std::vector<EntryPtr> entries, ShapeStore& store);
  // The same with the entries from `read_entries`, which runs while the saved graph is checked
  // and read on another thread (srd-server's start: the two take about as long).
  LoadReport load(const std::function<std::vector<EntryPtr>()>& read_entries, ShapeStore& store);
  // Saves the graph with the store when it changed since it was loaded or saved (shutdown);
  // false when there was nothing to save.
  bool save_graph(ShapeStore& store) const;
  void erase(const std::string& id);
  int64_t size() const;
  // Up to `size` summaries after id `after` (from the first when empty), in id order, with the
  // next page token (the last id) when more follow, and the total.
  void page(const std::string& after, int size, v1::ListResponse& out) const;
  // The ids of up to `count` compatible entries spread evenly over the id order (the start-up
  // warm-up's queries, ServerOptions::warmup_queries).
  std::vector<std::string> spread_ids(int count) const;

  struct Prefiltered {
    std::vector<std::pair<EntryPtr, double>> candidates;  // by prefilter distance, then id
    int considered = 0;    // compatible entries other than `exclude_id`
    int incompatible = 0;  // entries computed with other parameters (other than `exclude_id`)
    bool approximate = false;  // the graph proposed them
  };
  // The `count` compatible entries nearest `query` by retrieval_distance (every compatible one
  // when count ≤ 0 and the exact scan answers), `exclude_id` left out. The vector is blind to
  // reflections, so chirality is the rerank's alone. exact=true scans whatever the size
  // (scale_bench's recall reference).
  Prefiltered prefilter(const std::vector<float>& query, const std::string& exclude_id, int count,
                        bool exact = false) const;
  bool ann_active() const;  // the graph is built (it is kept from then on)
  int64_t ann_memory_bytes() const;

 private:
  struct Stored {
    EntryPtr entry;
    uint32_t slot = 0;  // its label in the graph
  };
  void put_locked(EntryPtr entry);
  void build_ann_locked();
  void save_locked(ShapeStore& store) const;
  struct SavedGraph {
    std::unique_ptr<AnnIndex> graph;  // null when none serves
    v1::AnnGraph description;
    std::string why;                  // why none serves
    double seconds = 0;
  };
  SavedGraph read_saved_graph(ShapeStore& store) const;
  // With a loaded graph: the entries placed at their saved labels, then reconciled (header).
  int64_t adopt_locked(std::vector<EntryPtr> entries, std::unique_ptr<AnnIndex> graph, const v1::AnnGraph& saved);

  const FeatureParameters parameters_;
  const IndexOptions options_;
  mutable std::shared_mutex mutex_;
  std::map<std::string, Stored> entries_;
  std::vector<EntryPtr> slots_;  // label → entry (null: free)
  std::vector<uint32_t> free_slots_;
  int64_t compatible_ = 0;
  std::unique_ptr<AnnIndex> ann_;  // null until the compatible count first reaches the threshold
  mutable bool ann_dirty_ = false;  // the graph changed since it was loaded or saved
};

}  // namespace srd::server
