#include "core/grounded_laplacian.hpp"

#include <string>
#include <vector>

#include "core/error.hpp"

namespace srd {

namespace {
// L_r is SPD exactly when the mesh graph is connected. Check it on the pattern first: a
// disconnected mesh leaves a singular block whose last pivot is rounding noise of either sign,
// which a factorization alone cannot be trusted to report.
int connected_components(const SparseMatrix& L) {
  const int n = static_cast<int>(L.rows());
  std::vector<int> label(n, -1), stack;
  int components = 0;
  for (int start = 0; start < n; ++start) {
    if (label[start] >= 0) continue;
    label[start] = components;
    stack.push_back(start);
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      for (SparseMatrix::InnerIterator it(L, v); it; ++it)
        if (label[it.row()] < 0 && it.value() != 0) {
          label[it.row()] = components;
          stack.push_back(static_cast<int>(it.row()));
        }
    }
    ++components;
  }
  return components;
}

int checked_ground(const SparseMatrix& L, int ground) {
  if (ground < 0 || ground >= L.rows())
    throw invalid_argument("ground vertex " + std::to_string(ground) + " is out of range (" +
                           std::to_string(L.rows()) + " vertices)");
  if (const int components = connected_components(L); components != 1)
    throw Error(ErrorKind::kNotPositiveDefinite,
                "the grounded Laplacian is singular: the mesh has " + std::to_string(components) +
                    " connected components (keep one, e.g. with prepare_mesh)");
  return ground;
}
}  // namespace

GroundedLaplacian::GroundedLaplacian(const SparseMatrix& L, int ground,
                                     const CholeskyOptions& options)
    : ground_(checked_ground(L, ground)),
      num_vertices_(static_cast<int>(L.rows())),
      factor_(remove_row_column(L, ground_), options) {}

Eigen::MatrixXd GroundedLaplacian::solve(const Eigen::MatrixXd& B) const {
  const int n = num_vertices_, r = ground_;
  if (B.rows() != n)
    throw invalid_argument("right-hand side has " + std::to_string(B.rows()) + " rows, mesh has " +
                           std::to_string(n) + " vertices");
  // Blocks of zero rows are skipped: Eigen's block of an empty matrix offsets a null pointer
  // (UBSan: the ground vertex first or last, or no right-hand side).
  const int above = r, below = n - 1 - r;
  Eigen::MatrixXd reduced(n - 1, B.cols());
  if (B.cols() == 0) return Eigen::MatrixXd::Zero(n, 0);
  if (above > 0) reduced.topRows(above) = B.topRows(above);
  if (below > 0) reduced.bottomRows(below) = B.bottomRows(below);
  const Eigen::MatrixXd x = factor_.solve(reduced);
  Eigen::MatrixXd X(n, B.cols());
  if (above > 0) X.topRows(above) = x.topRows(above);
  X.row(r).setZero();
  if (below > 0) X.bottomRows(below) = x.bottomRows(below);
  return X;
}

Eigen::MatrixXd GroundedLaplacian::unit_solves(const std::vector<int>& sources) const {
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(num_vertices_, static_cast<Eigen::Index>(sources.size()));
  for (size_t c = 0; c < sources.size(); ++c) {
    const int s = sources[c];
    if (s < 0 || s >= num_vertices_)
      throw invalid_argument("source vertex " + std::to_string(s) + " is out of range (" +
                             std::to_string(num_vertices_) + " vertices)");
    B(s, static_cast<Eigen::Index>(c)) = 1.0;  // row r is dropped: the column for s = r is 0
  }
  return solve(B);
}

}  // namespace srd
