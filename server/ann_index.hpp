#pragma once
// The Retrieve prefilter's approximate nearest neighbours (docs/design.md §7.3): an HNSW graph
// (hnswlib, Debian libhnswlib-dev) over one fixed-size float vector per shape, L1 distance.
//
// The vector is core retrieval_vector (core/retrieval.hpp: ShapeDNA, the extremes' HKS, the
// geodesic histogram), blind to reflections, so one search serves every chirality. When it
// changes, so does ShapeStore::kIndexFormat.
//
// The graph only proposes candidates: ShapeIndex recomputes the exact retrieval distance of each
// and ranks by it, so an answer differs from the exact scan's
// only when a true candidate is missing from the graph's list (recall, measured in scale_bench).
//
// Thread-safety: search() concurrently with itself; put() and erase() exclusive of everything
// (ShapeIndex holds the lock). Labels are the caller's (ShapeIndex's slots); a deleted label is
// marked, and putting it again replaces its vector and unmarks it.

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/features.hpp"
#include "core/retrieval.hpp"

namespace srd::server {

struct AnnOptions {
  int m = 16;                 // graph degree (hnswlib M; level 0 has 2M)
  int ef_construction = 200;  // candidate list while inserting
  int ef_search = 256;        // candidate list while searching, at least the count asked
};

// The graph's vector size with the server's parameters (retrieval_vector_size).
int prefilter_dimensions(const FeatureParameters& parameters);

class AnnIndex {
 public:
  AnnIndex(int dimensions, const AnnOptions& options, int64_t capacity = 1024);
  ~AnnIndex();
  AnnIndex(const AnnIndex&) = delete;
  AnnIndex& operator=(const AnnIndex&) = delete;

  // Inserts or replaces `label`'s vector (dimensions floats). Grows the capacity as needed.
  void put(uint32_t label, const float* vector);
  // Inserts new labels in parallel (TBB), into an index that holds none of them: start-up.
  void build(const std::vector<uint32_t>& labels, const std::vector<const float*>& vectors);
  // Marks `label` deleted (no-op when absent or already deleted).
  void erase(uint32_t label);
  // Up to `count` labels nearest `query` (L1), nearest first, with their float distances.
  std::vector<std::pair<float, uint32_t>> search(const float* query, int count) const;
  int64_t size() const;  // live labels
  int dimensions() const { return dimensions_; }
  // Bytes of the graph and its vectors (hnswlib's allocation; measurement).
  int64_t memory_bytes() const;

  // Persistence (docs/design.md §6.1): hnswlib's saveIndex to `path`, and a graph loaded from
  // such a file with these dimensions and options. load() checks what it can before trusting the
  // file — the header's sizes and options against these, every level's neighbour counts and ids
  // in range — and throws kDataLoss when it does not hold (the caller checks the file's digest
  // first: a damaged file that still passes these checks would give wrong neighbours, not a crash).
  void save(const std::string& path) const;
  static std::unique_ptr<AnnIndex> load(const std::string& path, int dimensions, const AnnOptions& options,
                                        int64_t capacity);
  // The live labels, ascending, and one label's stored vector (null when absent or deleted).
  std::vector<uint32_t> labels() const;
  const float* vector(uint32_t label) const;

 private:
  struct Impl;
  const int dimensions_;
  const AnnOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace srd::server
