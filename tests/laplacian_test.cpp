#include "core/laplacian.hpp"

#include <set>
#include <utility>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

int edge_count(const Mesh& mesh) {
  std::set<std::pair<int, int>> edges;
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      edges.emplace(std::min(a, b), std::max(a, b));
    }
  return static_cast<int>(edges.size());
}

class LaplacianOn : public ::testing::TestWithParam<int> {
 protected:
  Mesh mesh() const {
    switch (GetParam()) {
      case 0: return icosphere(3);
      case 1: return torus(40, 16);
      default: return humanoid().mesh;
    }
  }
};

TEST_P(LaplacianOn, RowsSumToZeroAndSymmetric) {
  const Mesh m = mesh();
  const SparseMatrix L = cotangent_laplacian(m);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(m.num_vertices());
  EXPECT_LT((L * ones).cwiseAbs().maxCoeff(), 1e-12 * L.diagonal().maxCoeff());
  const SparseMatrix Lt = L.transpose();
  EXPECT_EQ((L - Lt).norm(), 0.0);  // built symmetric by construction: bitwise
}

TEST_P(LaplacianOn, NonzerosAreVerticesPlusTwiceEdges) {
  const Mesh m = mesh();
  EXPECT_EQ(cotangent_laplacian(m).nonZeros(), m.num_vertices() + 2 * edge_count(m));
}

TEST_P(LaplacianOn, QuadraticFormIsNonNegative) {
  const Mesh m = mesh();
  const SparseMatrix L = cotangent_laplacian(m);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = Eigen::VectorXd::Random(m.num_vertices());  // Eigen's fixed seed
    EXPECT_GE(x.dot(L * x), 0.0);
  }
}

TEST_P(LaplacianOn, UnchangedUnderScaling) {
  const Mesh m = mesh();
  const SparseMatrix L = cotangent_laplacian(m);
  const Eigen::VectorXd area = vertex_areas(m);
  for (double s : {1e-6, 1e6}) {
    Mesh scaled = m;
    scaled.vertices *= s;
    const SparseMatrix Ls = cotangent_laplacian(scaled);
    // Cotangents depend on angles only: equal up to rounding (measured ≤ 1e-15 relative).
    EXPECT_LT((Ls - L).norm(), 1e-12 * L.norm()) << "scale " << s;
    EXPECT_LT((vertex_areas(scaled) / (s * s) - area).norm(), 1e-12 * area.norm()) << "scale " << s;
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, LaplacianOn, ::testing::Values(0, 1, 2),
                         [](const auto& info) {
                           return std::string(info.param == 0 ? "Sphere"
                                              : info.param == 1 ? "Torus" : "Humanoid");
                         });

TEST(Laplacian, PositiveSemiDefiniteWithOneZeroEigenvalue) {
  const SparseMatrix L = cotangent_laplacian(icosphere(2));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver{Eigen::MatrixXd(L)};
  const Eigen::VectorXd lambda = solver.eigenvalues();
  EXPECT_NEAR(lambda[0], 0.0, 1e-10);
  EXPECT_GT(lambda[1], 1e-3);  // connected: the kernel is the constants only
}

TEST(MassMatrix, SumsToTheSurfaceArea) {
  const Mesh m = humanoid().mesh;
  EXPECT_NEAR(mass_matrix(m).sum(), total_area(m), 1e-12 * total_area(m));
}

}  // namespace
}  // namespace srd
