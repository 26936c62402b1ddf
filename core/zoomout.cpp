#include "core/zoomout.hpp"

#include <string>

#include <nanoflann.hpp>
#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd {

namespace {

using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixXf, -1, nanoflann::metric_L2_Simple>;

// The nearest neighbours of `queries` rows among `points` rows.
void nearest(const Eigen::MatrixXf& points, const Eigen::MatrixXf& queries, std::vector<int>& out) {
  const Tree tree(static_cast<int>(points.cols()), std::cref(points), 16);
  tbb::parallel_for(Eigen::Index{0}, queries.rows(), [&](Eigen::Index i) {
    const Eigen::VectorXf q = queries.row(i).transpose();
    Eigen::Index index = 0;
    float dist = 0;
    tree.query(q.data(), 1, &index, &dist);
    out[i] = static_cast<int>(index);
  });
}

// The target embedded through C: Φ_t[:, :k] Cᵀ, whose nearest row to Φ_s[i, :k] is T(i) (pyFM's
// FM_to_p2p; the same as Φ_s C against Φ_t when C is orthogonal).
Eigen::MatrixXf pulled_target(const Eigen::MatrixXd& c, const Eigen::MatrixXd& target_basis) {
  return (target_basis.leftCols(c.rows()) * c.transpose()).cast<float>();
}

}  // namespace

Eigen::MatrixXd zoomout_functional_map(const Eigen::MatrixXd& source_basis, const Eigen::VectorXd& source_mass,
                                       const Eigen::MatrixXd& target_basis, const std::vector<int>& map,
                                       const ZoomOutOptions& options) {
  const Eigen::Index ns = source_basis.rows(), nt = target_basis.rows();
  if (options.k_start < 1 || options.step < 1 || options.k_end < options.k_start)
    throw invalid_argument("zoomout: need 1 ≤ k_start ≤ k_end and step ≥ 1");
  if (source_basis.cols() < options.k_end || target_basis.cols() < options.k_end)
    throw invalid_argument("zoomout: bases have " + std::to_string(source_basis.cols()) + " and " +
                           std::to_string(target_basis.cols()) + " columns, k_end is " + std::to_string(options.k_end));
  if (source_mass.size() != ns || static_cast<Eigen::Index>(map.size()) != ns)
    throw invalid_argument("zoomout: the mass and the map need one entry per source vertex");
  for (int t : map)
    if (t < 0 || t >= nt) throw invalid_argument("zoomout: map entry " + std::to_string(t) + " out of range");

  // The working set: a stride through the source vertices, or all of them.
  std::vector<Eigen::Index> rows;
  const Eigen::Index stride = options.samples > 0 && ns > options.samples ? (ns + options.samples - 1) / options.samples : 1;
  for (Eigen::Index i = 0; i < ns; i += stride) rows.push_back(i);
  const Eigen::Index n = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd basis(n, source_basis.cols());
  Eigen::VectorXd mass(n);
  std::vector<int> image(n);
  for (Eigen::Index r = 0; r < n; ++r) {
    basis.row(r) = source_basis.row(rows[r]);
    mass[r] = source_mass[rows[r]];
    image[r] = map[rows[r]];
  }
  mass *= source_mass.sum() / mass.sum();
  for (int k = options.k_start;; k = std::min(options.k_end, k + options.step)) {
    // C_k = Φ_s[:, :k]ᵀ M_s Φ_t[T, :k] over the working set.
    Eigen::MatrixXd pulled(n, k);
    for (Eigen::Index r = 0; r < n; ++r) pulled.row(r) = target_basis.row(image[r]).head(k);
    Eigen::MatrixXd c = basis.leftCols(k).transpose() * mass.asDiagonal() * pulled;
    if (k == options.k_end) return c;
    nearest(pulled_target(c, target_basis), basis.leftCols(k).cast<float>(), image);
  }
}

std::vector<int> functional_to_pointwise(const Eigen::MatrixXd& c, const Eigen::MatrixXd& source_basis,
                                         const Eigen::MatrixXd& target_basis, const std::vector<int>& vertices) {
  const Eigen::Index k = c.rows();
  if (c.cols() != k || source_basis.cols() < k || target_basis.cols() < k)
    throw invalid_argument("zoomout: a square functional map of at most the bases' sizes is needed");
  Eigen::MatrixXf queries;
  if (vertices.empty()) {
    queries = source_basis.leftCols(k).cast<float>();
  } else {
    queries.resize(static_cast<Eigen::Index>(vertices.size()), k);
    for (size_t i = 0; i < vertices.size(); ++i) {
      if (vertices[i] < 0 || vertices[i] >= source_basis.rows())
        throw invalid_argument("zoomout: source vertex " + std::to_string(vertices[i]) + " out of range");
      queries.row(static_cast<Eigen::Index>(i)) = source_basis.row(vertices[i]).head(k).cast<float>();
    }
  }
  std::vector<int> out(queries.rows());
  nearest(pulled_target(c, target_basis), queries, out);
  return out;
}

std::vector<int> zoomout_refine(const Eigen::MatrixXd& source_basis, const Eigen::VectorXd& source_mass,
                                const Eigen::MatrixXd& target_basis, const std::vector<int>& map,
                                const ZoomOutOptions& options) {
  const Eigen::MatrixXd c = zoomout_functional_map(source_basis, source_mass, target_basis, map, options);
  return functional_to_pointwise(c, source_basis, target_basis);
}

}  // namespace srd
