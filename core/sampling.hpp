#pragma once
// Sparse and extreme points (docs/design.md §4, the paper's §5).
//
// Sparse points: visit the vertices in descending HKS order; a vertex not yet covered becomes a
// sparse point and covers every vertex within distance r of it. r is chosen so that about
// SamplingOptions::target_sparse_points points result. Extreme points: the sparse points whose
// HKS exceeds that of their nearest sparse neighbours.
//
// Two distances, for speed (one shape's features should take a fraction of a second on 11k
// vertices). The cover, repeated for every trial radius, uses shortest paths along mesh edges,
// each search stopped at r (EdgeDijkstra below), so a trial costs about O(V log V), a few ms —
// instead of a heat solve per chosen point (docs/design.md §4). The n × n distances between the chosen
// points, which the extreme points and the embedding use, come from ONE multi-column heat-method
// solve. Edge paths zig-zag: between the humanoid's sparse points heat / edge distance ranges
// over [0.75, 1.01], so in true geodesic terms the cover's balls are up to 25% shorter across
// the edge directions than along them; every vertex is within 0.78 r - 0.96 r of a sparse point
// by the heat distance (tests/sampling_test.cpp).

#include <utility>  // std::pair
#include <vector>

#include <Eigen/Core>

#include "core/geodesic.hpp"
#include "core/mesh.hpp"

namespace srd {

struct SamplingOptions {
  int target_sparse_points = 100;  // the paper's "about 100"
  int max_extreme_points = 12;     // docs/design.md §4
  int extreme_neighbours = 8;      // docs/design.md §4: 8 geodesic-nearest put the extremes at the tips
};

struct SparsePoints {
  std::vector<int> vertices;  // vertex ids in selection order, which is descending HKS
  double radius = 0;          // the covering radius r used, in mesh units (area-1 meshes: area-1 units)
  // n × n heat-method geodesic distances between the sparse points, symmetrised (D + Dᵀ)/2
  // (the heat method is not exactly symmetric), zero diagonal.
  Eigen::MatrixXd distances;
  // V × n: the heat-method distance of every vertex to each sparse point, the solve the matrix
  // above is read from; kept because the dense map needs exactly it (docs/design.md §4).
  Eigen::MatrixXd vertex_distances;
  // Positions into `vertices` of the extreme points, descending HKS, at most max_extreme_points.
  std::vector<int> extreme;
};

// Shortest paths along the mesh's edges (Euclidean edge lengths), the covering distance of
// sparse_points. Builds the edge graph once; the searches reuse its work arrays, so one object
// must not be used by two threads at once.
class EdgeDijkstra {
 public:
  explicit EdgeDijkstra(const Mesh& mesh);

  // The greedy cover of sparse_points: visit `order`; a vertex farther than `radius` from every
  // vertex chosen so far is chosen. Returns the chosen vertices in visiting order. One search
  // per chosen vertex, stopped at `radius` and pruned where an earlier choice is nearer (exact:
  // a path through a vertex that is not improved cannot improve anything beyond it), so a cover
  // touches each vertex a few times, not once per chosen point. Throws kInvalidArgument for a
  // vertex out of range.
  std::vector<int> greedy_cover(const std::vector<int>& order, double radius);

  // For every vertex, the edge distance to the nearest of `sources` (+infinity when it is not
  // connected to any). One multi-source search. Throws kInvalidArgument for a source out of range.
  Eigen::VectorXd nearest_distance(const std::vector<int>& sources);

  int num_vertices() const { return static_cast<int>(offsets_.size()) - 1; }

 private:
  std::vector<int> offsets_;     // CSR: the edges leaving v are offsets_[v] .. offsets_[v+1]−1
  std::vector<int> neighbours_;
  std::vector<double> lengths_;
  std::vector<double> distance_;  // work arrays, distance_ is +infinity between calls
  std::vector<std::pair<double, int>> heap_;
};

// The largest edge distance from a vertex to its nearest point of `centres`: the cover of
// sparse_points leaves every vertex within radius, i.e. covering_radius(mesh, vertices) ≤ radius.
double covering_radius(const Mesh& mesh, const std::vector<int>& centres);

// docs/design.md §4's sparse points. `hks` holds one value per vertex (the paper sorts by the HKS at one
// large time; FeatureOptions uses t = 0.35/λ₁), `geodesics` must belong to `mesh`. The radius is found
// by a bracketing search on r (start from the area that many discs of a measured packing density
// fill, then secant steps in log r against log count, which is about linear with slope −2); it
// stops at a count within 1% of the target, else when the bracket is exhausted or after 16
// covers, with the r whose count came nearest (count(r) is a step function: on a symmetric shape
// a ring of equal-HKS vertices can make it jump past the target). Deterministic: HKS ties go to
// the lower vertex id. Throws kInvalidArgument on size mismatches, non-finite HKS or bad options.
SparsePoints sparse_points(const Mesh& mesh, const Eigen::VectorXd& hks,
                           const HeatMethodDistance& geodesics, const SamplingOptions& options = {});

// Positions i whose HKS is strictly greater than that of each of its `neighbours` nearest other
// sparse points (nearest by `sparse_distances`, distance ties to the lower position; all others
// when there are fewer), sorted by descending HKS (ties: lower position first); when more than
// max_count qualify, the max_count of highest HKS. Throws kInvalidArgument on size mismatches,
// neighbours < 1 or max_count < 0.
std::vector<int> extreme_points(const Eigen::VectorXd& sparse_hks,
                                const Eigen::MatrixXd& sparse_distances, int neighbours,
                                int max_count);

}  // namespace srd
