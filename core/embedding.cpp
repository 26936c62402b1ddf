#include "core/embedding.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "core/error.hpp"

namespace srd {

namespace {

double median_pairwise_distance(const Eigen::MatrixXd& distances) {
  std::vector<double> pairs;
  const Eigen::Index n = distances.rows();
  pairs.reserve(static_cast<size_t>(n * (n - 1) / 2));
  for (Eigen::Index j = 1; j < n; ++j)
    for (Eigen::Index i = 0; i < j; ++i) pairs.push_back(distances(i, j));
  const auto middle = pairs.begin() + static_cast<std::ptrdiff_t>(pairs.size() / 2);
  std::nth_element(pairs.begin(), middle, pairs.end());
  if (pairs.size() % 2 == 1) return *middle;
  return 0.5 * (*middle + *std::max_element(pairs.begin(), middle));
}

}  // namespace

SpectralEmbedding jain_zhang_embedding(const Eigen::MatrixXd& distances,
                                       const EmbeddingOptions& options) {
  const Eigen::Index n = distances.rows();
  if (distances.cols() != n)
    throw invalid_argument("jain_zhang_embedding: the distance matrix is " + std::to_string(n) +
                           " x " + std::to_string(distances.cols()) + ", not square");
  if (options.dimensions < 1 || n < options.dimensions + 1)
    throw invalid_argument("jain_zhang_embedding: " + std::to_string(options.dimensions) +
                           " dimensions need at least " + std::to_string(options.dimensions + 1) +
                           " points, got " + std::to_string(n));
  if (!distances.allFinite() || (distances.array() < 0).any())
    throw invalid_argument("jain_zhang_embedding: distances must be finite and non-negative");
  const double scale = distances.cwiseAbs().maxCoeff();
  if ((distances - distances.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw invalid_argument("jain_zhang_embedding: the distance matrix is not symmetric; "
                           "symmetrise it first, (D + Dᵀ)/2");
  if (!(options.sigma >= 0) || !std::isfinite(options.sigma))
    throw invalid_argument("jain_zhang_embedding: sigma must be ≥ 0 (0: the median), got " +
                           std::to_string(options.sigma));

  SpectralEmbedding embedding;
  embedding.sigma = options.sigma > 0 ? options.sigma : median_pairwise_distance(distances);
  if (!(embedding.sigma > 0))
    throw invalid_argument("jain_zhang_embedding: the median pairwise distance is 0; give sigma");

  // The diagonal is exp(0) = 1 whatever the input's diagonal holds (a point is at distance 0
  // from itself).
  Eigen::MatrixXd W = (-distances.array().square() / (2 * embedding.sigma * embedding.sigma)).exp().matrix();
  W.diagonal().setOnes();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(W);
  if (solver.info() != Eigen::Success)
    throw Error(ErrorKind::kInternal, "jain_zhang_embedding: the eigensolver did not converge");

  // Eigen sorts ascending: the largest is column n−1 (skipped), then n−2, n−3, ...
  const int d = options.dimensions;
  embedding.coordinates.resize(n, d);
  embedding.eigenvalues.resize(d);
  for (int j = 0; j < d; ++j) {
    const Eigen::Index column = n - 2 - j;
    const double lambda = solver.eigenvalues()[column];
    embedding.eigenvalues[j] = lambda;
    // |λ|: W of geodesic distances need not be positive semi-definite (on 12 points of a circle
    // some eigenvalues are negative, tests/embedding_test.cpp); the six used are positive on
    // the humanoid, the absolute value only keeps the root real when they are not.
    embedding.coordinates.col(j) = solver.eigenvectors().col(column) * std::sqrt(std::abs(lambda));
  }
  return embedding;
}

}  // namespace srd
