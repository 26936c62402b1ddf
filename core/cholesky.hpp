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

class CholeskyAnalysis;

class Cholesky {
 public:
  // Factors A, symmetric positive definite; only its lower triangle is read. Throws
  // srd::Error kNotPositiveDefinite naming the failing column when A is not SPD.
  explicit Cholesky(const Eigen::SparseMatrix<double>& A, const CholeskyOptions& options = {});
  // The same factorization from an analysis of A's pattern done once (CholeskyAnalysis): only the
  // numeric factorization runs. Bitwise the factor that Cholesky(A, analysis's options) computes:
  // CHOLMOD's analysis depends on the pattern alone. Throws kInvalidArgument when A's pattern
  // (sizes, column pointers, row indices) is not the analysed one.
  Cholesky(const Eigen::SparseMatrix<double>& A, const CholeskyAnalysis& analysis);
  ~Cholesky();
  Cholesky(Cholesky&&) noexcept;
  Cholesky& operator=(Cholesky&&) noexcept;
  Cholesky(const Cholesky&) = delete;
  Cholesky& operator=(const Cholesky&) = delete;

  // X = A⁻¹ B. Thread-safe. Columns go to CHOLMOD in blocks of 4 (see cholesky.cpp); more than
  // one block are solved in parallel TBB tasks, each with its own CHOLMOD workspace, and the
  // blocks are the same whatever the thread count, so X is too.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;

  int rows() const;
  bool is_supernodal() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// CHOLMOD's symbolic analysis of one sparsity pattern: the fill-reducing ordering (AMD), the
// elimination tree and the factor's column counts — about as long as the numeric factorization
// itself on the meshes here (docs/speed.md). Matrices with the same pattern share it: L − σM
// (the spectrum's shift-invert) and M + tL (the heat method's first step) both have the pattern
// of the cotangent Laplacian L (docs/design.md §6, "One analysis").
class CholeskyAnalysis {
 public:
  explicit CholeskyAnalysis(const Eigen::SparseMatrix<double>& A, const CholeskyOptions& options = {});
  ~CholeskyAnalysis();
  CholeskyAnalysis(const CholeskyAnalysis&) = delete;
  CholeskyAnalysis& operator=(const CholeskyAnalysis&) = delete;

  // A has the analysed pattern: the same size and the same compressed column pointers and row
  // indices (values are not looked at).
  bool same_pattern(const Eigen::SparseMatrix<double>& A) const;
  int rows() const;

 private:
  friend class Cholesky;
  struct State;
  std::unique_ptr<State> state_;
};

// A with row and column r removed (docs/design.md §2: the grounded Laplacian L_r is SPD on a connected
// mesh).
Eigen::SparseMatrix<double> remove_row_column(const Eigen::SparseMatrix<double>& A, int r);

}  // namespace srd
