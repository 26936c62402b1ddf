#include "core/spectrum.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <string>

#include <Spectra/SymEigsShiftSolver.h>

#include "core/cholesky.hpp"
#include "core/error.hpp"

namespace srd {

namespace {

// Spectra's shift-invert operator for the M^{1/2}-transformed problem (see spectrum.hpp):
// y = M^{1/2} (L − σM)^{-1} M^{1/2} x. The interface is the one SymEigsShiftSolver expects of
// its OpType (Spectra 1.0.1, MatOp/DenseSymShiftSolve.h): Scalar, rows(), cols(),
// set_shift(σ) — called once by the solver's constructor, where the factorization happens —
// and perform_op(x, y). Spectra applies it to one vector per Lanczos step; the one Cholesky
// object serves all of them.
class ShiftInvertOperator {
 public:
  using Scalar = double;

  ShiftInvertOperator(const SparseMatrix& L, const Eigen::VectorXd& mass, const CholeskyAnalysis* analysis)
      : L_(L), mass_(mass), sqrt_mass_(mass.cwiseSqrt()), rhs_(mass.size(), 1), analysis_(analysis) {}

  Eigen::Index rows() const { return mass_.size(); }
  Eigen::Index cols() const { return mass_.size(); }

  void set_shift(double sigma) {
    SparseMatrix shifted = L_;
    // L's diagonal is structurally present (L_ii = Σ weights), so this keeps the pattern.
    for (Eigen::Index i = 0; i < shifted.outerSize(); ++i)
      shifted.coeffRef(i, i) -= sigma * mass_[i];
    factor_ = analysis_ != nullptr ? std::make_unique<Cholesky>(shifted, *analysis_)
                                   : std::make_unique<Cholesky>(shifted);
  }

  void perform_op(const double* x_in, double* y_out) const {
    rhs_.col(0) = sqrt_mass_.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(x_in, rows()));
    const Eigen::MatrixXd z = factor_->solve(rhs_);
    Eigen::Map<Eigen::VectorXd>(y_out, rows()) = sqrt_mass_.cwiseProduct(z.col(0));
  }

 private:
  const SparseMatrix& L_;
  const Eigen::VectorXd& mass_;
  Eigen::VectorXd sqrt_mass_;
  mutable Eigen::MatrixXd rhs_;  // reused so a Lanczos step allocates only CHOLMOD's result
  const CholeskyAnalysis* analysis_;  // of L's pattern, or null
  std::unique_ptr<Cholesky> factor_;
};

Eigen::VectorXd checked_lumped_mass(const SparseMatrix& L, const SparseMatrix& M) {
  const Eigen::Index n = L.rows();
  if (L.cols() != n || M.rows() != n || M.cols() != n)
    throw invalid_argument("laplacian_spectrum: L is " + std::to_string(L.rows()) + " x " +
                           std::to_string(L.cols()) + ", M is " + std::to_string(M.rows()) + " x " +
                           std::to_string(M.cols()) + "; both must be the same square size");
  Eigen::VectorXd mass = Eigen::VectorXd::Zero(n);
  for (Eigen::Index col = 0; col < M.outerSize(); ++col)
    for (SparseMatrix::InnerIterator it(M, col); it; ++it) {
      if (it.row() != col && it.value() != 0.0)
        throw invalid_argument("laplacian_spectrum: M must be diagonal (lumped), entry (" +
                               std::to_string(it.row()) + ", " + std::to_string(col) + ") is " +
                               std::to_string(it.value()));
      if (it.row() == col) mass[col] += it.value();
    }
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(mass[i] > 0.0))
      throw invalid_argument("laplacian_spectrum: vertex " + std::to_string(i) + " has mass " +
                             std::to_string(mass[i]) +
                             "; every vertex needs positive area (remove unreferenced vertices)");
  return mass;
}

}  // namespace

Spectrum laplacian_spectrum(const SparseMatrix& L, const SparseMatrix& M,
                            const SpectrumOptions& options, const CholeskyAnalysis* analysis) {
  const Eigen::VectorXd mass = checked_lumped_mass(L, M);
  const int n = static_cast<int>(mass.size());
  const int k = options.num_eigenpairs;
  if (k < 1 || k >= n)
    throw invalid_argument("laplacian_spectrum: num_eigenpairs is " + std::to_string(k) +
                           ", it must be in [1, " + std::to_string(n - 1) + "] for " +
                           std::to_string(n) + " vertices");
  if (options.guard_eigenpairs < 0)
    throw invalid_argument("laplacian_spectrum: guard_eigenpairs must be non-negative, got " +
                           std::to_string(options.guard_eigenpairs));
  // The guard is cut at V − 1, Spectra's limit: a mesh that small has no tail to guard.
  const int nev = std::min(n - 1, k + options.guard_eigenpairs);
  const int ncv = options.ncv > 0 ? options.ncv : std::min(n, std::max(2 * nev + 1, nev + 20));
  if (ncv <= nev || ncv > n)
    throw invalid_argument("laplacian_spectrum: ncv is " + std::to_string(ncv) +
                           ", it must be in [" + std::to_string(nev + 1) + ", " +
                           std::to_string(n) + "]");
  if (!(options.shift < 0.0))
    throw invalid_argument(
        "laplacian_spectrum: shift must be negative (L - sigma M positive definite), got " +
        std::to_string(options.shift));
  if (!(options.tolerance > 0.0) || options.max_iterations < 1)
    throw invalid_argument("laplacian_spectrum: tolerance must be positive and max_iterations at "
                           "least 1");

  // σ in area-1 units (spectrum.hpp): eigenvalues scale as 1/area.
  const double sigma = options.shift / mass.sum();
  ShiftInvertOperator op(L, mass, analysis);
  Spectra::SymEigsShiftSolver<ShiftInvertOperator> eigs(op, nev, ncv, sigma);
  eigs.init();  // Spectra's fixed-seed start vector: the result is deterministic
  const Eigen::Index converged =
      eigs.compute(Spectra::SortRule::LargestMagn, options.max_iterations, options.tolerance,
                   Spectra::SortRule::SmallestAlge);
  if (eigs.info() != Spectra::CompInfo::Successful || converged < nev)
    throw Error(ErrorKind::kInternal,
                "laplacian_spectrum: Lanczos converged on " + std::to_string(converged) + " of " +
                    std::to_string(nev) + " eigenpairs in " +
                    std::to_string(options.max_iterations) + " restarts (ncv " +
                    std::to_string(ncv) + "); raise ncv or max_iterations");

  // Φ = M^{-1/2} Ψ: M-orthonormal because the Ritz vectors Ψ are orthonormal.
  Eigen::MatrixXd phi = mass.cwiseSqrt().cwiseInverse().asDiagonal() * eigs.eigenvectors();
  // Rayleigh quotients φᵀLφ (φᵀMφ = 1): their error is quadratic in the eigenvector's, and they
  // do not carry the cancellation of 1/ν + σ that Spectra's back-transformed Ritz values have.
  const Eigen::MatrixXd L_phi = L * phi;
  const Eigen::VectorXd rayleigh = phi.cwiseProduct(L_phi).colwise().sum().transpose();
  std::vector<int> order(static_cast<size_t>(nev));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return rayleigh[a] < rayleigh[b]; });

  Spectrum spectrum;
  spectrum.eigenvalues.resize(k);
  spectrum.eigenvectors.resize(n, k);
  for (int i = 0; i < k; ++i) {
    spectrum.eigenvalues[i] = rayleigh[order[static_cast<size_t>(i)]];
    spectrum.eigenvectors.col(i) = phi.col(order[static_cast<size_t>(i)]);
  }
  spectrum.num_operations = static_cast<int>(eigs.num_operations());
  spectrum.num_restarts = static_cast<int>(eigs.num_iterations());
  return spectrum;
}

Eigen::MatrixXd heat_kernel_signature(const Spectrum& spectrum, const std::vector<double>& times) {
  const Eigen::Index k = spectrum.eigenvalues.size();
  Eigen::MatrixXd decay(k, static_cast<Eigen::Index>(times.size()));
  for (size_t j = 0; j < times.size(); ++j) {
    if (!(times[j] > 0.0) || !std::isfinite(times[j]))
      throw invalid_argument("heat_kernel_signature: time " + std::to_string(j) + " is " +
                             std::to_string(times[j]) + ", it must be positive and finite");
    decay.col(static_cast<Eigen::Index>(j)) =
        (-times[j] * spectrum.eigenvalues.array()).exp().matrix();
  }
  return spectrum.eigenvectors.array().square().matrix() * decay;
}

Eigen::VectorXd heat_kernel_signature(const Spectrum& spectrum, double t) {
  return heat_kernel_signature(spectrum, std::vector<double>{t}).col(0);
}

}  // namespace srd
