#include "client/eval/icd.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.hpp"

namespace srd::eval {

IntersectionConfiguration::IntersectionConfiguration(const Eigen::MatrixXd& distances,
                                                     const Eigen::VectorXd& mass,
                                                     const IcdOptions& options)
    : n_(static_cast<int>(distances.cols())), sigma_(options.sigma) {
  if (distances.rows() != mass.size())
    throw invalid_argument("ICD: distances have " + std::to_string(distances.rows()) +
                           " rows, the mass matrix " + std::to_string(mass.size()));
  if (n_ < 4) throw invalid_argument("ICD needs at least 4 points, got " + std::to_string(n_));
  if (!(sigma_ > 0)) throw invalid_argument("ICD: sigma must be positive");
  const int pairs = n_ * (n_ - 1) / 2;
  // Point-to-point distance d(a, b): the distance field of a read at b and of b read at a,
  // averaged (the heat method is not exactly symmetric).
  std::vector<int> points(n_);
  for (int i = 0; i < n_; ++i) {
    Eigen::Index v;
    distances.col(i).minCoeff(&v);  // the source is its column's minimum (0)
    points[i] = static_cast<int>(v);
  }
  Eigen::MatrixXd fuzzy(distances.rows(), pairs);
  for (int a = 0; a < n_; ++a)
    for (int b = a + 1; b < n_; ++b) {
      const double dab = 0.5 * (distances(points[b], a) + distances(points[a], b));
      const Eigen::ArrayXd excess = distances.col(a).array() + distances.col(b).array() - dab;
      fuzzy.col(pair_index(a, b)) = (-(excess / sigma_).square()).exp().matrix();
    }
  // I = Fᵀ M F over all pairs at once (entries of pairs sharing a point are never read).
  table_ = fuzzy.transpose() * mass.asDiagonal() * fuzzy;
}

int IntersectionConfiguration::pair_index(int a, int b) const {
  if (a > b) std::swap(a, b);
  return a * n_ - a * (a + 1) / 2 + (b - a - 1);
}

double IntersectionConfiguration::intersection(int a, int b, int c, int d) const {
  for (int x : {a, b, c, d})
    if (x < 0 || x >= n_) throw invalid_argument("ICD: point position " + std::to_string(x) + " out of range");
  if (a == b || a == c || a == d || b == c || b == d || c == d)
    throw invalid_argument("ICD: an intersection needs four distinct points");
  return table_(pair_index(a, b), pair_index(c, d));
}

double icd_cost(const IntersectionConfiguration& a, const IntersectionConfiguration& b,
                const std::vector<int>& perm) {
  const int n = a.num_points();
  if (b.num_points() != n || static_cast<int>(perm.size()) != n)
    throw invalid_argument("ICD: point sets and permutation differ in size");
  const double eps = 1e-3 * a.sigma() * a.sigma();
  double cost = 0;
  // Each unordered pair of disjoint pairs once: {ab, cd} with a < b, c < d, a < c.
  for (int p = 0; p < n; ++p)
    for (int q = p + 1; q < n; ++q)
      for (int r = p + 1; r < n; ++r)
        for (int s = r + 1; s < n; ++s) {
          if (r == q || s == q) continue;
          const double ia = a.intersection(p, q, r, s);
          const double ib = b.intersection(perm[p], perm[q], perm[r], perm[s]);
          cost += std::abs(ia - ib) / std::max({ia, ib, eps});
        }
  return cost;
}

}  // namespace srd::eval
