#include "core/laplacian.hpp"

#include <vector>

#include <Eigen/Geometry>

namespace srd {

SparseMatrix cotangent_laplacian(const Mesh& mesh) {
  const int n = mesh.num_vertices();
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(mesh.num_faces()) * 12);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      // The corner at vertex k faces the edge (i, j).
      const int c = mesh.faces(f, k), i = mesh.faces(f, (k + 1) % 3), j = mesh.faces(f, (k + 2) % 3);
      const Eigen::Vector3d u = mesh.vertices.row(i) - mesh.vertices.row(c);
      const Eigen::Vector3d v = mesh.vertices.row(j) - mesh.vertices.row(c);
      const double w = 0.5 * u.dot(v) / u.cross(v).norm();  // ½ cot of the corner
      triplets.emplace_back(i, j, -w);
      triplets.emplace_back(j, i, -w);
      triplets.emplace_back(i, i, w);
      triplets.emplace_back(j, j, w);
    }
  }
  SparseMatrix L(n, n);
  L.setFromTriplets(triplets.begin(), triplets.end());
  L.makeCompressed();
  return L;
}

Eigen::VectorXd vertex_areas(const Mesh& mesh) {
  Eigen::VectorXd areas = Eigen::VectorXd::Zero(mesh.num_vertices());
  const Eigen::VectorXd a = face_areas(mesh);
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) areas[mesh.faces(f, k)] += a[f] / 3.0;
  return areas;
}

SparseMatrix mass_matrix(const Mesh& mesh) {
  const Eigen::VectorXd areas = vertex_areas(mesh);
  SparseMatrix M(areas.size(), areas.size());
  M.reserve(Eigen::VectorXi::Ones(areas.size()));
  for (int i = 0; i < areas.size(); ++i) M.insert(i, i) = areas[i];
  M.makeCompressed();
  return M;
}

}  // namespace srd
