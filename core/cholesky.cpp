#include "core/cholesky.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include <vector>

#include <cholmod.h>
#include <tbb/parallel_for.h>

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

void configure(cholmod_common& c, const CholeskyOptions& options) {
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
}

void check_square(const Eigen::SparseMatrix<double>& A, const char* who) {
  if (A.rows() != A.cols() || A.rows() == 0)
    throw invalid_argument(std::string(who) + " needs a non-empty square matrix, got " +
                           std::to_string(A.rows()) + " x " + std::to_string(A.cols()));
}

// A itself when compressed, else a compressed copy in `storage`.
const Eigen::SparseMatrix<double>& compressed(const Eigen::SparseMatrix<double>& A,
                                              Eigen::SparseMatrix<double>& storage) {
  if (A.isCompressed()) return A;
  storage = A;
  storage.makeCompressed();
  return storage;
}

cholmod_factor* analyze(const Eigen::SparseMatrix<double>& A, cholmod_common& c) {
  cholmod_sparse view = view_lower(A);
  cholmod_factor* factor = cholmod_analyze(&view, &c);
  if (factor == nullptr)
    throw Error(ErrorKind::kInternal, "CHOLMOD analyze failed, status " + std::to_string(c.status));
  return factor;
}

void factorize(const Eigen::SparseMatrix<double>& A, cholmod_factor* factor, cholmod_common& c) {
  cholmod_sparse view = view_lower(A);
  cholmod_factorize(&view, factor, &c);
  if (c.status == CHOLMOD_NOT_POSDEF) {
    const size_t minor = factor->minor;
    throw Error(ErrorKind::kNotPositiveDefinite,
                "matrix is not positive definite (Cholesky failed at column " +
                    std::to_string(minor) + " of " + std::to_string(A.rows()) +
                    "); is the mesh connected?");
  }
  if (c.status < CHOLMOD_OK)
    throw Error(ErrorKind::kInternal, "CHOLMOD factorize failed, status " + std::to_string(c.status));
}

}  // namespace

struct CholeskyAnalysis::State {
  cholmod_common common;
  cholmod_factor* symbolic = nullptr;
  CholeskyOptions options;
  int n = 0;
  std::vector<int> outer, inner;  // the analysed pattern

  State() { cholmod_start(&common); }
  ~State() {
    if (symbolic != nullptr) cholmod_free_factor(&symbolic, &common);
    cholmod_finish(&common);
  }
};

CholeskyAnalysis::CholeskyAnalysis(const Eigen::SparseMatrix<double>& A, const CholeskyOptions& options)
    : state_(std::make_unique<State>()) {
  check_square(A, "CholeskyAnalysis");
  Eigen::SparseMatrix<double> storage;
  const Eigen::SparseMatrix<double>& input = compressed(A, storage);
  state_->options = options;
  state_->n = static_cast<int>(A.rows());
  configure(state_->common, options);
  state_->outer.assign(input.outerIndexPtr(), input.outerIndexPtr() + input.outerSize() + 1);
  state_->inner.assign(input.innerIndexPtr(), input.innerIndexPtr() + input.nonZeros());
  state_->symbolic = analyze(input, state_->common);
}

CholeskyAnalysis::~CholeskyAnalysis() = default;

bool CholeskyAnalysis::same_pattern(const Eigen::SparseMatrix<double>& A) const {
  if (A.rows() != state_->n || A.cols() != state_->n) return false;
  Eigen::SparseMatrix<double> storage;
  const Eigen::SparseMatrix<double>& input = compressed(A, storage);
  return static_cast<size_t>(input.nonZeros()) == state_->inner.size() &&
         std::equal(state_->outer.begin(), state_->outer.end(), input.outerIndexPtr()) &&
         std::equal(state_->inner.begin(), state_->inner.end(), input.innerIndexPtr());
}

int CholeskyAnalysis::rows() const { return state_->n; }

Cholesky::Cholesky(const Eigen::SparseMatrix<double>& A, const CholeskyOptions& options)
    : state_(std::make_unique<State>()) {
  check_square(A, "Cholesky");
  Eigen::SparseMatrix<double> storage;
  const Eigen::SparseMatrix<double>& input = compressed(A, storage);
  cholmod_common& c = state_->common;
  configure(c, options);
  state_->n = static_cast<int>(A.rows());
  state_->factor = analyze(input, c);
  factorize(input, state_->factor, c);
}

Cholesky::Cholesky(const Eigen::SparseMatrix<double>& A, const CholeskyAnalysis& analysis)
    : state_(std::make_unique<State>()) {
  check_square(A, "Cholesky");
  if (!analysis.same_pattern(A))
    throw invalid_argument("Cholesky: the matrix (" + std::to_string(A.rows()) + " x " +
                           std::to_string(A.cols()) + ", " + std::to_string(A.nonZeros()) +
                           " entries) does not have the analysed pattern (" +
                           std::to_string(analysis.rows()) + " rows)");
  Eigen::SparseMatrix<double> storage;
  const Eigen::SparseMatrix<double>& input = compressed(A, storage);
  cholmod_common& c = state_->common;
  configure(c, analysis.state_->options);
  state_->n = static_cast<int>(A.rows());
  // A copy of the symbolic factor: the analysis stays untouched and can serve other threads.
  state_->factor = cholmod_copy_factor(analysis.state_->symbolic, &c);
  if (state_->factor == nullptr)
    throw Error(ErrorKind::kInternal, "CHOLMOD copy_factor failed, status " + std::to_string(c.status));
  factorize(input, state_->factor, c);
}

Cholesky::~Cholesky() = default;
Cholesky::Cholesky(Cholesky&&) noexcept = default;
Cholesky& Cholesky::operator=(Cholesky&&) noexcept = default;

namespace {

// Columns [first, first + cols) of B into X, in blocks of kBlock through cholmod_solve2 with
// workspace reused across the blocks (x, y, e: CHOLMOD allocates them on the first call).
void solve_blocks(cholmod_factor* factor, const Eigen::MatrixXd& B, Eigen::MatrixXd& X,
                  Eigen::Index first, Eigen::Index last, Eigen::Index block, cholmod_common* c) {
  cholmod_dense* x = nullptr;
  cholmod_dense* y = nullptr;
  cholmod_dense* e = nullptr;
  for (; first < last; first += block) {
    const Eigen::Index cols = std::min(block, last - first);
    cholmod_dense b;
    std::memset(&b, 0, sizeof(b));
    b.nrow = static_cast<size_t>(B.rows());
    b.ncol = static_cast<size_t>(cols);
    b.nzmax = b.nrow * b.ncol;
    b.d = b.nrow;
    b.x = const_cast<double*>(B.data() + first * B.rows());
    b.xtype = CHOLMOD_REAL;
    b.dtype = CHOLMOD_DOUBLE;
    if (!cholmod_solve2(CHOLMOD_A, factor, &b, nullptr, &x, nullptr, &y, &e, c)) {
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
}

}  // namespace

Eigen::MatrixXd Cholesky::solve(const Eigen::MatrixXd& B) const {
  if (B.rows() != state_->n)
    throw invalid_argument("right-hand side has " + std::to_string(B.rows()) + " rows, matrix " +
                           std::to_string(state_->n));
  Eigen::MatrixXd X(B.rows(), B.cols());
  if (B.cols() == 0) return X;
  // Blocks of 4 columns through cholmod_solve2 with reused workspace. Measured on SHREC'07
  // model 8 (simplicial factor, 100 columns): one call with all columns 83-136 ms, blocks of 1
  // 73 ms, blocks of 4 43 ms. CHOLMOD's simplicial kernels walk the factor once per group of up
  // to 4 columns; a wide right-hand side costs cache misses in its workspace.
  constexpr Eigen::Index kBlock = 4;
  if (B.cols() <= kBlock) {  // one block (the Lanczos steps): the object's own workspace
    std::lock_guard<std::mutex> lock(state_->mutex);
    solve_blocks(state_->factor, B, X, 0, B.cols(), kBlock, &state_->common);
    return X;
  }
  // Several blocks: TBB tasks of whole blocks, each with its own cholmod_common (CHOLMOD's
  // scratch space; the factor is only read). The blocks start at multiples of 4 as above, so
  // every column is computed exactly as by one thread.
  const Eigen::Index blocks = (B.cols() + kBlock - 1) / kBlock;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, blocks, 2), [&](const tbb::blocked_range<Eigen::Index>& r) {
    cholmod_common common;
    cholmod_start(&common);
    common.print = 0;
    try {
      solve_blocks(state_->factor, B, X, r.begin() * kBlock, std::min(B.cols(), r.end() * kBlock), kBlock, &common);
    } catch (...) {
      cholmod_finish(&common);
      throw;
    }
    cholmod_finish(&common);
  });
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
