#include "core/mesh_check.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/error.hpp"

namespace srd {
namespace {

using Triangle = std::array<int, 3>;

std::string str(long long value) { return std::to_string(value); }

std::string counted(long long n, const std::string& noun) {
  if (n == 1) return "1 " + noun;
  const bool ex = noun.size() >= 2 && noun.compare(noun.size() - 2, 2, "ex") == 0;
  return str(n) + " " + (ex ? noun.substr(0, noun.size() - 2) + "ices" : noun + "s");
}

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

}  // namespace

int PreparedMesh::to_mesh_vertex(int input_id) const {
  if (input_id < 0 || input_id >= static_cast<int>(mesh_vertex.size()))
    throw invalid_argument("vertex id " + str(input_id) + " is out of range: the input mesh has " +
                           counted(static_cast<long long>(mesh_vertex.size()), "vertex"));
  const int v = mesh_vertex[input_id];
  if (v < 0)
    throw invalid_argument("vertex id " + str(input_id) +
                           " is not part of the prepared mesh: no kept face uses it "
                           "(unreferenced, only in dropped degenerate faces, or in a dropped "
                           "component)");
  return v;
}

PreparedMesh prepare_mesh(const Mesh& input, const PrepareOptions& options) {
  const int nv = input.num_vertices();
  const int nf = input.num_faces();
  const Vertices& x = input.vertices;

  // --- Errors the input can have before it is a surface.
  if (nf == 0) throw invalid_argument(nv == 0 ? "mesh is empty: no vertices and no faces" : "mesh has no faces");
  if (!std::isfinite(options.zero_area_fraction) || options.zero_area_fraction < 0)
    throw invalid_argument("zero_area_fraction must be a finite number >= 0, got " +
                           std::to_string(options.zero_area_fraction));
  for (int v = 0; v < nv; ++v)
    if (!x.row(v).allFinite()) throw invalid_argument("vertex " + str(v) + " has a non-finite coordinate");
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (input.faces(f, k) < 0 || input.faces(f, k) >= nv)
        throw invalid_argument("face " + str(f) + " has vertex index " + str(input.faces(f, k)) +
                               ", mesh has " + str(nv) + " vertices");

  PreparedMesh out;
  MeshReport& report = out.report;
  report.input_vertices = nv;
  report.input_faces = nf;

  const auto area = [&x](const Triangle& t) {
    const Eigen::Vector3d a = x.row(t[0]);
    const Eigen::Vector3d b = x.row(t[1]);
    const Eigen::Vector3d c = x.row(t[2]);
    return 0.5 * (b - a).cross(c - a).norm();
  };

  // --- Repair: faces with a repeated vertex have no surface; drop them.
  std::vector<Triangle> faces;
  std::vector<int> face_id;  // working face → input face
  faces.reserve(nf);
  face_id.reserve(nf);
  std::vector<int> repeated;
  for (int f = 0; f < nf; ++f) {
    const Triangle t = {input.faces(f, 0), input.faces(f, 1), input.faces(f, 2)};
    if (has_repeated_vertex(t)) {
      repeated.push_back(f);
      continue;
    }
    faces.push_back(t);
    face_id.push_back(f);
  }
  if (!repeated.empty())
    report.repairs.push_back("dropped " + counted(static_cast<long long>(repeated.size()), "face") +
                             " with a repeated vertex (" + id_list(repeated) + ")");
  if (faces.empty()) throw invalid_argument("mesh has no faces with three distinct vertices");

  // --- Repair: zero-area faces. Collapsing the shortest edge (rather than dropping the face)
  // removes the face and its neighbour across that edge and glues the remaining neighbours
  // together, so a closed surface stays closed. The kept vertex keeps its position; collapses
  // can create new slivers, hence the loop (each pass removes at least one face).
  UnionFind merged(nv);
  double area_sum = 0;
  for (const Triangle& t : faces) area_sum += area(t);
  if (!std::isfinite(area_sum))
    throw invalid_argument("mesh area overflows a double: coordinates are too large");
  const double threshold = options.zero_area_fraction * area_sum / static_cast<double>(faces.size());
  std::vector<int> collapsed;
  const size_t faces_before_collapse = faces.size();
  while (true) {
    bool any = false;
    for (size_t f = 0; f < faces.size(); ++f) {
      const Triangle t = {merged.find(faces[f][0]), merged.find(faces[f][1]), merged.find(faces[f][2])};
      if (has_repeated_vertex(t) || !(area(t) < threshold)) continue;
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
      collapsed.push_back(face_id[f]);
      any = true;
    }
    if (!any) break;
    size_t kept = 0;
    for (size_t f = 0; f < faces.size(); ++f) {
      const Triangle t = {merged.find(faces[f][0]), merged.find(faces[f][1]), merged.find(faces[f][2])};
      if (has_repeated_vertex(t)) continue;
      faces[kept] = t;
      face_id[kept] = face_id[f];
      ++kept;
    }
    faces.resize(kept);
    face_id.resize(kept);
  }
  std::string after_collapse;  // appended to topology errors that a collapse may have caused
  if (!collapsed.empty()) {
    std::ostringstream threshold_text;
    threshold_text << options.zero_area_fraction;
    report.repairs.push_back(
        "collapsed the shortest edge of " + counted(static_cast<long long>(collapsed.size()), "zero-area face") +
        " (area < " + threshold_text.str() + " × mean face area; " + id_list(collapsed) +
        "), merging " + counted(static_cast<long long>(collapsed.size()), "vertex pair") +
        " and removing " + counted(static_cast<long long>(faces_before_collapse - faces.size()), "face"));
    after_collapse = " (after collapsing " + counted(static_cast<long long>(collapsed.size()), "zero-area face") + ")";
  }
  if (faces.empty()) throw invalid_argument("mesh has no faces left after collapsing zero-area faces");

  // --- Repair: connected components by shared vertices; keep the largest by area.
  {
    UnionFind components(nv);
    for (const Triangle& t : faces) {
      components.unite(t[0], t[1]);
      components.unite(t[0], t[2]);
    }
    std::vector<int> label(nv, -1);
    std::vector<int> face_label(faces.size());
    std::vector<double> component_area;
    std::vector<int> component_faces;
    for (size_t f = 0; f < faces.size(); ++f) {
      const int root = components.find(faces[f][0]);
      if (label[root] < 0) {
        label[root] = static_cast<int>(component_area.size());
        component_area.push_back(0);
        component_faces.push_back(0);
      }
      face_label[f] = label[root];
      component_area[label[root]] += area(faces[f]);
      ++component_faces[label[root]];
    }
    const int num_components = static_cast<int>(component_area.size());
    report.components = num_components;
    if (num_components > 1) {
      std::vector<int> order(num_components);
      std::iota(order.begin(), order.end(), 0);
      std::stable_sort(order.begin(), order.end(),
                       [&](int a, int b) { return component_area[a] > component_area[b]; });
      std::vector<int> dropped_faces;
      for (int i = 1; i < num_components; ++i) dropped_faces.push_back(component_faces[order[i]]);
      if (!options.keep_largest_component)
        throw invalid_argument("mesh has " + str(num_components) + " connected components (" +
                               str(component_faces[order[0]]) + " faces in the largest; others: " +
                               id_list(dropped_faces) + " faces) and keeping only the largest is off");
      const int keep = order[0];
      size_t kept = 0;
      for (size_t f = 0; f < faces.size(); ++f) {
        if (face_label[f] != keep) continue;
        faces[kept] = faces[f];
        face_id[kept] = face_id[f];
        ++kept;
      }
      faces.resize(kept);
      face_id.resize(kept);
      report.repairs.push_back("kept the largest of " + str(num_components) +
                               " connected components by area (" + counted(component_faces[keep], "face") +
                               "); dropped " + counted(num_components - 1, "component") + " with " +
                               id_list(dropped_faces) + " faces");
    }
  }
  const int num_faces = static_cast<int>(faces.size());

  // --- Edges: group the 3F half-edges by undirected edge. A counting sort by the smaller
  // vertex, then a sort of each bucket (a vertex's few edges) by the larger one: O(F) in
  // practice, O(F log F) at worst, and faces stay in input order within an edge.
  struct HalfEdge {
    int larger;  // the edge's larger vertex; the smaller one is the bucket's
    int half;    // 3 · face + corner: the edge runs from that corner to the next
  };
  const auto from = [&faces](int half) { return faces[half / 3][half % 3]; };
  const auto to = [&faces](int half) { return faces[half / 3][(half % 3 + 1) % 3]; };
  std::vector<int> bucket_start(static_cast<size_t>(nv) + 1, 0);
  std::vector<HalfEdge> half_edges(3 * static_cast<size_t>(num_faces));
  {
    for (int h = 0; h < 3 * num_faces; ++h) ++bucket_start[std::min(from(h), to(h)) + 1];
    std::partial_sum(bucket_start.begin(), bucket_start.end(), bucket_start.begin());
    std::vector<int> fill(bucket_start.begin(), bucket_start.end() - 1);
    for (int h = 0; h < 3 * num_faces; ++h)
      half_edges[fill[std::min(from(h), to(h))]++] = {std::max(from(h), to(h)), h};
    for (int v = 0; v < nv; ++v)
      std::sort(half_edges.begin() + bucket_start[v], half_edges.begin() + bucket_start[v + 1],
                [](const HalfEdge& p, const HalfEdge& q) {
                  return p.larger != q.larger ? p.larger < q.larger : p.half < q.half;
                });
  }
  std::vector<int> across(3 * static_cast<size_t>(num_faces), -1);  // neighbour over each edge
  std::vector<char> same_direction(3 * static_cast<size_t>(num_faces), 0);
  struct BoundaryEdge {
    int from, to, face;
  };
  std::vector<BoundaryEdge> boundary_edges;  // directions fixed once faces are oriented
  int num_edges = 0;
  for (int v = 0; v < nv; ++v)
    for (int i = bucket_start[v], end = bucket_start[v + 1]; i < end;) {
      int j = i + 1;
      while (j < end && half_edges[j].larger == half_edges[i].larger) ++j;
      ++num_edges;
      const int h = half_edges[i].half;
      if (j - i > 2)
        throw invalid_argument("face " + str(face_id[half_edges[i + 2].half / 3]) + " uses edge " +
                               edge_name(v, half_edges[i].larger) +
                               ", which already has two faces: non-manifold edge" + after_collapse);
      if (j - i == 2) {
        const int g = half_edges[i + 1].half;
        const char same = (from(h) < to(h)) == (from(g) < to(g));
        across[h] = g / 3;
        across[g] = h / 3;
        same_direction[h] = same;
        same_direction[g] = same;
      } else {
        boundary_edges.push_back({v, half_edges[i].larger, h / 3});
      }
      i = j;
    }
  half_edges = {};
  bucket_start = {};

  // --- Orientation, DESIGN §1: BFS over faces across manifold edges. Two faces over an edge
  // agree when they run it in opposite directions; meeting a face again with the other
  // orientation means no consistent choice exists.
  std::vector<int> patch(num_faces, -1);  // edge-connected patch of each face
  std::vector<char> flip(num_faces, 0);
  std::vector<int> patch_size;
  {
    std::vector<int> queue;
    queue.reserve(num_faces);
    for (int seed = 0; seed < num_faces; ++seed) {
      if (patch[seed] >= 0) continue;
      const int id = static_cast<int>(patch_size.size());
      patch[seed] = id;
      queue.assign(1, seed);
      for (size_t head = 0; head < queue.size(); ++head) {
        const int f = queue[head];
        for (int k = 0; k < 3; ++k) {
          const int g = across[3 * f + k];
          if (g < 0) continue;
          const char want = flip[f] ^ same_direction[3 * f + k];
          if (patch[g] < 0) {
            patch[g] = id;
            flip[g] = want;
            queue.push_back(g);
          } else if (flip[g] != want) {
            throw invalid_argument("surface is not orientable (conflict at edge " +
                                   edge_name(faces[f][k], faces[f][(k + 1) % 3]) + ")" + after_collapse);
          }
        }
      }
      patch_size.push_back(static_cast<int>(queue.size()));
    }
  }
  const int num_patches = static_cast<int>(patch_size.size());
  // The BFS seed decides which side wins; reverse the minority so that the repair changes as
  // few faces as possible.
  std::vector<int> patch_flips(num_patches, 0);
  for (int f = 0; f < num_faces; ++f) patch_flips[patch[f]] += flip[f];
  int consistency_flips = 0;
  for (int f = 0; f < num_faces; ++f) {
    if (2 * patch_flips[patch[f]] > patch_size[patch[f]]) flip[f] ^= 1;
    consistency_flips += flip[f];
  }
  if (consistency_flips > 0)
    report.repairs.push_back("reversed " + counted(consistency_flips, "face") +
                             " to make the orientation consistent with their neighbours");
  for (int f = 0; f < num_faces; ++f)
    if (flip[f]) std::swap(faces[f][1], faces[f][2]);

  // --- Area and area-weighted centroid (of face centroids), in input units.
  double total_area = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  std::vector<double> patch_area(num_patches, 0);
  for (int f = 0; f < num_faces; ++f) {
    const double a = area(faces[f]);
    total_area += a;
    patch_area[patch[f]] += a;
    centroid += a * (x.row(faces[f][0]) + x.row(faces[f][1]) + x.row(faces[f][2])).transpose() / 3.0;
  }
  if (!(total_area > 0)) throw invalid_argument("mesh has zero area");
  centroid /= total_area;
  const auto position = [&](int v) -> Eigen::Vector3d { return x.row(v).transpose() - centroid; };

  // --- Boundary loops, walked along the oriented boundary half-edges.
  for (BoundaryEdge& edge : boundary_edges) {
    const Triangle& t = faces[edge.face];
    for (int k = 0; k < 3; ++k)
      if (t[k] == edge.to && t[(k + 1) % 3] == edge.from) {
        std::swap(edge.from, edge.to);
        break;
      }
  }
  std::sort(boundary_edges.begin(), boundary_edges.end(),
            [](const BoundaryEdge& p, const BoundaryEdge& q) { return p.from < q.from; });
  std::vector<std::vector<int>> loops;
  {
    std::vector<char> used(boundary_edges.size(), 0);
    for (size_t start = 0; start < boundary_edges.size(); ++start) {
      if (used[start]) continue;
      std::vector<int> loop;
      size_t current = start;
      while (true) {
        used[current] = 1;
        loop.push_back(static_cast<int>(current));
        const int next_from = boundary_edges[current].to;
        if (next_from == boundary_edges[start].from) break;
        auto it = std::lower_bound(boundary_edges.begin(), boundary_edges.end(), next_from,
                                   [](const BoundaryEdge& e, int v) { return e.from < v; });
        while (it != boundary_edges.end() && it->from == next_from && used[it - boundary_edges.begin()]) ++it;
        if (it == boundary_edges.end() || it->from != next_from) break;  // non-manifold boundary vertex
        current = static_cast<size_t>(it - boundary_edges.begin());
      }
      loops.push_back(std::move(loop));
    }
  }

  // --- Outward orientation: the signed volume Σ a·(b×c)/6 of each patch, closed by a fan to
  // the centroid of each boundary loop for an open patch (the cap over edge u→v is (v, u, m)).
  bool flipped = false;
  std::vector<char> patch_reversed(num_patches, 0);
  if (options.orient_outward) {
    std::vector<double> volume(num_patches, 0);
    std::vector<char> open(num_patches, 0);
    for (int f = 0; f < num_faces; ++f)
      volume[patch[f]] += position(faces[f][0]).dot(position(faces[f][1]).cross(position(faces[f][2]))) / 6.0;
    for (const std::vector<int>& loop : loops) {
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (int e : loop) m += position(boundary_edges[e].from);
      m /= static_cast<double>(loop.size());
      for (int e : loop) {
        const BoundaryEdge& edge = boundary_edges[e];
        volume[patch[edge.face]] += position(edge.to).dot(position(edge.from).cross(m)) / 6.0;
        open[patch[edge.face]] = 1;
      }
    }
    for (int p = 0; p < num_patches; ++p) {
      // A volume this small relative to area^1.5 is rounding noise: a flat patch has no outside.
      if (std::abs(volume[p]) <= 1e-9 * std::pow(patch_area[p], 1.5)) {
        report.warnings.push_back(std::string(open[p] ? "open" : "closed") +
                                  " surface encloses no volume, so outward is undefined; kept the "
                                  "input orientation");
        continue;
      }
      if (volume[p] < 0) {
        patch_reversed[p] = 1;
        flipped = true;
      }
    }
    if (flipped)
      report.repairs.push_back(std::string("reversed all faces so that they point outward (the ") +
                               (boundary_edges.empty() ? "enclosed" : "fan-closed") + " signed volume was negative)");
    if (!boundary_edges.empty())
      report.warnings.push_back("open surface: outward is the side where the volume closed by a fan "
                                "over each boundary loop is positive");
  }
  for (int f = 0; f < num_faces; ++f)
    if (patch_reversed[patch[f]]) std::swap(faces[f][1], faces[f][2]);

  // --- The prepared mesh: kept vertices in input order, then normalised.
  std::vector<int> new_id(nv, -1);
  for (const Triangle& t : faces)
    for (int v : t) new_id[v] = 0;
  for (int v = 0; v < nv; ++v)
    if (new_id[v] == 0) {
      new_id[v] = static_cast<int>(out.input_vertex.size());
      out.input_vertex.push_back(v);
    }
  out.mesh_vertex.assign(nv, -1);
  for (int v = 0; v < nv; ++v) out.mesh_vertex[v] = new_id[merged.find(v)];

  out.centroid = options.normalise ? centroid : Eigen::Vector3d::Zero();
  out.scale = options.normalise ? 1.0 / std::sqrt(total_area) : 1.0;
  const int num_vertices = static_cast<int>(out.input_vertex.size());
  out.mesh.vertices.resize(num_vertices, 3);
  for (int v = 0; v < num_vertices; ++v)
    out.mesh.vertices.row(v) = (x.row(out.input_vertex[v]) - out.centroid.transpose()) * out.scale;
  out.mesh.faces.resize(num_faces, 3);
  for (int f = 0; f < num_faces; ++f)
    for (int k = 0; k < 3; ++k) out.mesh.faces(f, k) = new_id[faces[f][k]];
  out.input_face = std::move(face_id);

  // Unreferenced vertices are ignored, but said so (DESIGN §1: nothing changes silently).
  std::vector<char> referenced(nv, 0);
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) referenced[input.faces(f, k)] = 1;
  const long long unreferenced = std::count(referenced.begin(), referenced.end(), 0);
  if (unreferenced > 0)
    report.repairs.push_back("ignored " + counted(unreferenced, "unreferenced vertex") + " (used by no face)");

  report.vertices = num_vertices;
  report.faces = num_faces;
  report.boundary_loops = static_cast<int>(loops.size());
  report.euler_characteristic = num_vertices - num_edges + num_faces;
  report.genus = (2 - report.euler_characteristic - report.boundary_loops) / 2;
  report.closed = boundary_edges.empty();
  report.flipped_orientation = flipped;
  report.input_area = total_area;
  if (!loops.empty())
    report.warnings.push_back("mesh has " + counted(report.boundary_loops, "boundary loop") +
                              ": natural (Neumann) boundary conditions apply there");
  return out;
}

}  // namespace srd
