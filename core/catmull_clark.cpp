#include "core/catmull_clark.hpp"

#include <algorithm>
#include <cstddef>
#include <utility>
#include <vector>

#include "core/error.hpp"

namespace srd {
namespace {

// The edges of a closed manifold quad mesh. Half-edge h = 4f + k runs from corner k of quad f to
// corner k + 1.
struct QuadEdges {
  std::vector<int> first;      // vertex v's outgoing half-edges are outgoing[first[v] .. first[v + 1])
  std::vector<int> outgoing;
  std::vector<int> edge_of;    // per half-edge
  std::vector<int> twin;       // per half-edge: the same edge run the other way
  std::vector<int> edge_half;  // per edge: its first half-edge (face order, then corner order)

  int num_edges() const { return static_cast<int>(edge_half.size()); }
};

QuadEdges quad_edges(int num_vertices, const std::vector<std::array<int, 4>>& quads) {
  const int nh = 4 * static_cast<int>(quads.size());
  auto origin = [&](int h) { return quads[h / 4][h % 4]; };
  auto target = [&](int h) { return quads[h / 4][(h + 1) % 4]; };
  QuadEdges e;
  // Outgoing half-edges grouped by origin vertex; a vertex's valence is their count.
  e.first.assign(num_vertices + 1, 0);
  for (int h = 0; h < nh; ++h) ++e.first[origin(h) + 1];
  for (int v = 0; v < num_vertices; ++v) e.first[v + 1] += e.first[v];
  e.outgoing.resize(nh);
  std::vector<int> fill(e.first.begin(), e.first.end() - 1);
  for (int h = 0; h < nh; ++h) e.outgoing[fill[origin(h)]++] = h;
  // Twins and edge ids, numbered by first half-edge.
  e.edge_of.assign(nh, -1);
  e.twin.assign(nh, -1);
  e.edge_half.reserve(nh / 2);
  for (int h = 0; h < nh; ++h) {
    if (e.edge_of[h] >= 0) continue;
    const int a = origin(h), b = target(h);
    int found = -1;
    for (int i = e.first[b]; i < e.first[b + 1]; ++i)
      if (target(e.outgoing[i]) == a) {
        if (found >= 0) throw Error(ErrorKind::kInternal, "humanoid cage: non-manifold edge");
        found = e.outgoing[i];
      }
    if (found < 0 || e.edge_of[found] >= 0)
      throw Error(ErrorKind::kInternal, "humanoid cage: boundary or non-manifold edge");
    e.edge_of[h] = e.edge_of[found] = e.num_edges();
    e.twin[h] = found;
    e.edge_half.push_back(h);
  }
  return e;
}

// A stencil written row by row straight into compressed row storage (the triplet route spent
// most of its time in allocation and a transposing copy).
class StencilRows {
 public:
  StencilRows(int rows, std::size_t entries) {
    outer_.reserve(rows + 1);
    inner_.reserve(entries);
    values_.reserve(entries);
    outer_.push_back(0);
  }

  // Adds weight w for column c to the row being built, merging a repeated column.
  void add(int c, double w) {
    for (auto& [col, weight] : row_)
      if (col == c) {
        weight += w;
        return;
      }
    row_.emplace_back(c, w);
  }

  void end_row() {
    std::sort(row_.begin(), row_.end());
    for (const auto& [c, w] : row_) {
      inner_.push_back(c);
      values_.push_back(w);
    }
    outer_.push_back(static_cast<int>(inner_.size()));
    row_.clear();
  }

  Stencil finish(int columns) const {
    return Eigen::Map<const Stencil>(static_cast<Eigen::Index>(outer_.size()) - 1, columns,
                                     static_cast<Eigen::Index>(inner_.size()), outer_.data(), inner_.data(),
                                     values_.data());
  }

 private:
  std::vector<int> outer_;
  std::vector<int> inner_;
  std::vector<double> values_;
  std::vector<std::pair<int, double>> row_;
};

// Old vertex of valence n: (n − 2)/n · itself + 1/n² Σ edge neighbours + 1/n² Σ face points,
// which per incident corner (next, diagonal, previous) is 3/(4n²), 1/(4n²), 3/(4n²).
void vertex_point_rows(int num_vertices, const std::vector<std::array<int, 4>>& quads, const QuadEdges& e,
                       StencilRows& rows) {
  for (int v = 0; v < num_vertices; ++v) {
    const double n = e.first[v + 1] - e.first[v];
    rows.add(v, (n - 2) / n + 1 / (4 * n));
    for (int i = e.first[v]; i < e.first[v + 1]; ++i) {
      const auto& q = quads[e.outgoing[i] / 4];
      const int k = e.outgoing[i] % 4;
      rows.add(q[(k + 1) % 4], 3 / (4 * n * n));
      rows.add(q[(k + 2) % 4], 1 / (4 * n * n));
      rows.add(q[(k + 3) % 4], 3 / (4 * n * n));
    }
    rows.end_row();
  }
}

void face_point_rows(const std::vector<std::array<int, 4>>& quads, StencilRows& rows) {
  for (const auto& quad : quads) {
    for (int c : quad) rows.add(c, 0.25);
    rows.end_row();
  }
}

// Edge point: mean of its two ends and the two face points: 3/8 per end, 1/16 per far corner.
void edge_point_rows(const std::vector<std::array<int, 4>>& quads, const QuadEdges& e, StencilRows& rows) {
  for (int edge = 0; edge < e.num_edges(); ++edge) {
    const int h = e.edge_half[edge];
    rows.add(quads[h / 4][h % 4], 0.375);
    rows.add(quads[h / 4][(h + 1) % 4], 0.375);
    for (int half : {h, e.twin[h]}) {
      const auto& q = quads[half / 4];
      const int k = half % 4;
      rows.add(q[(k + 2) % 4], 1.0 / 16);
      rows.add(q[(k + 3) % 4], 1.0 / 16);
    }
    rows.end_row();
  }
}

// Each quad becomes four: (corner, next edge point, face point, previous edge point).
std::vector<std::array<int, 4>> refined_quads(int num_vertices, const std::vector<std::array<int, 4>>& quads,
                                              const QuadEdges& e) {
  const int nv = num_vertices;
  const int nf = static_cast<int>(quads.size());
  std::vector<std::array<int, 4>> out;
  out.reserve(4 * quads.size());
  for (int f = 0; f < nf; ++f) {
    const int face_point = nv + f;
    for (int k = 0; k < 4; ++k) {
      const int next_edge = nv + nf + e.edge_of[4 * f + k];
      const int prev_edge = nv + nf + e.edge_of[4 * f + (k + 3) % 4];
      out.push_back({quads[f][k], next_edge, face_point, prev_edge});
    }
  }
  return out;
}

}  // namespace

// One level on a closed manifold quad mesh: the rows of the old vertices, then the face
// points, then the edge points.
CatmullClarkStep catmull_clark_step(int num_vertices, const std::vector<std::array<int, 4>>& quads) {
  const int nv = num_vertices;
  const int nf = static_cast<int>(quads.size());
  const QuadEdges edges = quad_edges(nv, quads);
  const int ne = edges.num_edges();
  StencilRows rows(nv + nf + ne, static_cast<std::size_t>(nv) * 9 + static_cast<std::size_t>(nf) * 4 +
                                     static_cast<std::size_t>(ne) * 6);
  vertex_point_rows(nv, quads, edges, rows);
  face_point_rows(quads, rows);
  edge_point_rows(quads, edges, rows);
  CatmullClarkStep step;
  step.stencil = rows.finish(nv);
  step.quads = refined_quads(nv, quads, edges);
  return step;
}

}  // namespace srd
