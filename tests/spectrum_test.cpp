#include "core/spectrum.hpp"

#include <cmath>
#include <functional>
#include <numbers>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "core/cholesky.hpp"
#include "core/error.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

using testing::Operators;
using testing::unit_area;

double max_m_orthonormality_error(const Spectrum& s, const SparseMatrix& M) {
  Eigen::MatrixXd gram = s.eigenvectors.transpose() * (M * s.eigenvectors);
  gram.diagonal().array() -= 1.0;
  return gram.cwiseAbs().maxCoeff();
}

// max_i ‖Lφ_i − λ_i Mφ_i‖ / ‖λ_i Mφ_i‖ over the non-constant pairs (i ≥ 1).
double max_relative_residual(const Spectrum& s, const SparseMatrix& L, const SparseMatrix& M) {
  const Eigen::MatrixXd M_phi = M * s.eigenvectors;
  const Eigen::MatrixXd R = L * s.eigenvectors - M_phi * s.eigenvalues.asDiagonal();
  double worst = 0.0;
  for (Eigen::Index i = 1; i < R.cols(); ++i)
    worst = std::max(worst, R.col(i).norm() / (s.eigenvalues[i] * M_phi.col(i).norm()));
  return worst;
}

// With a CholeskyAnalysis of L's pattern (core/features.cpp shares one with the heat method) the
// spectrum is bitwise the one from a fresh analysis: only the symbolic work is skipped.
TEST(LaplacianSpectrum, SharedAnalysisGivesBitwiseTheSameSpectrum) {
  const Mesh mesh = unit_area(humanoid({2, {}}).mesh);
  const Operators ops(mesh);
  SpectrumOptions options;
  options.num_eigenpairs = 20;
  const CholeskyAnalysis analysis(ops.L);
  const Spectrum fresh = laplacian_spectrum(ops.L, ops.M, options);
  const Spectrum shared = laplacian_spectrum(ops.L, ops.M, options, &analysis);
  EXPECT_EQ((fresh.eigenvalues.array() != shared.eigenvalues.array()).count(), 0);
  EXPECT_EQ((fresh.eigenvectors.array() != shared.eigenvectors.array()).count(), 0);
  EXPECT_EQ(fresh.num_operations, shared.num_operations);
  const CholeskyAnalysis other(remove_row_column(ops.L, 0));
  EXPECT_THROW(laplacian_spectrum(ops.L, ops.M, options, &other), Error);
}

// The unit-area sphere has radius R = 1/sqrt(4π), so λ = l(l+1)/R² = l(l+1)·4π with
// multiplicity 2l+1. Through l = 4: 1 + 3 + 5 + 7 + 9 = 25 pairs, a complete cluster at the end
// (cutting a cluster would leave the last pairs an arbitrary basis of it and slow Lanczos).
TEST(LaplacianSpectrum, UnitAreaSphereHasSphericalHarmonicEigenvalues) {
  const Mesh sphere = unit_area(icosphere(4));  // 2,562 vertices
  const Operators ops(sphere);
  SpectrumOptions options;
  options.num_eigenpairs = 25;
  const Spectrum s = laplacian_spectrum(ops.L, ops.M, options);
  ASSERT_EQ(s.eigenvalues.size(), 25);
  ASSERT_EQ(s.eigenvectors.rows(), sphere.num_vertices());
  ASSERT_EQ(s.eigenvectors.cols(), 25);

  // Measured |λ₀| = 8.7e-14 (rounding of L·1 = 0).
  EXPECT_LT(std::abs(s.eigenvalues[0]), 1e-10);
  for (Eigen::Index i = 1; i < s.eigenvalues.size(); ++i)
    EXPECT_LE(s.eigenvalues[i - 1], s.eigenvalues[i]);
  // Discretisation error at subdivision 4, measured max relative error per cluster:
  // l=1 1.2e-3, l=2 2.6e-3, l=3 4.8e-3, l=4 7.9e-3 (it grows like l², halves per subdivision).
  // The cluster spreads are ≤ 5.0e-4 relative, far below the gaps between clusters (≥ 66 %),
  // so each eigenvalue lying within the tolerance of its l proves the multiplicities 2l+1.
  const double tolerance[] = {0.0, 2.5e-3, 5e-3, 1e-2, 1.5e-2};
  int i = 1;
  for (int l = 1; l <= 4; ++l) {
    const double exact = l * (l + 1) * 4.0 * std::numbers::pi;
    for (int m = 0; m < 2 * l + 1; ++m, ++i)
      EXPECT_NEAR(s.eigenvalues[i] / exact, 1.0, tolerance[l]) << "l = " << l << ", pair " << i;
  }
  // Measured 2.9e-13 and 4.6e-11.
  EXPECT_LT(max_m_orthonormality_error(s, ops.M), 1e-8);
  EXPECT_LT(max_relative_residual(s, ops.L, ops.M), 1e-8);
}

// Against a dense reference (LAPACK-style tridiagonalisation of the M-reduced problem). The
// humanoid's spectrum is simple, so eigenvectors are compared as well, up to sign; the sphere's is
// degenerate, so only eigenvalues are.
// SpectrumOptions::guard_eigenpairs: without the guard, Lanczos stopped on icosphere(4) with
// only four of the five copies of λ = 519.6 (l = 6) for k = 49 and returned λ = 688 (l = 7) in
// place of the fifth; k = 52 lost a copy with a guard of 5. With the default guard the l = 6
// cluster is whole.
TEST(LaplacianSpectrum, KeepsEveryCopyOfAMultipleEigenvalue) {
  const Operators ops(unit_area(icosphere(4)));
  for (const int k : {49, 52}) {
    SpectrumOptions options;
    options.num_eigenpairs = k;
    const Spectrum s = laplacian_spectrum(ops.L, ops.M, options);
    // Through l = 6 there are 49 pairs, all below 1.02 · 42 · 4π; the l = 7 cluster is at
    // 688-691 (56 · 4π = 703.7 on the smooth sphere).
    const double l6 = 42 * 4.0 * std::numbers::pi, l7 = 56 * 4.0 * std::numbers::pi;
    for (int i = 0; i < 49; ++i)
      EXPECT_LT(s.eigenvalues[i], 1.02 * l6) << "k = " << k << ", pair " << i;
    for (int i = 49; i < k; ++i)
      EXPECT_NEAR(s.eigenvalues[i] / l7, 1.0, 0.03) << "k = " << k << ", pair " << i;
  }
}

TEST(LaplacianSpectrum, EqualsDenseGeneralizedSolve) {
  const Mesh meshes[] = {unit_area(icosphere(2)),                       // 162 vertices
                         testing::normalised(humanoid({1, {}}).mesh)};  // ~900 vertices
  for (int which = 0; which < 2; ++which) {
    SCOPED_TRACE(which == 0 ? "icosphere(2)" : "humanoid, subdivision 1");
    const Operators ops(meshes[which]);
    SpectrumOptions options;
    options.num_eigenpairs = 20;
    const Spectrum s = laplacian_spectrum(ops.L, ops.M, options);
    const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> reference{
        Eigen::MatrixXd(ops.L), Eigen::MatrixXd(ops.M)};
    ASSERT_EQ(reference.info(), Eigen::Success);
    // Measured max relative differences: sphere 2.3e-14, humanoid 5.5e-13. λ₀: the dense solver's
    // own is −7.9e-12 on the humanoid, so the null eigenvalue is compared absolutely.
    EXPECT_NEAR(s.eigenvalues[0], reference.eigenvalues()[0], 1e-9 * reference.eigenvalues()[1]);
    for (int i = 1; i < 20; ++i)
      EXPECT_NEAR(s.eigenvalues[i] / reference.eigenvalues()[i], 1.0, 1e-8) << "pair " << i;
    if (which == 1) {
      // Measured min |cos| = 1 − 1e-12 (the eigengaps are ≥ 1 % here).
      for (int i = 0; i < 20; ++i)
        EXPECT_NEAR(std::abs(s.eigenvectors.col(i).dot(ops.M * reference.eigenvectors().col(i))),
                    1.0, 1e-8)
            << "pair " << i;
    }
  }
}

// Default options (the pipeline's) on the generated humanoid, 14,466 vertices when measured.
TEST(LaplacianSpectrum, DefaultOptionsAreMOrthonormalWithSmallResiduals) {
  const Mesh mesh = testing::normalised(humanoid().mesh);
  const Operators ops(mesh);
  const Spectrum s = laplacian_spectrum(ops.L, ops.M);
  ASSERT_EQ(s.eigenvalues.size(), SpectrumOptions{}.num_eigenpairs);
  EXPECT_LT(std::abs(s.eigenvalues[0]), 1e-10 * s.eigenvalues[1]);
  EXPECT_GT(s.eigenvalues[1], 0.0);
  for (Eigen::Index i = 1; i < s.eigenvalues.size(); ++i)
    EXPECT_LE(s.eigenvalues[i - 1], s.eigenvalues[i]);
  EXPECT_LT(max_m_orthonormality_error(s, ops.M), 1e-8);
  EXPECT_LT(max_relative_residual(s, ops.L, ops.M), 1e-8);
  // The constant pair: φ₀ = ±1/sqrt(area) = ±1 on an area-1 mesh.
  EXPECT_NEAR(s.eigenvectors.col(0).cwiseAbs().minCoeff(), 1.0, 1e-8);
  EXPECT_NEAR(s.eigenvectors.col(0).cwiseAbs().maxCoeff(), 1.0, 1e-8);
}

TEST(LaplacianSpectrum, IsDeterministic) {
  const Operators ops(unit_area(icosphere(3)));
  SpectrumOptions options;
  options.num_eigenpairs = 30;
  const Spectrum a = laplacian_spectrum(ops.L, ops.M, options);
  const Spectrum b = laplacian_spectrum(ops.L, ops.M, options);
  EXPECT_EQ(a.eigenvalues, b.eigenvalues);  // bitwise: Spectra's start vector has a fixed seed
  EXPECT_EQ(a.eigenvectors, b.eigenvectors);
}

// The shift is given in area-1 units (σ = shift / area), so scaling the mesh scales the
// eigenvalues by 1/s² and nothing else changes.
TEST(LaplacianSpectrum, EigenvaluesScaleWithInverseArea) {
  const Mesh mesh = testing::normalised(humanoid({1, {}}).mesh);
  Mesh larger = mesh;
  larger.vertices *= 10.0;
  const Operators a(mesh), b(larger);
  SpectrumOptions options;
  options.num_eigenpairs = 20;
  const Spectrum sa = laplacian_spectrum(a.L, a.M, options);
  const Spectrum sb = laplacian_spectrum(b.L, b.M, options);
  for (int i = 1; i < 20; ++i)
    EXPECT_NEAR(sb.eigenvalues[i] * 100.0 / sa.eigenvalues[i], 1.0, 1e-9);
}

TEST(LaplacianSpectrum, RejectsBadInput) {
  const Operators ops(unit_area(icosphere(1)));  // 42 vertices
  SpectrumOptions too_many;
  too_many.num_eigenpairs = 42;
  SpectrumOptions positive_shift;
  positive_shift.num_eigenpairs = 10;
  positive_shift.shift = 1.0;
  SparseMatrix not_lumped = ops.M;
  not_lumped.coeffRef(1, 0) = 0.01;
  SparseMatrix massless = ops.M;
  massless.coeffRef(5, 5) = 0.0;
  SpectrumOptions ten;
  ten.num_eigenpairs = 10;
  for (auto run : std::vector<std::function<void()>>{
           [&] { laplacian_spectrum(ops.L, ops.M, too_many); },
           [&] { laplacian_spectrum(ops.L, ops.M, positive_shift); },
           [&] { laplacian_spectrum(ops.L, not_lumped, ten); },
           [&] { laplacian_spectrum(ops.L, massless, ten); },
           [&] { laplacian_spectrum(ops.L, SparseMatrix(41, 41), ten); }}) {
    try {
      run();
      ADD_FAILURE() << "expected srd::Error";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
    }
  }
}

// The heat kernel signature decreases strictly in t at every vertex: k_t(x) = Σ e^{−λt} φ(x)²
// with λ₀ = 0 and some λ_i > 0 with φ_i(x) ≠ 0. Times from 0.1/λ₁ to 10/λ₁ (log-spaced): the
// largest ratio k_{t'}/k_t measured is 1 − 7.2e-8 (at the long times the constant term dominates).
TEST(HeatKernelSignature, DecreasesStrictlyInTime) {
  const Mesh mesh = testing::normalised(humanoid().mesh);
  const Operators ops(mesh);
  const Spectrum s = laplacian_spectrum(ops.L, ops.M);
  std::vector<double> times;
  for (int j = 0; j <= 20; ++j) times.push_back(0.1 / s.eigenvalues[1] * std::pow(100.0, j / 20.0));
  const Eigen::MatrixXd hks = heat_kernel_signature(s, times);
  ASSERT_EQ(hks.rows(), mesh.num_vertices());
  ASSERT_EQ(hks.cols(), 21);
  for (Eigen::Index j = 0; j + 1 < hks.cols(); ++j)
    EXPECT_TRUE((hks.col(j + 1).array() < hks.col(j).array()).all())
        << "between times " << j << " and " << j + 1;
  // The single-time overload is the same column (up to the product's summation order).
  EXPECT_LT((heat_kernel_signature(s, times[7]) - hks.col(7)).cwiseAbs().maxCoeff(),
            1e-14 * hks.col(7).maxCoeff());
  // As t grows, k_t → φ₀² = 1/area = 1.
  EXPECT_GT(hks.minCoeff(), 1.0);
}

// On the sphere every point is alike: HKS is constant up to the icosphere's irregularity
// (Σ_m Y_lm² is constant over a complete cluster l, the addition theorem). Measured
// (max − min)/mean at subdivision 4 with 49 pairs: 1.07e-3 at t = 1/λ₁, 1.05e-2 at t = 0.1/λ₁.
TEST(HeatKernelSignature, ConstantOnTheSphere) {
  const Operators ops(unit_area(icosphere(4)));
  SpectrumOptions options;
  options.num_eigenpairs = 49;  // through l = 6, a complete cluster
  const Spectrum s = laplacian_spectrum(ops.L, ops.M, options);
  const Eigen::MatrixXd hks =
      heat_kernel_signature(s, {1.0 / s.eigenvalues[1], 0.1 / s.eigenvalues[1]});
  const auto spread = [](const Eigen::VectorXd& h) {
    return (h.maxCoeff() - h.minCoeff()) / h.mean();
  };
  EXPECT_LT(spread(hks.col(0)), 2e-3);
  EXPECT_LT(spread(hks.col(1)), 1.5e-2);
}

TEST(HeatKernelSignature, RejectsNonPositiveTime) {
  const Operators ops(unit_area(icosphere(1)));
  SpectrumOptions options;
  options.num_eigenpairs = 4;
  const Spectrum s = laplacian_spectrum(ops.L, ops.M, options);
  EXPECT_THROW(heat_kernel_signature(s, 0.0), Error);
  EXPECT_THROW(heat_kernel_signature(s, std::vector<double>{1.0, -1.0}), Error);
}

}  // namespace
}  // namespace srd
