#include "core/mesh.hpp"

#include <Eigen/Geometry>

namespace srd {

Eigen::VectorXd face_areas(const Mesh& mesh) {
  Eigen::VectorXd areas(mesh.num_faces());
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    areas[f] = 0.5 * (b - a).cross(c - a).norm();
  }
  return areas;
}

Eigen::Matrix<double, Eigen::Dynamic, 3> face_normals(const Mesh& mesh) {
  Eigen::Matrix<double, Eigen::Dynamic, 3> normals(mesh.num_faces(), 3);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    normals.row(f) = (b - a).cross(c - a).normalized();
  }
  return normals;
}

double total_area(const Mesh& mesh) { return face_areas(mesh).sum(); }

double mean_edge_length(const Mesh& mesh) {
  double sum = 0;
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k)
      sum += (mesh.vertices.row(mesh.faces(f, k)) - mesh.vertices.row(mesh.faces(f, (k + 1) % 3))).norm();
  return mesh.num_faces() > 0 ? sum / (3.0 * mesh.num_faces()) : 0.0;
}

Mesh mirrored(const Mesh& mesh) {
  Mesh out = mesh;
  out.vertices.col(0) *= -1.0;
  out.faces.col(1).swap(out.faces.col(2));
  return out;
}

}  // namespace srd
