#pragma once
// Isotropic remeshing that keeps chosen vertices where they are (issue 22's remeshed SHREC'07
// humans): CGAL's Polygon_mesh_processing::isotropic_remeshing with those vertices constrained
// (never moved, never removed), so the KLF11 labels keep their positions on a mesh of another
// resolution and connectivity.

#include <vector>

#include "core/mesh.hpp"

namespace srd::eval {

struct Remeshed {
  Mesh mesh;
  std::vector<int> kept;  // the new id of each given vertex, in the given order
  double target_edge_length = 0;
};

// `resolution`: the vertex count relative to the input's, about (isotropic remeshing to an edge
// length of mean_edge_length / √resolution; 0.5: half the vertices, 2: twice). `iterations` of
// split/collapse/flip/smooth. Throws kInvalidArgument for a resolution outside [0.1, 10], a kept
// vertex out of range, or a mesh CGAL cannot take (not a 2-manifold).
Remeshed remesh_keeping(const Mesh& mesh, const std::vector<int>& keep, double resolution, int iterations = 5);

}  // namespace srd::eval
