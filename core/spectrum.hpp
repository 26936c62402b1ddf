#pragma once
// Laplace-Beltrami spectrum and the heat kernel signature (docs/design.md §4).
//
// The smallest eigenpairs of the generalized problem L φ = λ M φ (L the PSD cotangent Laplacian,
// M the lumped diagonal mass) are computed with Spectra's Lanczos in shift-invert mode. The
// shifted operator L − σM (σ < 0, so it is SPD) is factored ONCE by srd::Cholesky (CHOLMOD) and
// that factor is Spectra's operator — not Spectra's SparseLU default, which is where its
// generalized solver is known to be slow (Spectra issue #165).
//
// Because M is diagonal, the problem is transformed to the standard symmetric one
// C ψ = λ ψ with C = M^{-1/2} L M^{-1/2} and ψ = M^{1/2} φ; then
// (C − σI)^{-1} = M^{1/2} (L − σM)^{-1} M^{1/2}, one CHOLMOD solve and two diagonal scalings per
// Lanczos step. The Lanczos basis is Euclidean-orthonormal in ψ, hence Φ = M^{-1/2} Ψ is
// M-orthonormal (ΦᵀMΦ = I) without any B-inner products (SymGEigsShiftSolver would pay an M
// product for every inner product and norm of its reorthogonalisation).

#include <vector>

#include <Eigen/Core>

#include "core/laplacian.hpp"

namespace srd {

class CholeskyAnalysis;

struct SpectrumOptions {
  // Number of eigenpairs, the constant one (λ₀ ≈ 0) included. This is the lower-level default of
  // laplacian_spectrum on its own, sized for HKS times down to 0.1/λ₁; the shape features use 20
  // (FeatureOptions::spectrum, core/features.hpp, with the measurement that picked it), which is
  // the default of every command and of srd-server. 50 pairs keep the HKS truncation below 1e-6
  // down to 0.3/λ₁ on SHREC'07 human 8 (measurements: docs/results_notes.md, "The spectrum").
  int num_eigenpairs = 50;
  // σ = shift / area, area = Σ M_ii: eigenvalues scale as 1/area, so the shift is given in area-1
  // units and the convergence is the same whatever the mesh's scale. Negative so L − σM is SPD;
  // small against λ₁ (≈ 25 on the unit-area sphere, 4-8 on SHREC'07 shapes) so the transformed
  // spectrum 1/(λ − σ) keeps the wanted eigenvalues well separated. Measured on human 8, 50
  // pairs: −1e-4 loses accuracy (residual 3e-9, ΦᵀMΦ − I 1e-12), −1e-2 gives 7e-11 and 2e-14,
  // −1 and −10 are as accurate and no faster.
  double shift = -1e-2;
  // Lanczos computes num_eigenpairs + guard_eigenpairs pairs and returns the smallest
  // num_eigenpairs. From one start vector the copies of a multiple eigenvalue enter the Krylov
  // space only through rounding, and Lanczos can stop before the last copy of a cluster at the
  // end of the wanted set has emerged, returning a pair of the next cluster in its place
  // (measured on the unit-area icosphere(4) against a 160-pair reference: without a guard 5 of
  // 31 k in [10, 100] lost a copy to the next cluster — k = 49 returned λ = 688 for the fifth
  // λ = 519.6 —, with a guard of 5 one did (k = 52), with 10 none of all 91 k (three swaps
  // between sub-clusters 0.1 % apart remained), with 15 every k matched the reference).
  // Exact multiplicities come from symmetric generated shapes; scans rarely have them.
  int guard_eigenpairs = 10;
  // Lanczos subspace dimension; 0 picks min(V, max(2·nev + 1, nev + 20)) for the nev pairs
  // computed (num_eigenpairs + guard): Spectra's advice, and smaller values measured no faster.
  int ncv = 0;
  // Spectra's relative convergence tolerance on the Ritz values of (C − σI)^{-1}.
  double tolerance = 1e-10;
  int max_iterations = 1000;  // Lanczos restarts
};

struct Spectrum {
  Eigen::VectorXd eigenvalues;   // ascending, eigenvalues[0] ≈ 0; Rayleigh quotients φᵀLφ
  Eigen::MatrixXd eigenvectors;  // V × k, column i belongs to eigenvalues[i]; ΦᵀMΦ = I
  int num_operations = 0;        // Lanczos operator applications (CHOLMOD solves)
  int num_restarts = 0;          // Spectra's restart iterations
};

// The smallest options.num_eigenpairs eigenpairs of L φ = λ M φ. M must be diagonal with a
// positive diagonal (a vertex without area has no mass: remove unreferenced vertices first).
// Deterministic: Spectra's fixed-seed initial vector is used. Throws srd::Error
// kInvalidArgument for bad sizes or options, kNotPositiveDefinite when L − σM cannot be
// factored, kInternal when Lanczos does not converge within options.max_iterations.
// `analysis`, when given, is a CholeskyAnalysis of L's pattern (which L − σM has): the shifted
// operator is then only factorized numerically, with the same result (core/cholesky.hpp).
Spectrum laplacian_spectrum(const SparseMatrix& L, const SparseMatrix& M,
                            const SpectrumOptions& options = {},
                            const CholeskyAnalysis* analysis = nullptr);

// Heat kernel signature k_t(x) = Σ_i exp(−λ_i t) φ_i(x)² over the pairs in `spectrum`, t > 0.
Eigen::VectorXd heat_kernel_signature(const Spectrum& spectrum, double t);

// The same for several times: column j is k_{times[j]}. One V × k by k × |times| product.
Eigen::MatrixXd heat_kernel_signature(const Spectrum& spectrum, const std::vector<double>& times);

}  // namespace srd
