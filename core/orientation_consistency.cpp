#include "core/orientation_consistency.hpp"

#include <cmath>
#include <complex>
#include <string>
#include <unordered_map>

#include <Eigen/Geometry>

#include "core/error.hpp"

namespace srd {
namespace {

// n · (u × v) and u · v of the field of the gradients ∇f_ab, ∇f_cd at point i (orientation.cpp's).
std::complex<double> field(const PointGradients& g, int i, int a, int b, int c, int d) {
  const Eigen::Vector3f u = g.gradient(i, a, b), v = g.gradient(i, c, d);
  return {u.dot(v), g.normals.row(i).dot(u.cross(v))};
}

}  // namespace

OrientationConsistency sparse_orientation_consistency(const ShapeFeatures& source, const ShapeFeatures& target,
                                                      const std::vector<int>& assignment,
                                                      const std::vector<int>& sparse_target, bool reversed) {
  if (assignment.size() != source.extreme.size())
    throw invalid_argument("orientation consistency: " + std::to_string(assignment.size()) +
                           " assignment entries for " + std::to_string(source.extreme.size()) + " source extremes");
  if (sparse_target.size() != source.sparse.size())
    throw invalid_argument("orientation consistency: a sparse map of " + std::to_string(sparse_target.size()) +
                           " points for " + std::to_string(source.sparse.size()) + " source sparse points");
  OrientationConsistency out;
  std::vector<int> matched;
  for (size_t i = 0; i < assignment.size(); ++i) {
    if (assignment[i] < -1 || assignment[i] >= target.num_extreme())
      throw invalid_argument("orientation consistency: assignment entry " + std::to_string(i) + " is " +
                             std::to_string(assignment[i]));
    if (assignment[i] >= 0) matched.push_back(static_cast<int>(i));
  }
  for (size_t i = 0; i < sparse_target.size(); ++i)
    if (sparse_target[i] < 0 || sparse_target[i] >= static_cast<int>(target.sparse.size()))
      throw invalid_argument("orientation consistency: sparse point " + std::to_string(i) + " maps to " +
                             std::to_string(sparse_target[i]));
  if (matched.size() < 4 || source.sparse_gradients.empty() || target.sparse_gradients.empty()) return out;
  std::vector<std::array<int, 4>> tuples = tuple_set(static_cast<int>(matched.size()), TupleSet::kAll);
  for (auto& t : tuples)
    for (int& p : t) p = matched[p];
  const PointGradients& gs = source.sparse_gradients;
  const PointGradients& gt = target.sparse_gradients;
  double signed_num = 0, signed_den = 0, num = 0, den = 0;
  for (size_t i = 0; i < sparse_target.size(); ++i) {
    const int j = sparse_target[i];
    for (const auto& [a, b, c, d] : tuples) {
      const int ta = assignment[a], tb = assignment[b], tc = assignment[c], td = assignment[d];
      const std::complex<double> zs[2] = {field(gs, static_cast<int>(i), a, b, c, d),
                                          field(gs, static_cast<int>(i), a, c, b, d)};
      const std::complex<double> zt[2] = {field(gt, j, ta, tb, tc, td), field(gt, j, ta, tc, tb, td)};
      for (int k = 0; k < 2; ++k) {
        signed_num += zs[k].imag() * zt[k].imag();
        signed_den += std::abs(zs[k].imag()) * std::abs(zt[k].imag());
        num += (zs[k] * std::conj(zt[k])).real();
        den += std::abs(zs[k]) * std::abs(zt[k]);
      }
    }
  }
  out.points = static_cast<int>(sparse_target.size());
  out.fields = 2 * static_cast<int>(tuples.size());
  if (signed_den <= 0) return out;
  out.signed_correlation = signed_num / signed_den;
  out.agreement = den > 0 ? num / den : 0;
  out.consistency = 0.5 * (1 + (reversed ? -out.signed_correlation : out.signed_correlation));
  return out;
}

OrientationConsistency dense_orientation_consistency(const ShapeFeatures& source, const ShapeFeatures& target,
                                                     const std::vector<int>& assignment, const std::vector<int>& dense,
                                                     bool reversed) {
  if (static_cast<int>(dense.size()) != source.num_vertices)
    throw invalid_argument("orientation consistency: a dense map of " + std::to_string(dense.size()) +
                           " vertices for " + std::to_string(source.num_vertices) + " source vertices");
  if (target.vertex_sparse_distances.rows() == 0) return {};
  std::vector<int> images;
  images.reserve(source.sparse.size());
  for (int v : source.sparse) {
    if (dense[v] < 0 || dense[v] >= target.num_vertices)
      throw invalid_argument("orientation consistency: vertex " + std::to_string(v) + " maps to " +
                             std::to_string(dense[v]) + ", the target has " + std::to_string(target.num_vertices));
    images.push_back(dense[v]);
  }
  return sparse_orientation_consistency(source, target, assignment, nearest_sparse(target, images), reversed);
}

OrientationConsistency match_orientation_consistency(const ShapeFeatures& source, const ShapeFeatures& target,
                                                     const MatchResult& match, Chirality chirality) {
  const bool reversed = chirality == Chirality::kMirror ||
                        (chirality == Chirality::kAny && match.chosen >= 0 && match.chosen_candidate().mirrored);
  if (!match.dense.empty() && target.vertex_sparse_distances.rows() > 0)
    return dense_orientation_consistency(source, target, match.extreme_assignment, match.dense, reversed);
  std::unordered_map<int, int> position;  // target sparse vertex → its position
  for (size_t j = 0; j < target.sparse.size(); ++j) position[target.sparse[j]] = static_cast<int>(j);
  std::vector<int> sparse_target;
  sparse_target.reserve(match.sparse.size());
  for (const auto& [s, t] : match.sparse) sparse_target.push_back(position.at(t));
  if (sparse_target.size() != source.sparse.size()) return {};
  return sparse_orientation_consistency(source, target, match.extreme_assignment, sparse_target, reversed);
}

}  // namespace srd
