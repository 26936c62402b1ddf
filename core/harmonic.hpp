#pragma once
// Harmonic fields for all pairs of a source set from ONE factorization (docs/design.md §2).
//
// The paper solves L f = 0 on V∖{p, q} with f(p) = 0, f(q) = 1, one factorization per pair. Here
// the grounded Laplacian is factored once; one multi-column solve gives g_s with
// L g_s = e_s − e_r for every source s; for a pair, h = g_q − g_p satisfies L h = e_q − e_p and
//   f_pq = (h − h(p)) / (h(q) − h(p)),   h(q) − h(p) = hᵀ L h > 0,
// which is the Dirichlet solution exactly.

#include <vector>

#include <Eigen/Core>

#include "core/grounded_laplacian.hpp"

namespace srd {

class HarmonicFields {
 public:
  // One multi-column solve with |sources| right-hand sides on an existing factorization.
  HarmonicFields(const GroundedLaplacian& poisson, std::vector<int> sources);

  // f_pq for sources a and b given by their position in `sources()`: f = 0 at sources()[a],
  // 1 at sources()[b], harmonic elsewhere.
  Eigen::VectorXd field(int a, int b) const;

  // h(q) − h(p) for the pair: f_pq = (g_q − g_p − h(p)) / this. Positive.
  double pair_scale(int a, int b) const;

  const std::vector<int>& sources() const { return sources_; }
  int num_sources() const { return static_cast<int>(sources_.size()); }
  // The Green's columns g_s (V × |S|).
  const Eigen::MatrixXd& green() const { return green_; }

 private:
  std::vector<int> sources_;
  Eigen::MatrixXd green_;
};

// The paper's way, one factorization for the one pair: the Dirichlet problem on V∖{p, q}
// solved directly. For validation (tests) only.
Eigen::VectorXd harmonic_field_dirichlet(const SparseMatrix& L, int p, int q);

}  // namespace srd
