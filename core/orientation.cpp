#include "core/orientation.hpp"

#include <complex>

#include <Eigen/Geometry>

namespace srd {

namespace {

std::complex<double> angle_field(const PointGradients& g, int i, int a, int b, int c, int d) {
  const Eigen::Vector3f u = g.gradient(i, a, b), v = g.gradient(i, c, d);
  return {u.dot(v), g.normals.row(i).dot(u.cross(v))};
}

// Per point, both fields of each tuple (a, b, c, d): θ between ∇f_ab and ∇f_cd, and between ∇f_ac
// and ∇f_bd; the tuples' points through `assignment` when given.
Eigen::MatrixXcd angle_fields(const PointGradients& g, const std::vector<std::array<int, 4>>& tuples,
                              const std::vector<int>* assignment) {
  Eigen::MatrixXcd z(g.normals.rows(), 2 * static_cast<Eigen::Index>(tuples.size()));
  auto at = [&](int p) { return assignment != nullptr ? (*assignment)[p] : p; };
  for (Eigen::Index i = 0; i < z.rows(); ++i)
    for (size_t t = 0; t < tuples.size(); ++t) {
      const int a = at(tuples[t][0]), b = at(tuples[t][1]), c = at(tuples[t][2]), d = at(tuples[t][3]);
      z(i, 2 * t) = angle_field(g, static_cast<int>(i), a, b, c, d);
      z(i, 2 * t + 1) = angle_field(g, static_cast<int>(i), a, c, b, d);
    }
  return z;
}

}  // namespace

std::vector<int> nearest_sparse(const ShapeFeatures& features, const std::vector<int>& vertices) {
  const bool all = vertices.empty();
  std::vector<int> out(all ? features.num_vertices : vertices.size());
  for (size_t i = 0; i < out.size(); ++i) {
    Eigen::Index j = 0;
    features.vertex_sparse_distances.row(all ? static_cast<int>(i) : vertices[i]).minCoeff(&j);
    out[i] = static_cast<int>(j);
  }
  return out;
}

SparseAngleFields::SparseAngleFields(const ShapeFeatures& source, const ShapeFeatures& target,
                                     const std::vector<std::array<int, 4>>& tuples, const std::vector<int>& assignment)
    : source_(angle_fields(source.sparse_gradients, tuples, nullptr)),
      target_(angle_fields(target.sparse_gradients, tuples, &assignment)) {}

double SparseAngleFields::agreement(const std::vector<int>& sparse_target) const {
  double num = 0, den = 0;
  for (Eigen::Index i = 0; i < source_.rows(); ++i) {
    const auto s = source_.row(i).array(), t = target_.row(sparse_target[i]).array();
    num += (s * t.conjugate()).real().sum();
    den += (s.abs() * t.abs()).sum();
  }
  return den > 0 ? num / den : 0;
}

double orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                             const std::vector<std::array<int, 4>>& tuples,
                             const std::vector<int>& assignment, const std::vector<int>& sparse_target) {
  if (source.sparse_gradients.empty() || target.sparse_gradients.empty()) return 0;
  return SparseAngleFields(source, target, tuples, assignment).agreement(sparse_target);
}

double dense_orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                                   const std::vector<std::array<int, 4>>& tuples,
                                   const std::vector<int>& assignment, const std::vector<int>& dense) {
  if (target.vertex_sparse_distances.rows() == 0) return 0;
  std::vector<int> images;
  for (int v : source.sparse) images.push_back(dense.at(v));
  return orientation_agreement(source, target, tuples, assignment, nearest_sparse(target, images));
}

}  // namespace srd
