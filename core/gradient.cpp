#include "core/gradient.hpp"

#include <vector>

#include <Eigen/Geometry>

namespace srd {

SparseMatrix gradient_operator(const Mesh& mesh) {
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(mesh.num_faces()) * 9);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d x[3] = {mesh.vertices.row(mesh.faces(f, 0)),
                                  mesh.vertices.row(mesh.faces(f, 1)),
                                  mesh.vertices.row(mesh.faces(f, 2))};
    const Eigen::Vector3d cross = (x[1] - x[0]).cross(x[2] - x[0]);  // = 2A n
    const double twice_area_sq = cross.squaredNorm();
    if (twice_area_sq == 0) continue;  // degenerate faces are removed by prepare_mesh
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d e = x[(i + 2) % 3] - x[(i + 1) % 3];  // opposite edge, CCW
      // (n × e) / 2A = (cross × e) / |cross|², with cross = 2A n.
      const Eigen::Vector3d w = cross.cross(e) / twice_area_sq;
      for (int c = 0; c < 3; ++c) triplets.emplace_back(3 * f + c, mesh.faces(f, i), w[c]);
    }
  }
  SparseMatrix G(3 * mesh.num_faces(), mesh.num_vertices());
  G.setFromTriplets(triplets.begin(), triplets.end());
  return G;
}

FaceVectors face_gradients(const Mesh& mesh, const Eigen::VectorXd& f) {
  const Eigen::VectorXd g = gradient_operator(mesh) * f;
  FaceVectors out(mesh.num_faces(), 3);
  for (int i = 0; i < mesh.num_faces(); ++i) out.row(i) = g.segment<3>(3 * i);
  return out;
}

}  // namespace srd
