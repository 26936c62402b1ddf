#include "core/harmonic.hpp"

#include <gtest/gtest.h>

#include "core/laplacian.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

// Every pair of a source set from one factorization equals the paper's per-pair Dirichlet solve.
void expect_equal_to_dirichlet(const Mesh& mesh, const std::vector<int>& sources, int ground) {
  const SparseMatrix L = cotangent_laplacian(mesh);
  const GroundedLaplacian poisson(L, ground);
  const HarmonicFields fields(poisson, sources);
  double worst = 0;
  for (int a = 0; a < fields.num_sources(); ++a)
    for (int b = 0; b < fields.num_sources(); ++b) {
      if (a == b) continue;
      const Eigen::VectorXd f = fields.field(a, b);
      EXPECT_EQ(f[sources[a]], 0.0);
      EXPECT_NEAR(f[sources[b]], 1.0, 1e-14);
      worst = std::max(worst, (f - harmonic_field_dirichlet(L, sources[a], sources[b]))
                                  .cwiseAbs().maxCoeff());
    }
  // Measured: 2e-13 on the sphere, 1e-11 on the humanoid.
  EXPECT_LT(worst, 1e-8);
}

TEST(HarmonicFields, EqualDirectDirichletSolveOnSphere) {
  const Mesh sphere = testing::normalised(icosphere(3));
  expect_equal_to_dirichlet(sphere, {0, 5, 100, 321, 600}, 0);
  expect_equal_to_dirichlet(sphere, {0, 5, 100, 321, 600}, 42);  // ground need not be a source
}

TEST(HarmonicFields, EqualDirectDirichletSolveOnHumanoid) {
  const Humanoid h = testing::normalised(humanoid());
  const std::vector<int> tips(h.landmarks.begin(), h.landmarks.end());
  expect_equal_to_dirichlet(h.mesh, tips, tips[0]);
}

int negative_cotangent_weights(const SparseMatrix& L) {
  int count = 0;
  for (int col = 0; col < L.outerSize(); ++col)
    for (SparseMatrix::InnerIterator it(L, col); it; ++it)
      if (it.row() != col && it.value() > 0) ++count;  // off-diagonal −w_ij > 0 ⇔ w_ij < 0
  return count;
}

TEST(HarmonicFields, TakeTheirExtremesAtTheSources) {
  // The discrete maximum principle holds when every cotangent weight is non-negative; the
  // icosphere's near-equilateral triangles give that (checked first).
  const Mesh sphere = testing::normalised(icosphere(3));
  const SparseMatrix L = cotangent_laplacian(sphere);
  ASSERT_EQ(negative_cotangent_weights(L), 0);
  const std::vector<int> sources = {3, 77, 200, 555};
  const HarmonicFields fields(GroundedLaplacian(L, 0), sources);
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) {
      if (a == b) continue;
      Eigen::VectorXd f = fields.field(a, b);
      f[sources[a]] = 0.5;
      f[sources[b]] = 0.5;
      EXPECT_GT(f.minCoeff(), 0.0);
      EXPECT_LT(f.maxCoeff(), 1.0);
    }
}

TEST(HarmonicFields, MaximumPrincipleOnHumanoidIsViolatedByLittleAtMost) {
  // The humanoid has some obtuse triangles: measure how far a field leaves [0, 1].
  const Humanoid h = testing::normalised(humanoid());
  const std::vector<int> tips(h.landmarks.begin(), h.landmarks.end());
  const HarmonicFields fields(GroundedLaplacian(cotangent_laplacian(h.mesh), tips[0]), tips);
  double overshoot = 0;
  for (int a = 0; a < 5; ++a)
    for (int b = 0; b < 5; ++b)
      if (a != b) {
        const Eigen::VectorXd f = fields.field(a, b);
        overshoot = std::max({overshoot, -f.minCoeff(), f.maxCoeff() - 1.0});
      }
  EXPECT_LT(overshoot, 1e-3);
}

}  // namespace
}  // namespace srd
