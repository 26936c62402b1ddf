#pragma once
// Catmull-Clark subdivision of a closed manifold quad mesh as a linear stencil: one level maps
// the coarse positions to the fine ones by a sparse matrix, so that a mesh posed many times (the
// humanoid, core/shapes.hpp) builds its stencils once and then only multiplies.
//
// The fine vertices are numbered old vertices first (ids persist across levels), then one face
// point per quad (the face point of quad f has id V + f), then one edge point per edge (edges
// numbered by their first half-edge, in face order, then corner order). Fine quad 4f + k is
// (corner k of quad f, the edge point after it, the face point, the edge point before it), so it
// keeps the coarse quad's orientation.

#include <array>
#include <vector>

#include <Eigen/SparseCore>

namespace srd {

using Stencil = Eigen::SparseMatrix<double, Eigen::RowMajor>;
using Quad = std::array<int, 4>;  // counter-clockwise seen from outside

struct CatmullClarkStep {
  Stencil stencil;  // fine positions = stencil · coarse positions
  std::vector<Quad> quads;
};

// One level. Throws kInternal for a boundary or non-manifold edge: the quads here are generated
// (the humanoid's cage and its levels), so such an edge is a bug, not bad input.
CatmullClarkStep catmull_clark_step(int num_vertices, const std::vector<Quad>& quads);

}  // namespace srd
