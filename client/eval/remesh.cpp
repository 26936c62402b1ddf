#include "client/eval/remesh.hpp"

#include <cmath>
#include <string>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/remesh.h>
#include <CGAL/Surface_mesh.h>

#include "core/error.hpp"

namespace srd::eval {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using VertexIndex = SurfaceMesh::Vertex_index;
namespace PMP = CGAL::Polygon_mesh_processing;

}  // namespace

Remeshed remesh_keeping(const Mesh& mesh, const std::vector<int>& keep, double resolution, int iterations) {
  if (!(resolution >= 0.1 && resolution <= 10))
    throw invalid_argument("remesh: resolution " + std::to_string(resolution) + " is outside [0.1, 10]");
  for (int v : keep)
    if (v < 0 || v >= mesh.num_vertices()) throw invalid_argument("remesh: kept vertex " + std::to_string(v) + " out of range");
  SurfaceMesh sm;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    sm.add_vertex(Kernel::Point_3(mesh.vertices(v, 0), mesh.vertices(v, 1), mesh.vertices(v, 2)));
  for (int f = 0; f < mesh.num_faces(); ++f)
    if (sm.add_face(VertexIndex(mesh.faces(f, 0)), VertexIndex(mesh.faces(f, 1)), VertexIndex(mesh.faces(f, 2))) ==
        SurfaceMesh::null_face())
      throw invalid_argument("remesh: face " + std::to_string(f) + " is not manifold");
  auto constrained = sm.add_property_map<VertexIndex, bool>("v:srd_kept", false).first;
  auto original = sm.add_property_map<VertexIndex, int>("v:srd_original", -1).first;
  for (int v : keep) constrained[VertexIndex(v)] = true;
  for (int v = 0; v < mesh.num_vertices(); ++v) original[VertexIndex(v)] = v;
  Remeshed out;
  out.target_edge_length = mean_edge_length(mesh) / std::sqrt(resolution);
  PMP::isotropic_remeshing(faces(sm), out.target_edge_length, sm,
                           CGAL::parameters::number_of_iterations(iterations)
                               .vertex_is_constrained_map(constrained)
                               .protect_constraints(false));
  // Constrained vertices are neither moved nor removed: find them again after compacting.
  std::vector<int> index_of(mesh.num_vertices(), -1);
  int n = 0;
  std::vector<VertexIndex> order;
  for (VertexIndex v : sm.vertices()) order.push_back(v);
  out.mesh.vertices.resize(static_cast<Eigen::Index>(order.size()), 3);
  std::vector<int> new_id(sm.num_vertices() + sm.number_of_removed_vertices() + 1, -1);
  for (VertexIndex v : order) {
    const auto& p = sm.point(v);
    out.mesh.vertices.row(n) << p.x(), p.y(), p.z();
    new_id[v.idx()] = n;
    if (constrained[v] && original[v] >= 0) index_of[original[v]] = n;
    ++n;
  }
  out.mesh.faces.resize(static_cast<Eigen::Index>(sm.number_of_faces()), 3);
  int f = 0;
  for (auto face : sm.faces()) {
    int k = 0;
    for (VertexIndex v : CGAL::vertices_around_face(sm.halfedge(face), sm)) out.mesh.faces(f, k++) = new_id[v.idx()];
    ++f;
  }
  for (int v : keep) {
    if (index_of[v] < 0) throw Error(ErrorKind::kInternal, "remesh: kept vertex " + std::to_string(v) + " was lost");
    out.kept.push_back(index_of[v]);
  }
  return out;
}

}  // namespace srd::eval
