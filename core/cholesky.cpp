#include "core/cholesky.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include <cholmod.h>

#include "core/error.hpp"

namespace srd {

struct Cholesky::State {
  cholmod_common common;
  cholmod_factor* factor = nullptr;
  int n = 0;
  std::mutex mutex;  // cholmod_common is scratch space: one solve at a time per object

  State() { cholmod_start(&common); }
  ~State() {
    if (factor != nullptr) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }
};

namespace {

// A read-only CHOLMOD view of a compressed Eigen matrix, lower triangle (stype −1): CHOLMOD
// ignores the strictly upper part, so a full symmetric matrix can be passed as it is.
cholmod_sparse view_lower(const Eigen::SparseMatrix<double>& A) {
  cholmod_sparse s;
  std::memset(&s, 0, sizeof(s));
  s.nrow = static_cast<size_t>(A.rows());
  s.ncol = static_cast<size_t>(A.cols());
  s.nzmax = static_cast<size_t>(A.nonZeros());
  s.p = const_cast<int*>(A.outerIndexPtr());
  s.i = const_cast<int*>(A.innerIndexPtr());
  s.x = const_cast<double*>(A.valuePtr());
  s.stype = -1;
  s.itype = CHOLMOD_INT;
  s.xtype = CHOLMOD_REAL;
  s.dtype = CHOLMOD_DOUBLE;
  s.sorted = 1;
  s.packed = 1;
  return s;
}

}  // namespace

Cholesky::Cholesky(const Eigen::SparseMatrix<double>& A, const CholeskyOptions& options)
    : state_(std::make_unique<State>()) {
  if (A.rows() != A.cols() || A.rows() == 0)
    throw invalid_argument("Cholesky needs a non-empty square matrix, got " +
                           std::to_string(A.rows()) + " x " + std::to_string(A.cols()));
  Eigen::SparseMatrix<double> compressed;
  const Eigen::SparseMatrix<double>* input = &A;
  if (!A.isCompressed()) {
    compressed = A;
    compressed.makeCompressed();
    input = &compressed;
  }
  cholmod_common& c = state_->common;
  switch (options.method) {
    case CholeskyMethod::kAuto: c.supernodal = CHOLMOD_AUTO; break;
    case CholeskyMethod::kSimplicial: c.supernodal = CHOLMOD_SIMPLICIAL; break;
    case CholeskyMethod::kSupernodal: c.supernodal = CHOLMOD_SUPERNODAL; break;
  }
  c.quick_return_if_not_posdef = 1;
  // LLᵀ also in simplicial mode: CHOLMOD's simplicial LDLᵀ accepts indefinite matrices (it only
  // stops at a zero pivot), and an indefinite matrix here is a bug upstream that must surface.
  c.final_ll = 1;
  c.print = 0;
  cholmod_sparse view = view_lower(*input);
  state_->n = static_cast<int>(A.rows());
  state_->factor = cholmod_analyze(&view, &c);
  if (state_->factor == nullptr)
    throw Error(ErrorKind::kInternal, "CHOLMOD analyze failed, status " + std::to_string(c.status));
  cholmod_factorize(&view, state_->factor, &c);
  if (c.status == CHOLMOD_NOT_POSDEF) {
    const size_t minor = state_->factor->minor;
    throw Error(ErrorKind::kNotPositiveDefinite,
                "matrix is not positive definite (Cholesky failed at column " +
                    std::to_string(minor) + " of " + std::to_string(A.rows()) +
                    "); is the mesh connected?");
  }
  if (c.status < CHOLMOD_OK)
    throw Error(ErrorKind::kInternal, "CHOLMOD factorize failed, status " + std::to_string(c.status));
}

Cholesky::~Cholesky() = default;
Cholesky::Cholesky(Cholesky&&) noexcept = default;
Cholesky& Cholesky::operator=(Cholesky&&) noexcept = default;

Eigen::MatrixXd Cholesky::solve(const Eigen::MatrixXd& B) const {
  if (B.rows() != state_->n)
    throw invalid_argument("right-hand side has " + std::to_string(B.rows()) + " rows, matrix " +
                           std::to_string(state_->n));
  Eigen::MatrixXd X(B.rows(), B.cols());
  if (B.cols() == 0) return X;
  std::lock_guard<std::mutex> lock(state_->mutex);
  // Blocks of 4 columns through cholmod_solve2 with reused workspace. Measured on SHREC'07
  // model 8 (simplicial factor, 100 columns): one call with all columns 83-136 ms, blocks of 1
  // 73 ms, blocks of 4 43 ms. CHOLMOD's simplicial kernels walk the factor once per group of up
  // to 4 columns; a wide right-hand side costs cache misses in its workspace.
  constexpr Eigen::Index kBlock = 4;
  cholmod_common* c = &state_->common;
  cholmod_dense* x = nullptr;
  cholmod_dense* y = nullptr;
  cholmod_dense* e = nullptr;
  for (Eigen::Index first = 0; first < B.cols(); first += kBlock) {
    const Eigen::Index cols = std::min(kBlock, B.cols() - first);
    cholmod_dense b;
    std::memset(&b, 0, sizeof(b));
    b.nrow = static_cast<size_t>(B.rows());
    b.ncol = static_cast<size_t>(cols);
    b.nzmax = b.nrow * b.ncol;
    b.d = b.nrow;
    b.x = const_cast<double*>(B.data() + first * B.rows());
    b.xtype = CHOLMOD_REAL;
    b.dtype = CHOLMOD_DOUBLE;
    if (!cholmod_solve2(CHOLMOD_A, state_->factor, &b, nullptr, &x, nullptr, &y, &e, c)) {
      cholmod_free_dense(&x, c);
      cholmod_free_dense(&y, c);
      cholmod_free_dense(&e, c);
      throw Error(ErrorKind::kInternal, "CHOLMOD solve failed, status " + std::to_string(c->status));
    }
    std::memcpy(X.data() + first * B.rows(), x->x, sizeof(double) * b.nzmax);
  }
  cholmod_free_dense(&x, c);
  cholmod_free_dense(&y, c);
  cholmod_free_dense(&e, c);
  return X;
}

int Cholesky::rows() const { return state_->n; }
bool Cholesky::is_supernodal() const { return state_->factor->is_super != 0; }
Eigen::SparseMatrix<double> remove_row_column(const Eigen::SparseMatrix<double>& A, int r) {
  const int n = static_cast<int>(A.rows());
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(A.nonZeros()));
  for (int col = 0; col < A.outerSize(); ++col) {
    if (col == r) continue;
    for (Eigen::SparseMatrix<double>::InnerIterator it(A, col); it; ++it) {
      if (it.row() == r) continue;
      triplets.emplace_back(it.row() - (it.row() > r), col - (col > r), it.value());
    }
  }
  Eigen::SparseMatrix<double> out(n - 1, n - 1);
  out.setFromTriplets(triplets.begin(), triplets.end());
  out.makeCompressed();
  return out;
}

}  // namespace srd
