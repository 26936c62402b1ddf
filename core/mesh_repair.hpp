#pragma once
// Internal: the steps of prepare_mesh (core/mesh_check.hpp), one operator each over one working
// state, exposed for their unit tests (tests/mesh_check_test.cpp). Callers use prepare_mesh; the
// errors, repairs and warnings each step adds are the ones documented there.
//
// prepare_mesh is, in order:
//   MeshRepair r(input, options);      // the input checks; every input triangle, nothing merged
//   drop_repeated_vertex_faces(r);
//   collapse_zero_area_faces(r);
//   keep_largest_component(r);
//   edge_adjacency(r);                 // non-manifold edges are errors here
//   orient_consistently(r);            // non-orientable surfaces are errors here
//   boundary_loops(r);
//   area_and_centroid(r);
//   orient_outward(r);
//   compact_and_normalise(r);          // the PreparedMesh and the rest of the report
// Each step needs the ones before it. Vertex ids are the input's until compact_and_normalise.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/mesh.hpp"
#include "core/mesh_check.hpp"

namespace srd::internal {

using Triangle = std::array<int, 3>;

// A boundary edge of `face`, directed the way that face runs it once boundary_loops has run.
struct BoundaryEdge {
  int from = 0;
  int to = 0;
  int face = 0;
};
// Edges in walking order, each starting where the one before ends.
using BoundaryLoop = std::vector<BoundaryEdge>;

// The undirected edges of the kept faces. Half-edge 3·f + k runs from corner k of face f to
// corner k + 1.
struct EdgeAdjacency {
  std::vector<int> across;             // per half-edge: the face over that edge, −1 on the boundary
  std::vector<char> same_direction;    // per half-edge: both faces run the edge the same way
  std::vector<BoundaryEdge> boundary;  // by (smaller, larger) vertex, from = the smaller
  int num_edges = 0;
};

// Edge-connected patches of faces, numbered by their first face.
struct Patches {
  std::vector<int> of_face;
  std::vector<int> size;  // faces per patch
  int count() const { return static_cast<int>(size.size()); }
};

// prepare_mesh's working state, handed from step to step.
struct MeshRepair {
  // Checks the input (no faces, an index out of range, a non-finite coordinate, a bad
  // zero_area_fraction: kInvalidArgument) and starts with every input triangle.
  // The input is referenced, not copied: it must outlive the repair.
  MeshRepair(const Mesh& input, const PrepareOptions& options);
  MeshRepair(Mesh&&, const PrepareOptions&) = delete;

  const Mesh& input;
  PrepareOptions options;
  MeshReport report;
  std::vector<Triangle> faces;    // the kept faces, input vertex ids, in input order
  std::vector<int> input_face;    // kept face → input face
  std::vector<int> merged_into;   // input vertex → the vertex a collapse merged it into, or itself
  std::string after_collapse;     // appended to the topology errors a collapse may have caused
  EdgeAdjacency edges;
  Patches patches;
  std::vector<BoundaryLoop> loops;
  double area = 0;                // of the kept faces, in input units
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // area-weighted, of face centroids
  std::vector<double> patch_area;
};

// Faces with a repeated vertex have no surface: dropped.
void drop_repeated_vertex_faces(MeshRepair& r);
// Faces of area < zero_area_fraction × mean face area lose their shortest edge (the end with the
// smaller input id is kept, at its own position), so a closed surface stays closed; repeated
// until none is left, the threshold fixed from the first mean. Fills merged_into.
void collapse_zero_area_faces(MeshRepair& r);
// Components by shared vertices; the largest by area is kept (an error when options say not to).
void keep_largest_component(MeshRepair& r);
// Groups the half-edges by undirected edge; an edge with more than two faces is an error.
void edge_adjacency(MeshRepair& r);
// BFS over faces across edges (docs/design.md §1), then the minority of each patch is reversed, so the
// repair changes as few faces as possible; a conflict means the surface is not orientable.
void orient_consistently(MeshRepair& r);
// Directs the boundary edges along their faces and walks them into loops.
void boundary_loops(MeshRepair& r);
// Total and per-patch area, and the area-weighted centroid; zero area is an error.
void area_and_centroid(MeshRepair& r);
// Reverses each patch whose signed volume, closed by a fan over each boundary loop, is negative;
// a patch enclosing no volume keeps its orientation, with a warning. A no-op when
// options.orient_outward is false.
void orient_outward(MeshRepair& r);
// Kept vertices in input order, the id maps, the normalised positions, and the report.
PreparedMesh compact_and_normalise(MeshRepair& r);

// "1 vertex", "3 vertices", "2 faces": the counts of messages and reports.
std::string counted(long long n, const std::string& noun);

}  // namespace srd::internal
