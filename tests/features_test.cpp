// compute_features' dense data recomputed from the prepared mesh (vertex_sparse_distances,
// docs/design.md §6.7): the store keeps the mesh instead of the V × n distances, so the dense
// map must get exactly the distances the pipeline computed at ingest.

#include "core/features.hpp"

#include <cstdio>

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include "core/error.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "core/stopwatch.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

// The features as srd-server's ingestion computes them (a one-slot arena: every TBB loop runs
// serially), then the distances recomputed from the prepared mesh and the sparse ids alone, once
// in that arena and once with every thread TBB has (the Match RPC's threads): the same bits.
void expect_recomputed_bit_for_bit(const std::string& name, const PreparedMesh& prepared) {
  ShapeFeatures features;
  tbb::task_arena(1).execute([&] { features = compute_features(prepared); });
  ASSERT_TRUE(features.has_dense_data());
  ASSERT_EQ(features.vertex_sparse_distances.rows(), prepared.mesh.num_vertices());
  ASSERT_EQ(features.vertex_sparse_distances.cols(), static_cast<Eigen::Index>(features.sparse.size()));

  Eigen::MatrixXf serial;
  tbb::task_arena(1).execute([&] { serial = vertex_sparse_distances(prepared.mesh, features.sparse); });
  const Clock::time_point start = Clock::now();
  const Eigen::MatrixXf parallel = vertex_sparse_distances(prepared.mesh, features.sparse);
  const double ms = ms_since(start);
  EXPECT_TRUE(serial == features.vertex_sparse_distances) << name;
  EXPECT_TRUE(parallel == features.vertex_sparse_distances) << name;
  const double differing = (parallel.array() != features.vertex_sparse_distances.array()).count();
  std::printf("%s: %lld x %lld distances recomputed in %.1f ms (pipeline total %.1f ms), %.0f differ\n", name.c_str(),
              static_cast<long long>(parallel.rows()), static_cast<long long>(parallel.cols()), ms,
              features.timings_ms.at("total"), differing);
  // The features' sparse matrix is read from the same solve: (D + Dᵀ)/2 of its sparse rows.
  const Eigen::Index n = parallel.cols();
  double worst = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      if (i != j) {
        const double d = 0.5 * (parallel(features.sparse[static_cast<size_t>(i)], j) +
                                parallel(features.sparse[static_cast<size_t>(j)], i));
        worst = std::max(worst, std::abs(d - features.sparse_distances(i, j)));
      }
  EXPECT_LT(worst, 1e-6) << name;  // float rounding of distances below 2 (area-1 units)
}

TEST(VertexSparseDistances, RecomputedEqualTheFeaturesOnGeneratedShapes) {
  expect_recomputed_bit_for_bit("humanoid", prepare_mesh(humanoid({.subdivisions = 1, .pose = {}}).mesh));
  expect_recomputed_bit_for_bit("torus", prepare_mesh(torus(40, 14, 1.0, 0.3)));
}

TEST(VertexSparseDistances, RecomputedEqualTheFeaturesOnShrecModel8) {
  SRD_REQUIRE_SHREC();
  expect_recomputed_bit_for_bit("SHREC'07 model 8", prepare_mesh(read_mesh(testing::shrec_mesh(8))));
}

TEST(VertexSparseDistances, RefusesSparseIdsOutOfRange) {
  const Mesh mesh = prepare_mesh(icosphere(2)).mesh;
  try {
    vertex_sparse_distances(mesh, {0, mesh.num_vertices()});
    ADD_FAILURE() << "an id out of range was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
  }
  EXPECT_THROW(vertex_sparse_distances(Mesh{}, {0}), Error);
}

}  // namespace
}  // namespace srd
