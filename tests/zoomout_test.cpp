// ZoomOut refinement of a dense map (core/zoomout.hpp) on the generated humanoid, whose poses
// share vertex ids, so the true map is the identity.
#include <algorithm>
#include <cstdio>
#include <numeric>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/laplacian.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/shapes.hpp"
#include "core/spectrum.hpp"
#include "core/zoomout.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

struct Basis {
  PreparedMesh prepared;
  Eigen::MatrixXd phi;
  Eigen::VectorXd mass;
};

Basis basis_of(const Mesh& mesh, int k) {
  Basis b{prepare_mesh(mesh), {}, {}};
  const SparseMatrix L = cotangent_laplacian(b.prepared.mesh), M = mass_matrix(b.prepared.mesh);
  SpectrumOptions options;
  options.num_eigenpairs = k;
  b.phi = laplacian_spectrum(L, M, options).eigenvectors;
  b.mass = M.diagonal();
  return b;
}

// Median and mean Euclidean distance on the target between each vertex's image and itself.
std::pair<double, double> errors(const Basis& target, const std::vector<int>& map) {
  std::vector<double> e;
  for (int v = 0; v < static_cast<int>(map.size()); ++v)
    e.push_back((target.prepared.mesh.vertices.row(map[v]) - target.prepared.mesh.vertices.row(v)).norm());
  const double mean = std::accumulate(e.begin(), e.end(), 0.0) / e.size();
  std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
  return {e[e.size() / 2], mean};
}

TEST(ZoomOut, RefinesTheMatchersDenseMapOfAReposedCopy) {
  const Mesh rest = humanoid({.subdivisions = 2, .pose = {}}).mesh;
  const Mesh posed = humanoid({.subdivisions = 2, .pose = testing::bent_pose()}).mesh;
  const Basis a = basis_of(rest, 40), b = basis_of(posed, 40);
  const MatchResult r = Matcher(MatchOptions{.dense = true})
                            .match(compute_features(a.prepared), compute_features(b.prepared));
  const auto [median0, mean0] = errors(b, r.dense);
  const std::vector<int> refined = zoomout_refine(a.phi, a.mass, b.phi, r.dense);
  const auto [median1, mean1] = errors(b, refined);
  const std::vector<int> all = zoomout_refine(a.phi, a.mass, b.phi, r.dense, {.samples = 0});
  const auto [median2, mean2] = errors(b, all);
  std::printf("dense map error median / mean: matcher %.4f / %.4f, ZoomOut %.4f / %.4f, "
              "ZoomOut on every vertex %.4f / %.4f\n", median0, mean0, median1, mean1, median2, mean2);
  EXPECT_LT(median1, 0.6 * median0);  // measured: 0.0232 / 0.0252 -> 0.0000 / 0.0137
  EXPECT_LT(mean1, 0.8 * mean0);
  EXPECT_LT(median2, 0.6 * median0);
}

TEST(ZoomOut, KeepsTheIdentityOfAShapeWithItself) {
  const Basis a = basis_of(humanoid({.subdivisions = 2, .pose = testing::bent_pose()}).mesh, 30);
  std::vector<int> identity(a.phi.rows());
  std::iota(identity.begin(), identity.end(), 0);
  // Every vertex: C_k = ΦᵀMΦ = I exactly, so the identity is a fixed point.
  const std::vector<int> out = zoomout_refine(a.phi, a.mass, a.phi, identity, {.k_end = 30, .samples = 0});
  int fixed = 0;
  for (size_t v = 0; v < out.size(); ++v) fixed += out[v] == static_cast<int>(v);
  EXPECT_GT(fixed, static_cast<int>(0.99 * out.size()));
  // Sampled (the default), C_k is a quadrature of ΦᵀMΦ over 2,000 of 3,581 vertices: near I,
  // so vertices move to near neighbours at most.
  const auto [median, mean] = errors(a, zoomout_refine(a.phi, a.mass, a.phi, identity, {.k_end = 30}));
  std::printf("identity through sampled ZoomOut: median %.4f, mean %.4f\n", median, mean);
  EXPECT_EQ(median, 0.0);  // measured: median 0, mean 0.0116 (area-1 units)
  EXPECT_LT(mean, 0.02);
}

// The two halves of zoomout_refine: its functional map, converted on a few vertices, gives those
// vertices' entries of the whole map (the matcher compares runs that way before converting one).
TEST(ZoomOut, FunctionalMapConvertedOnSomeVerticesAgreesWithTheWholeMap) {
  const Mesh rest = humanoid({.subdivisions = 2, .pose = {}}).mesh;
  const Mesh posed = humanoid({.subdivisions = 2, .pose = testing::bent_pose()}).mesh;
  const Basis a = basis_of(rest, 30), b = basis_of(posed, 30);
  std::vector<int> start(a.phi.rows());
  std::iota(start.begin(), start.end(), 0);
  const ZoomOutOptions options{.k_end = 30};
  const Eigen::MatrixXd c = zoomout_functional_map(a.phi, a.mass, b.phi, start, options);
  ASSERT_EQ(c.rows(), 30);
  ASSERT_EQ(c.cols(), 30);
  const std::vector<int> whole = zoomout_refine(a.phi, a.mass, b.phi, start, options);
  EXPECT_EQ(functional_to_pointwise(c, a.phi, b.phi), whole);
  const std::vector<int> some = {0, 17, 1000, static_cast<int>(a.phi.rows()) - 1};
  const std::vector<int> images = functional_to_pointwise(c, a.phi, b.phi, some);
  ASSERT_EQ(images.size(), some.size());
  for (size_t i = 0; i < some.size(); ++i) EXPECT_EQ(images[i], whole[some[i]]);
  EXPECT_THROW(functional_to_pointwise(c, a.phi, b.phi, {static_cast<int>(a.phi.rows())}), Error);
  EXPECT_THROW(functional_to_pointwise(c.leftCols(20), a.phi, b.phi), Error);
}

TEST(ZoomOut, RefusesBadSizes) {
  const Basis a = basis_of(icosphere(2), 20);
  std::vector<int> identity(a.phi.rows());
  std::iota(identity.begin(), identity.end(), 0);
  EXPECT_THROW(zoomout_refine(a.phi, a.mass, a.phi, identity, {.k_end = 40}), Error);  // 20 columns
  EXPECT_THROW(zoomout_refine(a.phi, a.mass.head(3), a.phi, identity, {.k_end = 20}), Error);
  identity[0] = static_cast<int>(a.phi.rows());
  EXPECT_THROW(zoomout_refine(a.phi, a.mass, a.phi, identity, {.k_end = 20}), Error);
}

}  // namespace
}  // namespace srd
