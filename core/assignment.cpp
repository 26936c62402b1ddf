#include "core/assignment.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "core/error.hpp"

namespace srd {

std::vector<int> min_cost_assignment(const Eigen::MatrixXd& cost) {
  const int n = static_cast<int>(cost.rows());
  const int m = static_cast<int>(cost.cols());
  if (n > m)
    throw invalid_argument("min_cost_assignment: " + std::to_string(n) + " rows but only " +
                           std::to_string(m) + " columns; each row needs its own column");
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(cost(i, j)))
        throw invalid_argument("min_cost_assignment: cost(" + std::to_string(i) + ", " +
                               std::to_string(j) + ") is " + std::to_string(cost(i, j)) +
                               ", costs must be finite");
  if (n == 0) return {};

  // Rows and columns are 1-based here; column 0 is the virtual start of every augmenting path.
  // u, v: dual potentials, u_i + v_j ≤ cost(i, j) with equality on assigned pairs, so every
  // reduced cost is ≥ 0 and the path search is Dijkstra's. row_of[j]: the row holding column j
  // (0: free). way[j]: the previous column on the shortest alternating path to j. slack[j]: that
  // path's reduced length.
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  Eigen::VectorXd u = Eigen::VectorXd::Zero(n + 1), v = Eigen::VectorXd::Zero(m + 1);
  Eigen::VectorXi row_of = Eigen::VectorXi::Zero(m + 1), way = Eigen::VectorXi::Zero(m + 1);
  Eigen::VectorXd slack(m + 1);
  Eigen::Matrix<bool, Eigen::Dynamic, 1> used(m + 1);

  for (int row = 1; row <= n; ++row) {
    row_of[0] = row;
    int j0 = 0;
    slack.setConstant(kInfinity);
    used.setConstant(false);
    do {  // grow the shortest-path tree by one column per step until a free column is reached
      used[j0] = true;
      const int i0 = row_of[j0];
      double delta = kInfinity;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double reduced = cost(i0 - 1, j - 1) - u[i0] - v[j];
        if (reduced < slack[j]) {
          slack[j] = reduced;
          way[j] = j0;
        }
        // Strict <: among equal slacks the lowest column wins (the header's tie rule).
        if (slack[j] < delta) {
          delta = slack[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[row_of[j]] += delta;
          v[j] -= delta;
        } else {
          slack[j] -= delta;
        }
      }
      j0 = j1;
    } while (row_of[j0] != 0);
    do {  // augment: shift the rows one step along the alternating path back to column 0
      const int j1 = way[j0];
      row_of[j0] = row_of[j1];
      j0 = j1;
    } while (j0 != 0);
  }

  std::vector<int> assignment(static_cast<size_t>(n), -1);
  for (int j = 1; j <= m; ++j)
    if (row_of[j] != 0) assignment[static_cast<size_t>(row_of[j] - 1)] = j - 1;
  return assignment;
}

}  // namespace srd
