#include "core/sampling.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <string>

#include "core/error.hpp"

namespace srd {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

// Initial guess of the covering radius: n chosen points are pairwise more than r apart, so the
// discs of radius r/2 around them are disjoint and fill a fraction ρ = n·π(r/2)² / area of the
// surface (random sequential packing saturates at ρ ≈ 0.55; the HKS order is more regular and
// edge paths are longer than geodesics, both raise it). Measured at 100 points: 0.90 humanoid,
// 0.88 icosphere(5), 0.86 torus, 0.82 SHREC'07 model 1.
constexpr double kPackingDensity = 0.87;
// The radius search stops at a count within kCountTolerance · target of the target (count(r)
// jumps by several points where a ring of equal-HKS vertices changes hands, so the exact target
// may not exist), when the bracket on r is narrower than kBracketWidth · r, or after
// kMaxCoverTrials covers (each a few ms on 15k vertices).
constexpr double kCountTolerance = 0.01;
constexpr double kBracketWidth = 1e-4;
constexpr int kMaxCoverTrials = 16;

using HeapEntry = std::pair<double, int>;  // (distance, vertex), a min-heap with std::greater

}  // namespace

EdgeDijkstra::EdgeDijkstra(const Mesh& mesh) {
  const int n = mesh.num_vertices();
  // CSR by counting (O(F), no global sort): every face edge in both directions, then each
  // vertex's short list sorted and deduplicated (an interior edge is met from both its faces).
  std::vector<int> start(static_cast<size_t>(n) + 1, 0);
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) start[static_cast<size_t>(mesh.faces(f, k)) + 1] += 2;
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<int> fill(start.begin(), start.end() - 1);
  std::vector<int> all(static_cast<size_t>(start.back()));
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3), c = mesh.faces(f, (k + 2) % 3);
      all[static_cast<size_t>(fill[static_cast<size_t>(a)]++)] = b;
      all[static_cast<size_t>(fill[static_cast<size_t>(a)]++)] = c;
    }
  offsets_.assign(static_cast<size_t>(n) + 1, 0);
  neighbours_.reserve(all.size() / 2 + static_cast<size_t>(n));
  for (int v = 0; v < n; ++v) {
    const auto first = all.begin() + start[static_cast<size_t>(v)];
    const auto last = all.begin() + start[static_cast<size_t>(v) + 1];
    std::sort(first, last);
    for (auto it = first; it != last; ++it)
      if (it == first || *it != *(it - 1)) neighbours_.push_back(*it);
    offsets_[static_cast<size_t>(v) + 1] = static_cast<int>(neighbours_.size());
  }
  lengths_.resize(neighbours_.size());
  for (int v = 0; v < n; ++v)
    for (int e = offsets_[static_cast<size_t>(v)]; e < offsets_[static_cast<size_t>(v) + 1]; ++e)
      lengths_[static_cast<size_t>(e)] =
          (mesh.vertices.row(v) - mesh.vertices.row(neighbours_[static_cast<size_t>(e)])).norm();
  distance_.assign(static_cast<size_t>(n), kInfinity);
}

std::vector<int> EdgeDijkstra::greedy_cover(const std::vector<int>& order, double radius) {
  for (const int v : order)
    if (v < 0 || v >= num_vertices())
      throw invalid_argument("EdgeDijkstra::greedy_cover: vertex " + std::to_string(v) +
                             ", the mesh has " + std::to_string(num_vertices()) + " vertices");
  std::vector<int> chosen;
  for (const int source : order) {
    if (distance_[static_cast<size_t>(source)] <= radius) continue;  // covered
    chosen.push_back(source);
    distance_[static_cast<size_t>(source)] = 0.0;
    heap_.assign(1, HeapEntry(0.0, source));
    while (!heap_.empty()) {
      std::pop_heap(heap_.begin(), heap_.end(), std::greater<>());
      const auto [dist, v] = heap_.back();
      heap_.pop_back();
      if (dist > distance_[static_cast<size_t>(v)]) continue;  // stale, or nearer another point
      for (int e = offsets_[static_cast<size_t>(v)]; e < offsets_[static_cast<size_t>(v) + 1]; ++e) {
        const int w = neighbours_[static_cast<size_t>(e)];
        const double candidate = dist + lengths_[static_cast<size_t>(e)];
        if (candidate <= radius && candidate < distance_[static_cast<size_t>(w)]) {
          distance_[static_cast<size_t>(w)] = candidate;
          heap_.emplace_back(candidate, w);
          std::push_heap(heap_.begin(), heap_.end(), std::greater<>());
        }
      }
    }
  }
  std::fill(distance_.begin(), distance_.end(), kInfinity);
  return chosen;
}

Eigen::VectorXd EdgeDijkstra::nearest_distance(const std::vector<int>& sources) {
  heap_.clear();
  for (const int s : sources) {
    if (s < 0 || s >= num_vertices())
      throw invalid_argument("EdgeDijkstra::nearest_distance: source vertex " + std::to_string(s) +
                             ", the mesh has " + std::to_string(num_vertices()) + " vertices");
    distance_[static_cast<size_t>(s)] = 0.0;
    heap_.emplace_back(0.0, s);
  }
  std::make_heap(heap_.begin(), heap_.end(), std::greater<>());
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>());
    const auto [dist, v] = heap_.back();
    heap_.pop_back();
    if (dist > distance_[static_cast<size_t>(v)]) continue;
    for (int e = offsets_[static_cast<size_t>(v)]; e < offsets_[static_cast<size_t>(v) + 1]; ++e) {
      const int w = neighbours_[static_cast<size_t>(e)];
      const double candidate = dist + lengths_[static_cast<size_t>(e)];
      if (candidate < distance_[static_cast<size_t>(w)]) {
        distance_[static_cast<size_t>(w)] = candidate;
        heap_.emplace_back(candidate, w);
        std::push_heap(heap_.begin(), heap_.end(), std::greater<>());
      }
    }
  }
  const Eigen::VectorXd result = Eigen::Map<const Eigen::VectorXd>(distance_.data(), num_vertices());
  std::fill(distance_.begin(), distance_.end(), kInfinity);
  return result;
}

double covering_radius(const Mesh& mesh, const std::vector<int>& centres) {
  if (centres.empty()) throw invalid_argument("covering_radius: no centres");
  return EdgeDijkstra(mesh).nearest_distance(centres).maxCoeff();
}

SparsePoints sparse_points(const Mesh& mesh, const Eigen::VectorXd& hks,
                           const HeatMethodDistance& geodesics, const SamplingOptions& options) {
  const int n = mesh.num_vertices();
  if (n == 0) throw invalid_argument("sparse_points: empty mesh");
  if (hks.size() != n)
    throw invalid_argument("sparse_points: " + std::to_string(hks.size()) +
                           " HKS values for a mesh of " + std::to_string(n) + " vertices");
  if (!hks.allFinite()) throw invalid_argument("sparse_points: the HKS has a NaN or infinite value");
  if (geodesics.num_vertices() != n)
    throw invalid_argument("sparse_points: the geodesic solver has " +
                           std::to_string(geodesics.num_vertices()) + " vertices, the mesh " +
                           std::to_string(n));
  if (options.target_sparse_points < 1)
    throw invalid_argument("sparse_points: target_sparse_points must be ≥ 1, got " +
                           std::to_string(options.target_sparse_points));
  if (options.extreme_neighbours < 1 || options.max_extreme_points < 0)
    throw invalid_argument("sparse_points: extreme_neighbours must be ≥ 1 and max_extreme_points ≥ 0");

  // docs/design.md §4: descending HKS; ties to the lower vertex id, so the cover is deterministic.
  std::vector<int> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return hks[a] > hks[b]; });

  EdgeDijkstra graph(mesh);
  const int target = std::min(options.target_sparse_points, n);
  // Radius search. count(r) falls roughly as r⁻² but in steps and not strictly monotonically, so
  // keep a bracket: lo (count above target) and hi (count below), interpolate log count linearly
  // in log r between them, and fall back to the r⁻² law while one side is missing.
  double r = std::sqrt(4.0 * kPackingDensity * total_area(mesh) / (kPi * target));
  double lo = 0, hi = kInfinity;
  int lo_count = n, hi_count = 0;
  std::vector<int> best;
  double best_radius = 0;
  for (int trial = 0; trial < kMaxCoverTrials; ++trial) {
    std::vector<int> chosen = graph.greedy_cover(order, r);
    const int count = static_cast<int>(chosen.size());
    if (best.empty() || std::abs(count - target) < std::abs(static_cast<int>(best.size()) - target)) {
      best = std::move(chosen);
      best_radius = r;
    }
    if (std::abs(count - target) <= kCountTolerance * target) break;
    if (count > target) {
      lo = r;
      lo_count = count;
    } else {
      hi = r;
      hi_count = count;
    }
    if (std::isinf(hi) || lo == 0) {
      r *= std::sqrt(static_cast<double>(count) / target);  // count ∝ r⁻²
    } else {
      const double slope = std::log(static_cast<double>(hi_count) / lo_count) / std::log(hi / lo);
      const double guess = std::exp(std::log(lo) + std::log(static_cast<double>(target) / lo_count) / slope);
      // Stay strictly inside the bracket so that it shrinks even where count(r) is a step.
      const double margin = 0.1 * (hi - lo);
      r = std::clamp(guess, lo + margin, hi - margin);
      if (hi - lo < kBracketWidth * hi) break;  // a jump across the target: no r gives it
    }
  }

  SparsePoints result;
  result.vertices = std::move(best);
  result.radius = best_radius;
  // ONE multi-column heat-method solve for all sparse points (docs/design.md §4, §6).
  result.vertex_distances = geodesics.distances(result.vertices);
  const Eigen::MatrixXd& from_sparse = result.vertex_distances;
  const Eigen::Index k = static_cast<Eigen::Index>(result.vertices.size());
  Eigen::MatrixXd d(k, k);
  for (Eigen::Index j = 0; j < k; ++j)
    for (Eigen::Index i = 0; i < k; ++i) d(i, j) = from_sparse(result.vertices[static_cast<size_t>(i)], j);
  result.distances = 0.5 * (d + d.transpose());
  result.distances.diagonal().setZero();

  Eigen::VectorXd sparse_hks(k);
  for (Eigen::Index i = 0; i < k; ++i) sparse_hks[i] = hks[result.vertices[static_cast<size_t>(i)]];
  result.extreme = extreme_points(sparse_hks, result.distances, options.extreme_neighbours,
                                  options.max_extreme_points);
  return result;
}

std::vector<int> extreme_points(const Eigen::VectorXd& sparse_hks,
                                const Eigen::MatrixXd& sparse_distances, int neighbours,
                                int max_count) {
  const Eigen::Index n = sparse_hks.size();
  if (sparse_distances.rows() != n || sparse_distances.cols() != n)
    throw invalid_argument("extreme_points: " + std::to_string(n) + " HKS values but a " +
                           std::to_string(sparse_distances.rows()) + " x " +
                           std::to_string(sparse_distances.cols()) + " distance matrix");
  if (neighbours < 1) throw invalid_argument("extreme_points: neighbours must be ≥ 1, got " + std::to_string(neighbours));
  if (max_count < 0) throw invalid_argument("extreme_points: max_count must be ≥ 0, got " + std::to_string(max_count));

  std::vector<int> extreme;
  std::vector<int> others;
  for (int i = 0; i < n; ++i) {
    others.clear();
    for (int j = 0; j < n; ++j)
      if (j != i) others.push_back(j);
    const size_t k = std::min(others.size(), static_cast<size_t>(neighbours));
    const auto nearer = [&](int a, int b) {
      return sparse_distances(i, a) < sparse_distances(i, b) ||
             (sparse_distances(i, a) == sparse_distances(i, b) && a < b);
    };
    std::partial_sort(others.begin(), others.begin() + static_cast<std::ptrdiff_t>(k), others.end(), nearer);
    const bool is_maximum = std::all_of(others.begin(), others.begin() + static_cast<std::ptrdiff_t>(k),
                                        [&](int j) { return sparse_hks[i] > sparse_hks[j]; });
    if (is_maximum) extreme.push_back(i);
  }
  std::stable_sort(extreme.begin(), extreme.end(),
                   [&](int a, int b) { return sparse_hks[a] > sparse_hks[b]; });
  if (extreme.size() > static_cast<size_t>(max_count)) extreme.resize(static_cast<size_t>(max_count));
  return extreme;
}

}  // namespace srd
