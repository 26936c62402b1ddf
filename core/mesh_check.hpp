#pragma once
// Validation, repairs, normalisation and orientation of an input mesh (docs/design.md §1).
//
// Errors (throw srd::Error kInvalidArgument, nothing is computed): empty mesh, index out of
// range, NaN/Inf coordinate, non-manifold edge (an edge with more than two faces, or two faces
// using it in the same direction after orientation is impossible), non-orientable surface.
// Repairs (each reported in MeshReport::repairs, nothing changed silently):
//   - faces with a repeated vertex: dropped;
//   - faces of zero area (area < zero_area_fraction × mean face area): the shortest edge is
//     collapsed so a closed surface stays closed; merged vertices map to the kept one;
//   - several connected components: the largest by area is kept, ids map back;
//   - unreferenced vertices: ignored.
// Warnings: boundary loops (allowed, natural Neumann conditions), open-mesh orientation choice.
// The result is normalised (area-weighted centroid at 0, total area 1) and outward-oriented
// (positive enclosed signed volume; for an open mesh, the fan-closed volume).
//
// A report exists only for a mesh that passed: a non-manifold edge or a non-orientable surface
// is an error, so the report has no such flags.
//
// Details:
//   - Steps in order (core/mesh_repair.hpp, one function each): checks, repeated-vertex faces,
//     zero-area collapses (repeated until none is left, the threshold fixed from the first
//     mean), components, edges (non-manifold check), orientation, boundary loops, outward
//     orientation, normalisation. A clean mesh keeps its vertex ids and face order.
//   - A collapse keeps the edge's vertex with the smaller input id, at its own position.
//   - Orientation is made consistent per edge-connected patch by reversing the minority of
//     faces; then each patch whose (fan-closed) volume is negative is reversed as a whole. A
//     patch enclosing no volume (|V| ≤ 1e-9 · area^1.5, e.g. a flat patch) keeps the input
//     orientation, with a warning.
//   - flipped_orientation: the outward step reversed a patch; faces reversed for consistency
//     are reported as a repair.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/mesh.hpp"

namespace srd {

struct MeshReport {
  int input_vertices = 0;
  int input_faces = 0;        // triangles after fan triangulation
  int vertices = 0;           // of the prepared mesh
  int faces = 0;
  int components = 0;         // connected components of the input (by shared vertices)
  int boundary_loops = 0;     // of the prepared mesh
  int euler_characteristic = 0;  // V − E + F of the prepared mesh
  int genus = 0;              // (2 − χ − boundary_loops) / 2, closed-up formula
  bool closed = true;         // no boundary edge
  bool flipped_orientation = false;  // faces were reversed to point outward
  double input_area = 0;      // in input units
  std::vector<std::string> repairs;   // what was changed, one sentence each
  std::vector<std::string> warnings;  // what a user should know that was not changed
};

struct PrepareOptions {
  double zero_area_fraction = 1e-8;   // of the mean face area
  bool keep_largest_component = true; // false: several components are an error
  bool normalise = true;              // centroid 0, area 1
  bool orient_outward = true;
};

struct PreparedMesh {
  Mesh mesh;                          // repaired, normalised, oriented
  std::vector<int> input_vertex;      // prepared vertex → input vertex id
  std::vector<int> mesh_vertex;       // input vertex id → prepared vertex, −1 if not kept
  std::vector<int> input_face;        // prepared face → input face (triangle) id
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // normalised = (input − centroid)·scale
  double scale = 1.0;
  MeshReport report;

  // The prepared vertex of input vertex `input_id`; throws kInvalidArgument naming the id when
  // it is out of range or was not kept (another component, unreferenced).
  int to_mesh_vertex(int input_id) const;
};

PreparedMesh prepare_mesh(const Mesh& input, const PrepareOptions& options = {});

}  // namespace srd
