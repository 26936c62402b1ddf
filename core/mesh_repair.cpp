#include "core/mesh_repair.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "core/error.hpp"

namespace srd::internal {
namespace {

std::string str(long long value) { return std::to_string(value); }

std::string edge_name(int a, int b) {
  return "(" + str(std::min(a, b)) + ", " + str(std::max(a, b)) + ")";
}

// "4, 9, 12 and 3 more": enough ids to find the problem without flooding a report.
std::string id_list(const std::vector<int>& ids) {
  constexpr size_t kShown = 5;
  std::string out;
  for (size_t i = 0; i < ids.size() && i < kShown; ++i) out += (i > 0 ? ", " : "") + str(ids[i]);
  if (ids.size() > kShown) out += " and " + str(static_cast<long long>(ids.size() - kShown)) + " more";
  return out;
}

long long count_of(const std::vector<int>& ids) { return static_cast<long long>(ids.size()); }

class UnionFind {
 public:
  explicit UnionFind(int n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }

  int find(int v) {
    while (parent_[v] != v) {
      parent_[v] = parent_[parent_[v]];  // path halving
      v = parent_[v];
    }
    return v;
  }

  // The smaller id survives, so a collapsed edge keeps the vertex that comes first in the file:
  // deterministic, and the kept vertex keeps its own position.
  bool unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a == b) return false;
    if (a < b) parent_[b] = a;
    else parent_[a] = b;
    return true;
  }

 private:
  std::vector<int> parent_;
};

bool has_repeated_vertex(const Triangle& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }

double area(const Vertices& x, const Triangle& t) {
  const Eigen::Vector3d a = x.row(t[0]);
  const Eigen::Vector3d b = x.row(t[1]);
  const Eigen::Vector3d c = x.row(t[2]);
  return 0.5 * (b - a).cross(c - a).norm();
}

// Keeps face f where keep(f), in order, with its input face id.
template <class Keep>
void keep_faces(MeshRepair& r, Keep keep) {
  size_t kept = 0;
  for (size_t f = 0; f < r.faces.size(); ++f) {
    if (!keep(f)) continue;
    r.faces[kept] = r.faces[f];
    r.input_face[kept] = r.input_face[f];
    ++kept;
  }
  r.faces.resize(kept);
  r.input_face.resize(kept);
}

void check_input(const Mesh& input, const PrepareOptions& options) {
  const int nv = input.num_vertices();
  const int nf = input.num_faces();
  if (nf == 0) throw invalid_argument(nv == 0 ? "mesh is empty: no vertices and no faces" : "mesh has no faces");
  if (!std::isfinite(options.zero_area_fraction) || options.zero_area_fraction < 0)
    throw invalid_argument("zero_area_fraction must be a finite number >= 0, got " +
                           std::to_string(options.zero_area_fraction));
  for (int v = 0; v < nv; ++v)
    if (!input.vertices.row(v).allFinite())
      throw invalid_argument("vertex " + str(v) + " has a non-finite coordinate");
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (input.faces(f, k) < 0 || input.faces(f, k) >= nv)
        throw invalid_argument("face " + str(f) + " has vertex index " + str(input.faces(f, k)) +
                               ", mesh has " + str(nv) + " vertices");
}

// One pass of collapse_zero_area_faces: unites the shortest edge of every face that is still
// below the threshold; false when there was none.
bool collapse_pass(MeshRepair& r, UnionFind& merged, double threshold, std::vector<int>& collapsed) {
  const Vertices& x = r.input.vertices;
  bool any = false;
  for (size_t f = 0; f < r.faces.size(); ++f) {
    const Triangle& face = r.faces[f];
    const Triangle t = {merged.find(face[0]), merged.find(face[1]), merged.find(face[2])};
    if (has_repeated_vertex(t) || !(area(x, t) < threshold)) continue;
    int shortest = 0;
    double shortest_length = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      const double length = (x.row(t[k]) - x.row(t[(k + 1) % 3])).squaredNorm();
      if (length < shortest_length) {
        shortest_length = length;
        shortest = k;
      }
    }
    merged.unite(t[shortest], t[(shortest + 1) % 3]);
    collapsed.push_back(r.input_face[f]);
    any = true;
  }
  return any;
}

// Sorts the 3F half-edges by undirected edge: a counting sort by the smaller vertex, then a sort
// of each bucket (a vertex's few edges) by the larger one: O(F) in practice, O(F log F) at
// worst, and faces stay in input order within an edge.
struct HalfEdge {
  int larger;  // the edge's larger vertex; the smaller one is the bucket's
  int half;    // 3 · face + corner
};

struct HalfEdgesByEdge {
  std::vector<int> bucket_start;  // per smaller vertex, into half_edges
  std::vector<HalfEdge> half_edges;
};

HalfEdgesByEdge half_edges_by_edge(const std::vector<Triangle>& faces, int num_vertices) {
  const auto from = [&faces](int half) { return faces[half / 3][half % 3]; };
  const auto to = [&faces](int half) { return faces[half / 3][(half % 3 + 1) % 3]; };
  const int num_half_edges = 3 * static_cast<int>(faces.size());
  HalfEdgesByEdge out;
  out.bucket_start.assign(static_cast<size_t>(num_vertices) + 1, 0);
  out.half_edges.resize(static_cast<size_t>(num_half_edges));
  std::vector<int>& start = out.bucket_start;
  for (int h = 0; h < num_half_edges; ++h) ++start[std::min(from(h), to(h)) + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (int h = 0; h < num_half_edges; ++h)
    out.half_edges[fill[std::min(from(h), to(h))]++] = {std::max(from(h), to(h)), h};
  for (int v = 0; v < num_vertices; ++v)
    std::sort(out.half_edges.begin() + start[v], out.half_edges.begin() + start[v + 1],
              [](const HalfEdge& p, const HalfEdge& q) {
                return p.larger != q.larger ? p.larger < q.larger : p.half < q.half;
              });
  return out;
}

// The BFS of orient_consistently: patch of each face, and which faces disagree with their
// patch's seed.
std::vector<char> bfs_orient(MeshRepair& r) {
  const int num_faces = static_cast<int>(r.faces.size());
  Patches& patches = r.patches;
  patches.of_face.assign(num_faces, -1);
  patches.size.clear();
  std::vector<char> flip(num_faces, 0);
  std::vector<int> queue;
  queue.reserve(num_faces);
  for (int seed = 0; seed < num_faces; ++seed) {
    if (patches.of_face[seed] >= 0) continue;
    const int id = patches.count();
    patches.of_face[seed] = id;
    queue.assign(1, seed);
    for (size_t head = 0; head < queue.size(); ++head) {
      const int f = queue[head];
      for (int k = 0; k < 3; ++k) {
        const int g = r.edges.across[3 * f + k];
        if (g < 0) continue;
        const char want = flip[f] ^ r.edges.same_direction[3 * f + k];
        if (patches.of_face[g] < 0) {
          patches.of_face[g] = id;
          flip[g] = want;
          queue.push_back(g);
        } else if (flip[g] != want) {
          throw invalid_argument("surface is not orientable (conflict at edge " +
                                 edge_name(r.faces[f][k], r.faces[f][(k + 1) % 3]) + ")" +
                                 r.after_collapse);
        }
      }
    }
    patches.size.push_back(static_cast<int>(queue.size()));
  }
  return flip;
}

// The next unused boundary edge starting at `from` (edges sorted by from), or −1: a loop ends
// there early at a non-manifold boundary vertex.
int next_boundary_edge(const std::vector<BoundaryEdge>& edges, const std::vector<char>& used, int from) {
  auto it = std::lower_bound(edges.begin(), edges.end(), from,
                             [](const BoundaryEdge& e, int v) { return e.from < v; });
  while (it != edges.end() && it->from == from && used[it - edges.begin()]) ++it;
  if (it == edges.end() || it->from != from) return -1;
  return static_cast<int>(it - edges.begin());
}

// The signed volume Σ a·(b×c)/6 of each patch, about the centroid, closed by a fan to the
// centroid m of each boundary loop for an open patch (the cap over edge u→v is (v, u, m)).
std::vector<double> fan_closed_volumes(const MeshRepair& r) {
  const Vertices& x = r.input.vertices;
  const auto position = [&](int v) -> Eigen::Vector3d { return x.row(v).transpose() - r.centroid; };
  std::vector<double> volume(r.patches.count(), 0);
  for (size_t f = 0; f < r.faces.size(); ++f) {
    const Triangle& t = r.faces[f];
    volume[r.patches.of_face[f]] += position(t[0]).dot(position(t[1]).cross(position(t[2]))) / 6.0;
  }
  for (const BoundaryLoop& loop : r.loops) {
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (const BoundaryEdge& edge : loop) m += position(edge.from);
    m /= static_cast<double>(loop.size());
    for (const BoundaryEdge& edge : loop)
      volume[r.patches.of_face[edge.face]] += position(edge.to).dot(position(edge.from).cross(m)) / 6.0;
  }
  return volume;
}

void reverse_face(Triangle& t) { std::swap(t[1], t[2]); }

// Unreferenced vertices are ignored, but said so (docs/design.md §1: nothing changes silently).
void report_unreferenced_vertices(const Mesh& input, MeshReport& report) {
  std::vector<char> referenced(input.num_vertices(), 0);
  for (int f = 0; f < input.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) referenced[input.faces(f, k)] = 1;
  const long long unreferenced = std::count(referenced.begin(), referenced.end(), 0);
  if (unreferenced > 0)
    report.repairs.push_back("ignored " + counted(unreferenced, "unreferenced vertex") + " (used by no face)");
}

}  // namespace

std::string counted(long long n, const std::string& noun) {
  if (n == 1) return "1 " + noun;
  const bool ex = noun.size() >= 2 && noun.compare(noun.size() - 2, 2, "ex") == 0;
  return str(n) + " " + (ex ? noun.substr(0, noun.size() - 2) + "ices" : noun + "s");
}

MeshRepair::MeshRepair(const Mesh& input_mesh, const PrepareOptions& prepare_options)
    : input(input_mesh), options(prepare_options) {
  check_input(input, options);
  const int nf = input.num_faces();
  report.input_vertices = input.num_vertices();
  report.input_faces = nf;
  faces.reserve(nf);
  input_face.resize(nf);
  for (int f = 0; f < nf; ++f) faces.push_back({input.faces(f, 0), input.faces(f, 1), input.faces(f, 2)});
  std::iota(input_face.begin(), input_face.end(), 0);
  merged_into.resize(input.num_vertices());
  std::iota(merged_into.begin(), merged_into.end(), 0);
}

void drop_repeated_vertex_faces(MeshRepair& r) {
  std::vector<int> repeated;
  for (size_t f = 0; f < r.faces.size(); ++f)
    if (has_repeated_vertex(r.faces[f])) repeated.push_back(r.input_face[f]);
  keep_faces(r, [&](size_t f) { return !has_repeated_vertex(r.faces[f]); });
  if (!repeated.empty())
    r.report.repairs.push_back("dropped " + counted(count_of(repeated), "face") + " with a repeated vertex (" +
                               id_list(repeated) + ")");
  if (r.faces.empty()) throw invalid_argument("mesh has no faces with three distinct vertices");
}

// Collapsing the shortest edge (rather than dropping the face) removes the face and its
// neighbour across that edge and glues the remaining neighbours together. Collapses can create
// new slivers, hence the passes (each removes at least one face).
void collapse_zero_area_faces(MeshRepair& r) {
  const Vertices& x = r.input.vertices;
  double area_sum = 0;
  for (const Triangle& t : r.faces) area_sum += area(x, t);
  if (!std::isfinite(area_sum))
    throw invalid_argument("mesh area overflows a double: coordinates are too large");
  const double threshold = r.options.zero_area_fraction * area_sum / static_cast<double>(r.faces.size());
  UnionFind merged(r.input.num_vertices());
  std::vector<int> collapsed;
  const size_t faces_before = r.faces.size();
  while (collapse_pass(r, merged, threshold, collapsed)) {
    for (Triangle& t : r.faces) t = {merged.find(t[0]), merged.find(t[1]), merged.find(t[2])};
    keep_faces(r, [&](size_t f) { return !has_repeated_vertex(r.faces[f]); });
  }
  for (int v = 0; v < r.input.num_vertices(); ++v) r.merged_into[v] = merged.find(v);
  if (!collapsed.empty()) {
    std::ostringstream threshold_text;
    threshold_text << r.options.zero_area_fraction;
    const std::string faces_collapsed = counted(count_of(collapsed), "zero-area face");
    r.report.repairs.push_back(
        "collapsed the shortest edge of " + faces_collapsed + " (area < " + threshold_text.str() +
        " × mean face area; " + id_list(collapsed) + "), merging " +
        counted(count_of(collapsed), "vertex pair") + " and removing " +
        counted(static_cast<long long>(faces_before - r.faces.size()), "face"));
    r.after_collapse = " (after collapsing " + faces_collapsed + ")";
  }
  if (r.faces.empty()) throw invalid_argument("mesh has no faces left after collapsing zero-area faces");
}

void keep_largest_component(MeshRepair& r) {
  const int nv = r.input.num_vertices();
  UnionFind components(nv);
  for (const Triangle& t : r.faces) {
    components.unite(t[0], t[1]);
    components.unite(t[0], t[2]);
  }
  std::vector<int> label(nv, -1);
  std::vector<int> face_label(r.faces.size());
  std::vector<double> component_area;
  std::vector<int> component_faces;
  for (size_t f = 0; f < r.faces.size(); ++f) {
    const int root = components.find(r.faces[f][0]);
    if (label[root] < 0) {
      label[root] = static_cast<int>(component_area.size());
      component_area.push_back(0);
      component_faces.push_back(0);
    }
    face_label[f] = label[root];
    component_area[label[root]] += area(r.input.vertices, r.faces[f]);
    ++component_faces[label[root]];
  }
  const int num_components = static_cast<int>(component_area.size());
  r.report.components = num_components;
  if (num_components == 1) return;
  std::vector<int> order(num_components);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return component_area[a] > component_area[b]; });
  std::vector<int> dropped_faces;
  for (int i = 1; i < num_components; ++i) dropped_faces.push_back(component_faces[order[i]]);
  if (!r.options.keep_largest_component)
    throw invalid_argument("mesh has " + str(num_components) + " connected components (" +
                           str(component_faces[order[0]]) + " faces in the largest; others: " +
                           id_list(dropped_faces) + " faces) and keeping only the largest is off");
  const int keep = order[0];
  keep_faces(r, [&](size_t f) { return face_label[f] == keep; });
  r.report.repairs.push_back("kept the largest of " + str(num_components) + " connected components by area (" +
                             counted(component_faces[keep], "face") + "); dropped " +
                             counted(num_components - 1, "component") + " with " + id_list(dropped_faces) +
                             " faces");
}

void edge_adjacency(MeshRepair& r) {
  const auto& faces = r.faces;
  const auto from = [&faces](int half) { return faces[half / 3][half % 3]; };
  const auto to = [&faces](int half) { return faces[half / 3][(half % 3 + 1) % 3]; };
  const HalfEdgesByEdge sorted = half_edges_by_edge(faces, r.input.num_vertices());
  const std::vector<HalfEdge>& half_edges = sorted.half_edges;
  EdgeAdjacency& edges = r.edges;
  edges = {};
  edges.across.assign(3 * faces.size(), -1);
  edges.same_direction.assign(3 * faces.size(), 0);
  for (int v = 0; v < r.input.num_vertices(); ++v)
    for (int i = sorted.bucket_start[v], end = sorted.bucket_start[v + 1]; i < end;) {
      int j = i + 1;
      while (j < end && half_edges[j].larger == half_edges[i].larger) ++j;
      ++edges.num_edges;
      const int h = half_edges[i].half;
      if (j - i > 2)
        throw invalid_argument("face " + str(r.input_face[half_edges[i + 2].half / 3]) + " uses edge " +
                               edge_name(v, half_edges[i].larger) +
                               ", which already has two faces: non-manifold edge" + r.after_collapse);
      if (j - i == 2) {
        const int g = half_edges[i + 1].half;
        const char same = (from(h) < to(h)) == (from(g) < to(g));
        edges.across[h] = g / 3;
        edges.across[g] = h / 3;
        edges.same_direction[h] = same;
        edges.same_direction[g] = same;
      } else {
        edges.boundary.push_back({v, half_edges[i].larger, h / 3});
      }
      i = j;
    }
}

void orient_consistently(MeshRepair& r) {
  std::vector<char> flip = bfs_orient(r);
  // The BFS seed decides which side wins; reverse the minority instead.
  const Patches& patches = r.patches;
  std::vector<int> patch_flips(patches.count(), 0);
  for (size_t f = 0; f < r.faces.size(); ++f) patch_flips[patches.of_face[f]] += flip[f];
  int reversed = 0;
  for (size_t f = 0; f < r.faces.size(); ++f) {
    const int p = patches.of_face[f];
    if (2 * patch_flips[p] > patches.size[p]) flip[f] ^= 1;
    reversed += flip[f];
  }
  if (reversed > 0)
    r.report.repairs.push_back("reversed " + counted(reversed, "face") +
                               " to make the orientation consistent with their neighbours");
  for (size_t f = 0; f < r.faces.size(); ++f)
    if (flip[f]) reverse_face(r.faces[f]);
}

void boundary_loops(MeshRepair& r) {
  std::vector<BoundaryEdge> edges = r.edges.boundary;
  for (BoundaryEdge& edge : edges) {
    const Triangle& t = r.faces[edge.face];
    for (int k = 0; k < 3; ++k)
      if (t[k] == edge.to && t[(k + 1) % 3] == edge.from) {
        std::swap(edge.from, edge.to);
        break;
      }
  }
  std::sort(edges.begin(), edges.end(), [](const BoundaryEdge& p, const BoundaryEdge& q) { return p.from < q.from; });
  r.loops.clear();
  std::vector<char> used(edges.size(), 0);
  for (size_t start = 0; start < edges.size(); ++start) {
    if (used[start]) continue;
    BoundaryLoop loop;
    int current = static_cast<int>(start);
    while (current >= 0) {
      used[current] = 1;
      loop.push_back(edges[current]);
      const int next_from = edges[current].to;
      if (next_from == edges[start].from) break;
      current = next_boundary_edge(edges, used, next_from);
    }
    r.loops.push_back(std::move(loop));
  }
}

void area_and_centroid(MeshRepair& r) {
  const Vertices& x = r.input.vertices;
  r.area = 0;
  r.centroid = Eigen::Vector3d::Zero();
  r.patch_area.assign(r.patches.count(), 0);
  for (size_t f = 0; f < r.faces.size(); ++f) {
    const Triangle& t = r.faces[f];
    const double a = area(x, t);
    r.area += a;
    r.patch_area[r.patches.of_face[f]] += a;
    r.centroid += a * (x.row(t[0]) + x.row(t[1]) + x.row(t[2])).transpose() / 3.0;
  }
  if (!(r.area > 0)) throw invalid_argument("mesh has zero area");
  r.centroid /= r.area;
  // A finite area can still hide coordinates whose area-weighted sum overflows (a vertex at 1e180
  // on a unit-sized face, found by fuzzing): the normalised mesh would not be finite.
  if (!std::isfinite(r.area) || !r.centroid.allFinite())
    throw invalid_argument("mesh coordinates are too large: the area-weighted centroid overflows a double");
}

void orient_outward(MeshRepair& r) {
  if (!r.options.orient_outward) return;
  const std::vector<double> volume = fan_closed_volumes(r);
  std::vector<char> open(r.patches.count(), 0);
  for (const BoundaryLoop& loop : r.loops)
    for (const BoundaryEdge& edge : loop) open[r.patches.of_face[edge.face]] = 1;
  std::vector<char> reverse(r.patches.count(), 0);
  for (int p = 0; p < r.patches.count(); ++p) {
    // A volume this small relative to area^1.5 is rounding noise: a flat patch has no outside.
    if (std::abs(volume[p]) <= 1e-9 * std::pow(r.patch_area[p], 1.5)) {
      r.report.warnings.push_back(std::string(open[p] ? "open" : "closed") +
                                  " surface encloses no volume, so outward is undefined; kept the "
                                  "input orientation");
      continue;
    }
    if (volume[p] < 0) reverse[p] = 1;
  }
  const bool is_open = !r.edges.boundary.empty();
  r.report.flipped_orientation = std::find(reverse.begin(), reverse.end(), 1) != reverse.end();
  if (r.report.flipped_orientation)
    r.report.repairs.push_back(std::string("reversed all faces so that they point outward (the ") +
                               (is_open ? "fan-closed" : "enclosed") + " signed volume was negative)");
  if (is_open)
    r.report.warnings.push_back("open surface: outward is the side where the volume closed by a fan "
                                "over each boundary loop is positive");
  for (size_t f = 0; f < r.faces.size(); ++f)
    if (reverse[r.patches.of_face[f]]) reverse_face(r.faces[f]);
}

PreparedMesh compact_and_normalise(MeshRepair& r) {
  const int nv = r.input.num_vertices();
  const Vertices& x = r.input.vertices;
  PreparedMesh out;
  std::vector<int> new_id(nv, -1);
  for (const Triangle& t : r.faces)
    for (int v : t) new_id[v] = 0;
  for (int v = 0; v < nv; ++v)
    if (new_id[v] == 0) {
      new_id[v] = static_cast<int>(out.input_vertex.size());
      out.input_vertex.push_back(v);
    }
  out.mesh_vertex.assign(nv, -1);
  for (int v = 0; v < nv; ++v) out.mesh_vertex[v] = new_id[r.merged_into[v]];

  out.centroid = r.options.normalise ? r.centroid : Eigen::Vector3d::Zero();
  out.scale = r.options.normalise ? 1.0 / std::sqrt(r.area) : 1.0;
  const int num_vertices = static_cast<int>(out.input_vertex.size());
  const int num_faces = static_cast<int>(r.faces.size());
  out.mesh.vertices.resize(num_vertices, 3);
  for (int v = 0; v < num_vertices; ++v)
    out.mesh.vertices.row(v) = (x.row(out.input_vertex[v]) - out.centroid.transpose()) * out.scale;
  out.mesh.faces.resize(num_faces, 3);
  for (int f = 0; f < num_faces; ++f)
    for (int k = 0; k < 3; ++k) out.mesh.faces(f, k) = new_id[r.faces[f][k]];
  out.input_face = r.input_face;

  MeshReport& report = r.report;
  report_unreferenced_vertices(r.input, report);
  report.vertices = num_vertices;
  report.faces = num_faces;
  report.boundary_loops = static_cast<int>(r.loops.size());
  report.euler_characteristic = num_vertices - r.edges.num_edges + num_faces;
  report.genus = (2 - report.euler_characteristic - report.boundary_loops) / 2;
  report.closed = r.edges.boundary.empty();
  report.input_area = r.area;
  if (!r.loops.empty())
    report.warnings.push_back("mesh has " + counted(report.boundary_loops, "boundary loop") +
                              ": natural (Neumann) boundary conditions apply there");
  out.report = std::move(report);
  return out;
}

}  // namespace srd::internal
