#include "core/cholesky.hpp"

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/laplacian.hpp"
#include "core/shapes.hpp"

namespace srd {
namespace {

TEST(Cholesky, SolvesManyRightHandSidesInOneCall) {
  const SparseMatrix L = cotangent_laplacian(humanoid().mesh);
  const SparseMatrix A = remove_row_column(L, 0);
  for (CholeskyMethod method :
       {CholeskyMethod::kAuto, CholeskyMethod::kSimplicial, CholeskyMethod::kSupernodal}) {
    const Cholesky chol(A, {method});
    EXPECT_EQ(chol.is_supernodal(), method == CholeskyMethod::kSupernodal ||
                                        (method == CholeskyMethod::kAuto && chol.is_supernodal()));
    const Eigen::MatrixXd B = Eigen::MatrixXd::Random(A.rows(), 7);
    const Eigen::MatrixXd X = chol.solve(B);
    EXPECT_LT((A * X - B).norm(), 1e-9 * B.norm());
    // The multi-column solve equals column-by-column solves.
    for (int c = 0; c < 7; ++c)
      EXPECT_LT((chol.solve(B.col(c)) - X.col(c)).norm(), 1e-12 * X.col(c).norm());
  }
}

TEST(Cholesky, RefusesAMatrixThatIsNotPositiveDefinite) {
  SparseMatrix A = cotangent_laplacian(icosphere(2));
  for (int i = 0; i < A.rows(); ++i) A.coeffRef(i, i) -= 1.0;  // shifts λ_0 = 0 to −1
  try {
    Cholesky chol(A);
    FAIL() << "factorized an indefinite matrix";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kNotPositiveDefinite);
    EXPECT_NE(std::string(e.what()).find("not positive definite"), std::string::npos) << e.what();
  }
}

TEST(GroundedLaplacian, RefusesADisconnectedMesh) {
  Mesh a = icosphere(1), b = icosphere(1);
  Mesh two;
  two.vertices.resize(a.num_vertices() * 2, 3);
  two.vertices << a.vertices, (b.vertices.rowwise() + Eigen::RowVector3d(5, 0, 0));
  two.faces.resize(a.num_faces() * 2, 3);
  two.faces << a.faces, (b.faces.array() + a.num_vertices()).matrix();
  try {
    GroundedLaplacian poisson(cotangent_laplacian(two), 0);
    FAIL() << "factorized the Laplacian of two spheres grounded once";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kNotPositiveDefinite);
  }
}

TEST(GroundedLaplacian, SolvesThePoissonProblemOnTheFullMesh) {
  const SparseMatrix L = cotangent_laplacian(torus(30, 12));
  const GroundedLaplacian poisson(L, 17);
  Eigen::VectorXd b = Eigen::VectorXd::Random(L.rows());
  b.array() -= b.mean();  // zero sum: in the range of L
  const Eigen::VectorXd x = poisson.solve(b);
  EXPECT_EQ(x[17], 0.0);
  EXPECT_LT((L * x - b).norm(), 1e-9 * b.norm());
}

}  // namespace
}  // namespace srd
