#include "client/eval/exact_geodesic.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <string>
#include <utility>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_shortest_path.h>
#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd::eval {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using ShortestPathTraits = CGAL::Surface_mesh_shortest_path_traits<Kernel, SurfaceMesh>;
using ShortestPath = CGAL::Surface_mesh_shortest_path<ShortestPathTraits>;

SurfaceMesh to_surface_mesh(const Mesh& mesh) {
  SurfaceMesh sm;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    sm.add_vertex(Kernel::Point_3(mesh.vertices(v, 0), mesh.vertices(v, 1), mesh.vertices(v, 2)));
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const auto face = sm.add_face(SurfaceMesh::Vertex_index(mesh.faces(f, 0)), SurfaceMesh::Vertex_index(mesh.faces(f, 1)),
                                  SurfaceMesh::Vertex_index(mesh.faces(f, 2)));
    if (face == SurfaceMesh::null_face())
      throw invalid_argument("exact geodesics: face " + std::to_string(f) + " is not manifold");
  }
  return sm;
}

}  // namespace

Eigen::MatrixXd exact_geodesic_distances(const Mesh& mesh, const std::vector<int>& sources) {
  for (int s : sources)
    if (s < 0 || s >= mesh.num_vertices())
      throw invalid_argument("exact geodesics: source " + std::to_string(s) + " out of range");
  const SurfaceMesh sm = to_surface_mesh(mesh);
  Eigen::MatrixXd out(mesh.num_vertices(), static_cast<Eigen::Index>(sources.size()));
  tbb::parallel_for(0, static_cast<int>(sources.size()), [&](int c) {
    ShortestPath paths(sm);  // one per task: the sequence tree is its state
    paths.add_source_point(SurfaceMesh::Vertex_index(sources[c]));
    paths.build_sequence_tree();
    for (int v = 0; v < mesh.num_vertices(); ++v)
      out(v, c) = paths.shortest_distance_to_source_points(SurfaceMesh::Vertex_index(v)).first;
  });
  return out;
}

SteinerGeodesicDistance::SteinerGeodesicDistance(const Mesh& mesh, int points_per_edge)
    : num_vertices_(mesh.num_vertices()) {
  if (points_per_edge < 0) throw invalid_argument("Steiner points per edge must be ≥ 0");
  const int V = num_vertices_, F = mesh.num_faces(), m = points_per_edge;
  // Unique edges (a < b), and each face's three edge ids.
  std::vector<std::pair<long long, int>> keyed;
  keyed.reserve(3 * static_cast<size_t>(F));
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = mesh.faces(f, c), b = mesh.faces(f, (c + 1) % 3);
      keyed.emplace_back(static_cast<long long>(std::min(a, b)) * V + std::max(a, b), 3 * f + c);
    }
  std::sort(keyed.begin(), keyed.end());
  std::vector<int> face_edge(3 * static_cast<size_t>(F));
  std::vector<std::pair<int, int>> edges;
  for (size_t i = 0; i < keyed.size(); ++i) {
    if (i == 0 || keyed[i].first != keyed[i - 1].first)
      edges.emplace_back(static_cast<int>(keyed[i].first / V), static_cast<int>(keyed[i].first % V));
    face_edge[keyed[i].second] = static_cast<int>(edges.size()) - 1;
  }
  const int E = static_cast<int>(edges.size());
  const int N = V + E * m;
  std::vector<Eigen::Vector3d> position(N);
  for (int v = 0; v < V; ++v) position[v] = mesh.vertices.row(v).transpose();
  for (int e = 0; e < E; ++e)
    for (int j = 0; j < m; ++j) {
      const double t = (j + 1.0) / (m + 1.0);
      position[V + e * m + j] = (1 - t) * position[edges[e].first] + t * position[edges[e].second];
    }
  // Node j along edge e from its first vertex: 0 = first vertex, m + 1 = second.
  auto edge_node = [&](int e, int j) {
    if (j == 0) return edges[e].first;
    if (j == m + 1) return edges[e].second;
    return V + e * m + (j - 1);
  };
  std::vector<std::pair<int, int>> arcs;
  for (int e = 0; e < E; ++e)
    for (int j = 0; j <= m; ++j) arcs.emplace_back(edge_node(e, j), edge_node(e, j + 1));
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < 3; ++c)
      for (int d = c + 1; d < 3; ++d) {
        const int e1 = face_edge[3 * f + c], e2 = face_edge[3 * f + d];
        // Every node of e1 with every node of e2, except the vertex they share.
        for (int i = 0; i <= m + 1; ++i)
          for (int j = 0; j <= m + 1; ++j) {
            const int x = edge_node(e1, i), y = edge_node(e2, j);
            if (x == y) continue;
            if (x < V && y < V) continue;  // two vertices of a face share an edge: its chain
            arcs.emplace_back(x, y);
          }
      }
  offsets_.assign(N + 1, 0);
  for (const auto& [x, y] : arcs) {
    ++offsets_[x + 1];
    ++offsets_[y + 1];
  }
  for (int i = 0; i < N; ++i) offsets_[i + 1] += offsets_[i];
  neighbours_.resize(offsets_[N]);
  weights_.resize(offsets_[N]);
  std::vector<int> fill(offsets_.begin(), offsets_.end() - 1);
  for (const auto& [x, y] : arcs) {
    const double w = (position[x] - position[y]).norm();
    neighbours_[fill[x]] = y;
    weights_[fill[x]++] = w;
    neighbours_[fill[y]] = x;
    weights_[fill[y]++] = w;
  }
}

Eigen::MatrixXd SteinerGeodesicDistance::distances(const std::vector<int>& sources) const {
  for (int s : sources)
    if (s < 0 || s >= num_vertices_) throw invalid_argument("Steiner geodesics: source " + std::to_string(s) + " out of range");
  Eigen::MatrixXd out(num_vertices_, static_cast<Eigen::Index>(sources.size()));
  const int N = num_nodes();
  tbb::parallel_for(0, static_cast<int>(sources.size()), [&](int c) {
    std::vector<double> dist(N, std::numeric_limits<double>::infinity());
    using Item = std::pair<double, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
    dist[sources[c]] = 0;
    queue.emplace(0.0, sources[c]);
    while (!queue.empty()) {
      const auto [d, x] = queue.top();
      queue.pop();
      if (d > dist[x]) continue;
      for (int k = offsets_[x]; k < offsets_[x + 1]; ++k) {
        const double nd = d + weights_[k];
        if (nd < dist[neighbours_[k]]) {
          dist[neighbours_[k]] = nd;
          queue.emplace(nd, neighbours_[k]);
        }
      }
    }
    for (int v = 0; v < num_vertices_; ++v) out(v, c) = dist[v];
  });
  return out;
}

RelativeErrors relative_errors(const Eigen::MatrixXd& d, const Eigen::MatrixXd& reference, double floor) {
  if (d.rows() != reference.rows() || d.cols() != reference.cols())
    throw invalid_argument("relative errors: distances " + std::to_string(d.rows()) + " x " + std::to_string(d.cols()) +
                           ", reference " + std::to_string(reference.rows()) + " x " + std::to_string(reference.cols()));
  RelativeErrors e;
  int n = 0;
  for (Eigen::Index i = 0; i < d.rows(); ++i)
    for (Eigen::Index c = 0; c < d.cols(); ++c)
      if (reference(i, c) > floor) {
        const double r = std::abs(d(i, c) / reference(i, c) - 1);
        e.mean += r;
        e.max = std::max(e.max, r);
        ++n;
      }
  e.mean /= std::max(1, n);
  return e;
}

}  // namespace srd::eval
