#include "core/harmonic.hpp"

#include <string>

#include "core/error.hpp"

namespace srd {

HarmonicFields::HarmonicFields(const GroundedLaplacian& poisson, std::vector<int> sources)
    : sources_(std::move(sources)), green_(poisson.unit_solves(sources_)) {
  for (size_t a = 0; a < sources_.size(); ++a)
    for (size_t b = a + 1; b < sources_.size(); ++b)
      if (sources_[a] == sources_[b])
        throw invalid_argument("source vertex " + std::to_string(sources_[a]) +
                               " is given twice; the points of a tuple must be distinct");
}

double HarmonicFields::pair_scale(int a, int b) const {
  const int p = sources_[a], q = sources_[b];
  return (green_(q, b) - green_(q, a)) - (green_(p, b) - green_(p, a));
}

Eigen::VectorXd HarmonicFields::field(int a, int b) const {
  const int p = sources_[a];
  const Eigen::VectorXd h = green_.col(b) - green_.col(a);
  return (h.array() - h[p]) / pair_scale(a, b);
}

Eigen::VectorXd harmonic_field_dirichlet(const SparseMatrix& L, int p, int q) {
  const int n = static_cast<int>(L.rows());
  if (p == q || p < 0 || q < 0 || p >= n || q >= n)
    throw invalid_argument("Dirichlet pair (" + std::to_string(p) + ", " + std::to_string(q) +
                           ") is invalid for " + std::to_string(n) + " vertices");
  // Unknowns: every vertex but p and q. L_II f_I = −L_Iq · 1 (f(p) = 0 contributes nothing).
  std::vector<int> index(n, -1);
  int m = 0;
  for (int v = 0; v < n; ++v)
    if (v != p && v != q) index[v] = m++;
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(m);
  for (int col = 0; col < L.outerSize(); ++col)
    for (SparseMatrix::InnerIterator it(L, col); it; ++it) {
      const int row = static_cast<int>(it.row());
      if (index[row] < 0) continue;
      if (index[col] >= 0) triplets.emplace_back(index[row], index[col], it.value());
      else if (col == q) rhs[index[row]] -= it.value();
    }
  SparseMatrix A(m, m);
  A.setFromTriplets(triplets.begin(), triplets.end());
  const Eigen::VectorXd x = Cholesky(A).solve(rhs);
  Eigen::VectorXd f(n);
  for (int v = 0; v < n; ++v) f[v] = index[v] >= 0 ? x[index[v]] : (v == q ? 1.0 : 0.0);
  return f;
}

}  // namespace srd
