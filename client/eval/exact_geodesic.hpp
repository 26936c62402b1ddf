#pragma once
// Geodesic distances for the evaluation (docs/design.md §5): the evaluation's own distances must be more
// accurate than the method's heat-method geodesics.
//
// Exact: CGAL's
// Surface_mesh_shortest_path (Xin-Wang's window propagation, exact on the triangle mesh up to
// floating point: Exact_predicates_inexact_constructions_kernel) from each source vertex.
// Kept out of core (core stays CGAL-free); CGAL's shortest-path package is GPL-3+, which the
// project's GPL-3.0-or-later licence allows. Its error on a unit-area sphere against the great
// circle is measured in tests/exact_geodesic_test.cpp (the mesh's chordal error, not CGAL's).
// Too slow for the benchmark's ~1,500 (mesh, label) sources: measured 3.5-7 s per source on
// SHREC'07 human 8 (11k vertices) and armadillo 292 (22k) on this machine.
//
// The benchmark's distances: Dijkstra on the Steiner graph — m points evenly spaced on every
// edge, and within every face a straight segment between each two of its boundary nodes that do
// not lie on the same edge (plus the chain along each edge). Every graph path is a path on the
// surface, so the distances are upper bounds of the exact ones and converge to them as m grows
// (Lanthier, Maheshwari, Sack 2001). Its error against CGAL, measured on SHREC'07 meshes, is
// stated in docs/results.md and tests/exact_geodesic_test.cpp.

#include <vector>

#include <Eigen/Core>

#include "core/mesh.hpp"

namespace srd::eval {

// V × |sources|: the shortest path along the surface from each source vertex to every vertex,
// in the mesh's length units. One sequence tree per source, sources in parallel (TBB). Throws
// kInvalidArgument for a source out of range.
Eigen::MatrixXd exact_geodesic_distances(const Mesh& mesh, const std::vector<int>& sources);

// The Steiner-graph distances described above: V × |sources|, m = points_per_edge ≥ 0 (m = 0 is
// plain edge Dijkstra). Sources in parallel (TBB).
class SteinerGeodesicDistance {
 public:
  SteinerGeodesicDistance(const Mesh& mesh, int points_per_edge = 3);
  Eigen::MatrixXd distances(const std::vector<int>& sources) const;
  int num_nodes() const { return static_cast<int>(offsets_.size()) - 1; }

 private:
  int num_vertices_;
  std::vector<int> offsets_;     // CSR adjacency
  std::vector<int> neighbours_;
  std::vector<double> weights_;
};

// How far distances `d` are from `reference` (same shape): |d / reference − 1| over the entries
// with reference > floor (the relative error is meaningless near a source), mean and max; both
// 0 when no entry is that far.
struct RelativeErrors {
  double mean = 0, max = 0;
};
RelativeErrors relative_errors(const Eigen::MatrixXd& d, const Eigen::MatrixXd& reference, double floor);

}  // namespace srd::eval
