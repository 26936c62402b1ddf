#include "core/cholesky.hpp"

#include <vector>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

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

// One analysis of L's pattern serves L − σM and M + tL (core/features.cpp): the factors, and so
// every solve, are bitwise those of a fresh analysis. A solve of many columns runs its blocks of
// 4 in parallel tasks and gives bitwise the one-thread result (37 columns: a partial last block).
TEST(Cholesky, SharedAnalysisAndParallelBlocksGiveBitwiseTheSameSolves) {
  const Mesh mesh = humanoid({2, {}}).mesh;
  const SparseMatrix L = cotangent_laplacian(mesh), M = mass_matrix(mesh);
  SparseMatrix shifted = L;
  for (Eigen::Index i = 0; i < L.rows(); ++i) shifted.coeffRef(i, i) += 0.01 * M.coeff(i, i);
  SparseMatrix heat = M + 1e-4 * L;
  heat.makeCompressed();
  const CholeskyAnalysis analysis(L);
  const Eigen::MatrixXd B = Eigen::MatrixXd::Random(L.rows(), 37);
  for (const SparseMatrix* A : {&shifted, &heat}) {
    ASSERT_TRUE(analysis.same_pattern(*A));
    const Cholesky fresh(*A), shared(*A, analysis);
    Eigen::MatrixXd one_thread;
    {
      const tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      one_thread = fresh.solve(B);
    }
    const Eigen::MatrixXd parallel = fresh.solve(B), from_shared = shared.solve(B);
    EXPECT_EQ((parallel.array() != one_thread.array()).count(), 0);
    EXPECT_EQ((from_shared.array() != one_thread.array()).count(), 0);
    EXPECT_LT((*A * one_thread - B).norm(), 1e-9 * B.norm());
    // A single column (the Lanczos steps' path) is the same as that column of the block solve.
    EXPECT_EQ((shared.solve(B.col(36)).array() != one_thread.col(36).array()).count(), 0);
  }
}

TEST(Cholesky, SharedAnalysisRefusesAnotherPattern) {
  const SparseMatrix L = cotangent_laplacian(icosphere(2));
  const CholeskyAnalysis analysis(L);
  const SparseMatrix grounded = remove_row_column(L, 0);
  SparseMatrix diagonal(L.rows(), L.cols());
  diagonal.setIdentity();
  for (const SparseMatrix* other : std::vector<const SparseMatrix*>{&grounded, &diagonal}) {
    EXPECT_FALSE(analysis.same_pattern(*other));
    try {
      Cholesky chol(*other, analysis);
      ADD_FAILURE() << "factorized a matrix of another pattern";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
    }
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
