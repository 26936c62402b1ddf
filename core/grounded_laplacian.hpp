#pragma once
// GroundedLaplacian: the one factorization of docs/design.md §2. The cotangent Laplacian L is singular
// (constants are its kernel); removing the row and column of one ground vertex r leaves L_r,
// SPD on a connected mesh. One CHOLMOD factorization of L_r then serves every Poisson solve on
// the mesh: harmonic fields for all pairs of a source set, and the heat method's last step.

#include <Eigen/Core>

#include "core/cholesky.hpp"
#include "core/laplacian.hpp"

namespace srd {

class GroundedLaplacian {
 public:
  // Factors L_r. Throws kNotPositiveDefinite on a disconnected mesh.
  explicit GroundedLaplacian(const SparseMatrix& L, int ground = 0,
                             const CholeskyOptions& options = {});

  // X (V × k) with X(r, ·) = 0 and L_r X_r = B_r for every column: B's row r is not used. For a
  // column with zero sum, L X = B holds exactly on the full mesh.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;

  // Green's-function columns g_s with L g_s = e_s − e_r (docs/design.md §2), one column per source, in
  // ONE multi-column solve.
  Eigen::MatrixXd unit_solves(const std::vector<int>& sources) const;

  int ground() const { return ground_; }
  int num_vertices() const { return num_vertices_; }
  const Cholesky& factor() const { return factor_; }

 private:
  int ground_;
  int num_vertices_;
  Cholesky factor_;
};

}  // namespace srd
