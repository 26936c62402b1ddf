#include "core/embedding.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <numbers>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/geodesic.hpp"
#include "core/laplacian.hpp"
#include "core/sampling.hpp"
#include "core/shapes.hpp"
#include "core/spectrum.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

// docs/design.md §4's sparse-point distance matrix of a humanoid pose (HKS at t = 1/λ₁, 100 points).
// 0: zero pose; 1, 2: bent (the poses of sampling_test); cached, about 1 s each.
const Eigen::MatrixXd& humanoid_sparse_distances(int pose) {
  static std::map<int, Eigen::MatrixXd> cache;
  auto it = cache.find(pose);
  if (it != cache.end()) return it->second;
  HumanoidOptions options;
  if (pose == 1) {
    options.pose.left_shoulder = 0.6, options.pose.right_shoulder = -0.4;
    options.pose.left_elbow = 0.8, options.pose.left_hip = 0.5, options.pose.right_knee = 0.7;
  } else if (pose == 2) {
    options.pose.left_shoulder = -0.3, options.pose.right_shoulder = 0.8;
    options.pose.right_elbow = 0.6, options.pose.left_hip = 0.3, options.pose.right_hip = -0.4;
    options.pose.left_knee = 0.5;
  }
  const Mesh mesh = testing::normalised(humanoid(options)).mesh;
  const SparseMatrix L = cotangent_laplacian(mesh), M = mass_matrix(mesh);
  const Spectrum spectrum = laplacian_spectrum(L, M);
  const Eigen::VectorXd hks = heat_kernel_signature(spectrum, 1.0 / spectrum.eigenvalues[1]);
  const HeatMethodDistance geodesics(mesh, L, M);
  return cache.emplace(pose, sparse_points(mesh, hks, geodesics).distances).first->second;
}

// n points evenly on a circle of length 1: W is circulant, so its eigenvalues are the cosine
// sums μ_k = Σ_m w(d_m) cos(2πkm/n), k = 0 … n−1 (μ_k = μ_{n−k}), the largest μ₀ (the constant
// eigenvector). The embedding's are the next six in descending order. Some μ_k are negative
// (here μ₂ = −0.094): a Gaussian of geodesic distances need not be positive semi-definite.
TEST(JainZhangEmbedding, CirculantSpectrumOfACircle) {
  constexpr int n = 12;
  Eigen::MatrixXd d(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) d(i, j) = std::min(std::abs(i - j), n - std::abs(i - j)) / double(n);
  const SpectralEmbedding e = jain_zhang_embedding(d);
  // The 66 pair distances are 12 each of 1/12 … 5/12 and 6 of 6/12: the 33rd and 34th are 3/12.
  EXPECT_DOUBLE_EQ(e.sigma, 0.25);
  auto mu = [&](int k) {
    double sum = 0;
    for (int m = 0; m < n; ++m) {
      const double dm = std::min(m, n - m) / double(n);
      sum += std::exp(-dm * dm / (2 * e.sigma * e.sigma)) * std::cos(2 * std::numbers::pi * k * m / n);
    }
    return sum;
  };
  std::vector<double> all;
  for (int k = 0; k < n; ++k) all.push_back(mu(k));
  std::sort(all.rbegin(), all.rend());
  EXPECT_DOUBLE_EQ(all[0], mu(0));
  ASSERT_EQ(e.eigenvalues.size(), 6);
  ASSERT_EQ(e.coordinates.rows(), n);
  ASSERT_EQ(e.coordinates.cols(), 6);
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(e.eigenvalues[j], all[static_cast<size_t>(j) + 1], 1e-12) << j;
  // Columns orthogonal, with squared length |λ| (unit eigenvectors scaled by sqrt|λ|).
  const Eigen::MatrixXd gram = e.coordinates.transpose() * e.coordinates;
  const Eigen::MatrixXd expected = e.eigenvalues.cwiseAbs().asDiagonal();
  EXPECT_LT((gram - expected).cwiseAbs().maxCoeff(), 1e-12);
  // An explicit σ is used as given.
  EmbeddingOptions options;
  options.sigma = 0.1;
  options.dimensions = 3;
  const SpectralEmbedding narrow = jain_zhang_embedding(d, options);
  EXPECT_EQ(narrow.sigma, 0.1);
  EXPECT_EQ(narrow.coordinates.cols(), 3);
}

// Measured on the humanoid's 100 sparse points: σ = 0.584, eigenvalues 14.9, 10.1, 6.86, 3.17,
// 1.67, 0.90 (descending, positive).
TEST(JainZhangEmbedding, EigenvaluesDescendAndArePositiveOnHumanoid) {
  const SpectralEmbedding e = jain_zhang_embedding(humanoid_sparse_distances(0));
  std::cout << "humanoid: sigma " << e.sigma << ", eigenvalues " << e.eigenvalues.transpose() << "\n";
  for (int j = 1; j < e.eigenvalues.size(); ++j) EXPECT_GE(e.eigenvalues[j - 1], e.eigenvalues[j]);
  EXPECT_GT(e.eigenvalues.minCoeff(), 0.0);
}

// Renumbering the points renumbers the embedding: row i of the permuted embedding is row
// perm[i] of the original, up to one sign per column (the eigenvalues of the humanoid's first
// seven are distinct, so no rotation within an eigenspace). Measured: coordinates and embedding
// distances both differ by 3e-15 to 5e-15.
TEST(JainZhangEmbedding, EquivariantUnderPermutationOfThePoints) {
  const Eigen::MatrixXd& d = humanoid_sparse_distances(0);
  const Eigen::Index n = d.rows();
  std::vector<int> perm(static_cast<size_t>(n));
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937 rng(5);
  std::shuffle(perm.begin(), perm.end(), rng);
  Eigen::MatrixXd permuted(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) permuted(i, j) = d(perm[static_cast<size_t>(i)], perm[static_cast<size_t>(j)]);

  const SpectralEmbedding a = jain_zhang_embedding(d);
  const SpectralEmbedding b = jain_zhang_embedding(permuted);
  EXPECT_EQ(a.sigma, b.sigma);  // the median of the same multiset
  EXPECT_LT((a.eigenvalues - b.eigenvalues).cwiseAbs().maxCoeff(), 1e-12 * a.eigenvalues[0]);
  double worst = 0, worst_distance = 0;
  for (Eigen::Index c = 0; c < a.coordinates.cols(); ++c) {
    double same = 0, flipped = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double x = a.coordinates(perm[static_cast<size_t>(i)], c), y = b.coordinates(i, c);
      same = std::max(same, std::abs(x - y));
      flipped = std::max(flipped, std::abs(x + y));
    }
    worst = std::max(worst, std::min(same, flipped));
  }
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      worst_distance = std::max(worst_distance,
          std::abs((a.coordinates.row(perm[static_cast<size_t>(i)]) - a.coordinates.row(perm[static_cast<size_t>(j)])).norm() -
                   (b.coordinates.row(i) - b.coordinates.row(j)).norm()));
  std::cout << "permutation: coordinates differ by " << worst << ", embedding distances by "
            << worst_distance << "\n";
  EXPECT_LT(worst, 1e-10);
  EXPECT_LT(worst_distance, 1e-10);
}

// The embedding is built from geodesic distances, so a near-isometric re-posing changes it
// little, though the sparse points themselves move (the cover follows the HKS order, which the
// pose perturbs). Measured relative eigenvalue differences to the zero pose: at most 2.6% (pose
// 1) and 6.8% (pose 2, the fourth eigenvalue); σ within 1.1%.
TEST(JainZhangEmbedding, NearlyInvariantUnderRePosing) {
  const SpectralEmbedding rest = jain_zhang_embedding(humanoid_sparse_distances(0));
  for (int pose = 1; pose <= 2; ++pose) {
    const SpectralEmbedding bent = jain_zhang_embedding(humanoid_sparse_distances(pose));
    const Eigen::VectorXd relative =
        ((bent.eigenvalues - rest.eigenvalues).array() / rest.eigenvalues.array()).abs();
    std::cout << "pose " << pose << ": sigma " << bent.sigma << " (rest " << rest.sigma
              << "), relative eigenvalue differences " << relative.transpose() << "\n";
    EXPECT_LT(relative.maxCoeff(), 0.1) << "pose " << pose;
    EXPECT_NEAR(bent.sigma, rest.sigma, 0.05 * rest.sigma);
  }
}

TEST(JainZhangEmbedding, RejectsBadInput) {
  auto expect_invalid = [](const Eigen::MatrixXd& d, EmbeddingOptions options = {}) {
    try {
      jain_zhang_embedding(d, options);
      ADD_FAILURE() << "no error for\n" << d;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
    }
  };
  Eigen::MatrixXd d(8, 8);
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) d(i, j) = std::abs(i - j);
  expect_invalid(d.topRows(7));                   // not square
  expect_invalid(d.topLeftCorner(6, 6));          // 6 points cannot give 6 non-constant dimensions
  Eigen::MatrixXd asymmetric = d;
  asymmetric(1, 2) += 0.5;
  expect_invalid(asymmetric);
  Eigen::MatrixXd negative = d;
  negative(1, 2) = negative(2, 1) = -1;
  expect_invalid(negative);
  Eigen::MatrixXd nan = d;
  nan(3, 4) = nan(4, 3) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(nan);
  expect_invalid(Eigen::MatrixXd::Zero(8, 8));   // median 0, no σ given
  EmbeddingOptions bad_sigma;
  bad_sigma.sigma = -1;
  expect_invalid(d, bad_sigma);
  EmbeddingOptions zero_dimensions;
  zero_dimensions.dimensions = 0;
  expect_invalid(d, zero_dimensions);
}

}  // namespace
}  // namespace srd
