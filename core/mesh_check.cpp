#include "core/mesh_check.hpp"

#include <string>

#include "core/error.hpp"
#include "core/mesh_repair.hpp"

namespace srd {

int PreparedMesh::to_mesh_vertex(int input_id) const {
  if (input_id < 0 || input_id >= static_cast<int>(mesh_vertex.size()))
    throw invalid_argument("vertex id " + std::to_string(input_id) + " is out of range: the input mesh has " +
                           internal::counted(static_cast<long long>(mesh_vertex.size()), "vertex"));
  const int v = mesh_vertex[input_id];
  if (v < 0)
    throw invalid_argument("vertex id " + std::to_string(input_id) +
                           " is not part of the prepared mesh: no kept face uses it "
                           "(unreferenced, only in dropped degenerate faces, or in a dropped "
                           "component)");
  return v;
}

// The steps, their order and what each may throw or report: core/mesh_repair.hpp.
PreparedMesh prepare_mesh(const Mesh& input, const PrepareOptions& options) {
  internal::MeshRepair repair(input, options);
  internal::drop_repeated_vertex_faces(repair);
  internal::collapse_zero_area_faces(repair);
  internal::keep_largest_component(repair);
  internal::edge_adjacency(repair);
  internal::orient_consistently(repair);
  internal::boundary_loops(repair);
  internal::area_and_centroid(repair);
  internal::orient_outward(repair);
  return internal::compact_and_normalise(repair);
}

}  // namespace srd
