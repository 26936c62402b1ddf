#pragma once
// DenseDistances: a stored shape's dense-map distances, recomputed from its stored prepared mesh
// when a dense map is asked (store schema 4 keeps the mesh, not the V × n floats; docs/design.md
// §6.7), with the last few recomputed kept (LRU) so that a viewer session's repeated dense
// matches of one shape do not recompute them.
//
// The cache is a memo of a pure function: an entry holds the mesh and the sparse ids it was
// computed from, and answers only a request with the very same mesh (every double and face
// index) and sparse ids. So a replace, a delete or a concurrent ingest can never make it answer
// stale distances, and it needs no invalidation: a replaced shape's entry simply misses and is
// overwritten. Thread-safe; two concurrent misses of one shape both compute (the same bits).

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/features.hpp"
#include "core/mesh.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::server {

class DenseDistances {
 public:
  // Keeps at most `capacity` shapes' distances (0: none kept, every request recomputes).
  // kInvalidArgument when negative.
  explicit DenseDistances(int capacity);

  // Attaches the dense data of a stored shape to its features: the distances as stored (records
  // written before schema 4, or imported as an older server exported them), else recomputed from
  // dense.mesh() (core vertex_sparse_distances: bit for bit the ingest's), and the ZoomOut basis.
  // `id` only names the cache entry. Nothing is attached when the shape was computed without
  // dense data (dense.rows() == 0). kInternal when the stored dense data does not fit the features.
  void attach(const std::string& id, const v1::DenseData& dense, ShapeFeatures& features);

  int capacity() const { return capacity_; }
  // Requests answered from the cache, and recomputations (measurement and tests).
  int64_t hits() const;
  int64_t recomputed() const;

 private:
  struct Entry {
    std::string id;
    Mesh mesh;
    std::vector<int> sparse;
    std::shared_ptr<const Eigen::MatrixXf> distances;
  };
  std::shared_ptr<const Eigen::MatrixXf> distances(const std::string& id, const Mesh& mesh,
                                                   const std::vector<int>& sparse);

  const int capacity_;
  mutable std::mutex mutex_;
  std::list<Entry> entries_;  // most recently used first
  int64_t hits_ = 0;
  int64_t recomputed_ = 0;
};

// The prepared mesh a DenseData holds, its doubles as stored. kInternal when it does not fit
// `features` (vertex and face counts) or a face names a vertex out of range.
Mesh stored_mesh(const v1::DenseData& dense, const ShapeFeatures& features);

}  // namespace srd::server
