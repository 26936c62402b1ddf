#pragma once
// Cholesky: the one owner of a CHOLMOD factorization (RAII). Factor once in the constructor,
// solve many right-hand sides per call after (geometry-central's solver-class pattern).
//
// A factorization is an object to keep and reuse: the same Cholesky serves every solve on its
// operator (harmonic fields, heat-method geodesics, Spectra's shift-invert).

#include <memory>
#include <mutex>

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace srd {

enum class CholeskyMethod {
  kAuto,        // CHOLMOD decides by its flop-count heuristic
  kSimplicial,  // up-looking LDLᵀ, no BLAS
  kSupernodal,  // supernodal LLᵀ through BLAS (run one BLAS thread inside TBB tasks)
};

struct CholeskyOptions {
  // Simplicial by measurement (tests/srd_bench.cpp, Factorization_*): on the grounded Laplacians
  // of SHREC'07 models 8 and 292 it factors in about half the time of the supernodal method,
  // which CHOLMOD's own heuristic (kAuto) picks. It also calls no BLAS, so concurrent
  // factorizations in TBB tasks are safe whatever libblas.so.3 is installed: Debian's serial
  // OpenBLAS is not built for concurrent callers (two supernodal factorizations in parallel
  // were seen to fail with a bogus "not positive definite").
  CholeskyMethod method = CholeskyMethod::kSimplicial;
};

class Cholesky {
 public:
  // Factors A, symmetric positive definite; only its lower triangle is read. Throws
  // srd::Error kNotPositiveDefinite naming the failing column when A is not SPD.
  explicit Cholesky(const Eigen::SparseMatrix<double>& A, const CholeskyOptions& options = {});
  ~Cholesky();
  Cholesky(Cholesky&&) noexcept;
  Cholesky& operator=(Cholesky&&) noexcept;
  Cholesky(const Cholesky&) = delete;
  Cholesky& operator=(const Cholesky&) = delete;

  // X = A⁻¹ B for all columns of B in one CHOLMOD call. Thread-safe (serialised per object).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;

  int rows() const;
  bool is_supernodal() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// A with row and column r removed (docs/design.md §2: the grounded Laplacian L_r is SPD on a connected
// mesh).
Eigen::SparseMatrix<double> remove_row_column(const Eigen::SparseMatrix<double>& A, int r);

}  // namespace srd
