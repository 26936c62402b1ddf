#pragma once
// Mesh: a triangle mesh as two matrices, the libigl way. No algorithms here.

#include <Eigen/Core>

namespace srd {

using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3>;  // V × 3 positions
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3>;        // F × 3 0-based vertex ids

struct Mesh {
  Vertices vertices;
  Faces faces;  // counter-clockwise seen from outside once oriented (docs/design.md §1)

  int num_vertices() const { return static_cast<int>(vertices.rows()); }
  int num_faces() const { return static_cast<int>(faces.rows()); }
};

// Per-face area-weighted unit normals and areas.
Eigen::VectorXd face_areas(const Mesh& mesh);
Eigen::Matrix<double, Eigen::Dynamic, 3> face_normals(const Mesh& mesh);  // unit length
double total_area(const Mesh& mesh);
// Mean edge length over all face edges (each interior edge counted twice, which is harmless).
double mean_edge_length(const Mesh& mesh);

// docs/design.md §1: x → −x with every face's vertex order reversed; the result is again outward-oriented.
Mesh mirrored(const Mesh& mesh);

}  // namespace srd
