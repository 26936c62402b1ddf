// Validation, repairs, orientation and normalisation (core/mesh_check.hpp, docs/design.md §1).
// The meshes are built here, small and exact, so every expected count is known by hand.

#include "core/mesh_check.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/mesh_io.hpp"
#include "core/mesh_repair.hpp"

namespace srd {
namespace {

Mesh make_mesh(const std::vector<Eigen::Vector3d>& vertices, const std::vector<std::array<int, 3>>& faces) {
  Mesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(vertices.size()), 3);
  for (size_t v = 0; v < vertices.size(); ++v) mesh.vertices.row(v) = vertices[v].transpose();
  mesh.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) mesh.faces.row(f) << faces[f][0], faces[f][1], faces[f][2];
  return mesh;
}

// Vertices ±x, ±y, ±z (0..5), faces counter-clockwise seen from outside.
Mesh octahedron(double scale = 1.0, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  std::vector<Eigen::Vector3d> v = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (auto& p : v) p = scale * p + offset;
  return make_mesh(v, {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}});
}

Mesh tetrahedron(double scale, const Eigen::Vector3d& offset) {
  std::vector<Eigen::Vector3d> v = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (auto& p : v) p = scale * p + offset;
  return make_mesh(v, {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}});
}

// Appends b to a, shifting b's vertex ids.
Mesh disjoint_union(const Mesh& a, const Mesh& b) {
  Mesh out;
  out.vertices.resize(a.num_vertices() + b.num_vertices(), 3);
  out.vertices << a.vertices, b.vertices;
  out.faces.resize(a.num_faces() + b.num_faces(), 3);
  out.faces << a.faces, (b.faces.array() + a.num_vertices()).matrix();
  return out;
}

Mesh reversed(Mesh mesh) {
  mesh.faces.col(1).swap(mesh.faces.col(2));
  return mesh;
}

// A grid over `rows` × `columns` quads, each split in two; `at(i, j)` places vertex (i, j) and
// `wrap_i` glues column `columns` to column 0. Quads run (i,j), (i+1,j), (i+1,j+1), (i,j+1).
Mesh grid(int columns, int rows, bool wrap_i, bool wrap_j,
          const std::function<Eigen::Vector3d(int, int)>& at) {
  const int ni = wrap_i ? columns : columns + 1;
  const int nj = wrap_j ? rows : rows + 1;
  std::vector<Eigen::Vector3d> vertices;
  for (int j = 0; j < nj; ++j)
    for (int i = 0; i < ni; ++i) vertices.push_back(at(i, j));
  const auto id = [&](int i, int j) { return (j % nj) * ni + (i % ni); };
  std::vector<std::array<int, 3>> faces;
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < columns; ++i) {
      faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return make_mesh(vertices, faces);
}

// [0,1]² in z = 0, normals +z.
Mesh plane_patch(int n) {
  return grid(n, n, false, false, [n](int i, int j) { return Eigen::Vector3d(double(i) / n, double(j) / n, 0); });
}

// Unit-radius cylinder of height 2 without caps, normals outward.
Mesh open_cylinder(int segments, int rings) {
  return grid(segments, rings, true, false, [=](int i, int j) {
    const double u = 2 * std::numbers::pi * i / segments;
    return Eigen::Vector3d(std::cos(u), std::sin(u), 2.0 * j / rings);
  });
}

Mesh torus(int major, int minor) {
  return grid(major, minor, true, true, [=](int i, int j) {
    const double u = 2 * std::numbers::pi * i / major;
    const double v = 2 * std::numbers::pi * j / minor;
    return Eigen::Vector3d((1 + 0.35 * std::cos(v)) * std::cos(u), (1 + 0.35 * std::cos(v)) * std::sin(u),
                           0.35 * std::sin(v));
  });
}

// A Möbius strip: a band of `segments` quads whose last quad glues the two sides crosswise.
Mesh mobius_strip(int segments) {
  std::vector<Eigen::Vector3d> vertices;
  for (int i = 0; i < segments; ++i) {
    const double u = 2 * std::numbers::pi * i / segments;
    for (double w : {-0.3, 0.3})
      vertices.emplace_back((1 + w * std::cos(u / 2)) * std::cos(u), (1 + w * std::cos(u / 2)) * std::sin(u),
                            w * std::sin(u / 2));
  }
  std::vector<std::array<int, 3>> faces;
  for (int i = 0; i < segments; ++i) {
    const int a = 2 * i, b = 2 * i + 1;
    // At u = 2π the side w = −0.3 arrives where w = +0.3 started: the twist.
    const int c = i + 1 < segments ? 2 * (i + 1) : 1;
    const int d = i + 1 < segments ? 2 * (i + 1) + 1 : 0;
    faces.push_back({a, c, d});
    faces.push_back({a, d, b});
  }
  return make_mesh(vertices, faces);
}

double signed_volume(const Mesh& mesh) {
  double volume = 0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    volume += a.dot(b.cross(c)) / 6;
  }
  return volume;
}

// Consistent orientation: no directed edge is used twice.
bool consistently_oriented(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> uses;
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k)
      if (++uses[{mesh.faces(f, k), mesh.faces(f, (k + 1) % 3)}] > 1) return false;
  return true;
}

void expect_invalid(const std::function<void()>& call, const std::string& substring) {
  try {
    call();
    ADD_FAILURE() << "no error thrown, expected one containing \"" << substring << "\"";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
    EXPECT_NE(std::string(e.what()).find(substring), std::string::npos)
        << "message \"" << e.what() << "\" lacks \"" << substring << "\"";
  }
}

bool any_contains(const std::vector<std::string>& lines, const std::string& substring) {
  for (const std::string& line : lines)
    if (line.find(substring) != std::string::npos) return true;
  return false;
}

TEST(PrepareMesh, EmptyMeshIsAnError) {
  expect_invalid([] { prepare_mesh(Mesh{}); }, "mesh is empty: no vertices and no faces");
  Mesh points = octahedron();
  points.faces.resize(0, 3);
  expect_invalid([&] { prepare_mesh(points); }, "mesh has no faces");
}

TEST(PrepareMesh, FileLevelProblemsAreErrorsToo) {
  Mesh mesh = octahedron();
  mesh.faces(3, 2) = 9;
  expect_invalid([&] { prepare_mesh(mesh); }, "face 3 has vertex index 9, mesh has 6 vertices");
  mesh = octahedron();
  mesh.vertices(4, 1) = std::numeric_limits<double>::infinity();
  expect_invalid([&] { prepare_mesh(mesh); }, "vertex 4 has a non-finite coordinate");
  PrepareOptions options;
  options.zero_area_fraction = -1;
  expect_invalid([&] { prepare_mesh(octahedron(), options); }, "zero_area_fraction must be a finite number >= 0");
}

TEST(PrepareMesh, CleanClosedMeshKeepsIdsFacesAndReportsNothing) {
  const Mesh input = octahedron();
  const PreparedMesh prepared = prepare_mesh(input);
  const MeshReport& report = prepared.report;
  EXPECT_TRUE(report.repairs.empty());
  EXPECT_TRUE(report.warnings.empty());
  EXPECT_EQ(report.input_vertices, 6);
  EXPECT_EQ(report.input_faces, 8);
  EXPECT_EQ(report.vertices, 6);
  EXPECT_EQ(report.faces, 8);
  EXPECT_EQ(report.components, 1);
  EXPECT_EQ(report.boundary_loops, 0);
  EXPECT_EQ(report.euler_characteristic, 2);
  EXPECT_EQ(report.genus, 0);
  EXPECT_TRUE(report.closed);
  EXPECT_FALSE(report.flipped_orientation);
  EXPECT_EQ(prepared.mesh.faces, input.faces);
  for (int v = 0; v < 6; ++v) {
    EXPECT_EQ(prepared.input_vertex[v], v);
    EXPECT_EQ(prepared.mesh_vertex[v], v);
  }
  EXPECT_EQ(prepared.input_face, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
}

TEST(PrepareMesh, FaceWithRepeatedVertexIsDropped) {
  Mesh mesh = octahedron();
  mesh.faces.conservativeResize(9, 3);
  mesh.faces.row(8) << 0, 0, 1;
  const PreparedMesh prepared = prepare_mesh(mesh);
  ASSERT_EQ(prepared.report.repairs.size(), 1u);
  EXPECT_EQ(prepared.report.repairs[0], "dropped 1 face with a repeated vertex (8)");
  EXPECT_EQ(prepared.report.faces, 8);
  EXPECT_TRUE(prepared.report.closed);
  EXPECT_EQ(prepared.report.euler_characteristic, 2);
}

// Face (0, 2, 4) replaced by (0, 6, 4), (6, 2, 4) and the flat cap (0, 2, 6) with vertex 6 on
// edge (0, 2), 0.4 of the way from vertex 0: closed, manifold, one zero-area face.
Mesh octahedron_with_flat_cap() {
  const Mesh octa = octahedron();
  Mesh mesh = octa;
  mesh.vertices.conservativeResize(7, 3);
  mesh.vertices.row(6) = 0.6 * octa.vertices.row(0) + 0.4 * octa.vertices.row(2);
  mesh.faces.conservativeResize(10, 3);
  mesh.faces.row(0) << 0, 6, 4;
  mesh.faces.row(8) << 6, 2, 4;
  mesh.faces.row(9) << 0, 2, 6;
  return mesh;
}

TEST(PrepareMesh, ZeroAreaCapIsCollapsedAndTheSurfaceStaysClosed) {
  const PreparedMesh prepared = prepare_mesh(octahedron_with_flat_cap());
  const MeshReport& report = prepared.report;
  ASSERT_EQ(report.repairs.size(), 1u) << report.repairs[0];
  EXPECT_NE(report.repairs[0].find("collapsed the shortest edge of 1 zero-area face (area < 1e-08 × mean face area; 9)"),
            std::string::npos)
      << report.repairs[0];
  EXPECT_NE(report.repairs[0].find("removing 2 faces"), std::string::npos) << report.repairs[0];
  EXPECT_TRUE(report.closed);
  EXPECT_EQ(report.boundary_loops, 0);
  EXPECT_EQ(report.euler_characteristic, 2);
  EXPECT_EQ(report.vertices, 6);
  EXPECT_EQ(report.faces, 8);
  // The shortest cap edge is (0, 6): vertex 6 merges into the kept vertex 0.
  EXPECT_EQ(prepared.mesh_vertex[6], prepared.mesh_vertex[0]);
  EXPECT_EQ(prepared.to_mesh_vertex(6), 0);
  EXPECT_TRUE(consistently_oriented(prepared.mesh));
  EXPECT_GT(signed_volume(prepared.mesh), 0);
}

// Edge (0, 2) split at a vertex 6 coincident with vertex 0: two zero-area needles.
TEST(PrepareMesh, CoincidentVertexNeedlesCollapseBackToTheOctahedron) {
  Mesh mesh = octahedron();
  mesh.vertices.conservativeResize(7, 3);
  mesh.vertices.row(6) = mesh.vertices.row(0);
  mesh.faces.conservativeResize(10, 3);
  mesh.faces.row(0) << 0, 6, 4;
  mesh.faces.row(4) << 2, 6, 5;
  mesh.faces.row(8) << 6, 2, 4;
  mesh.faces.row(9) << 6, 0, 5;
  const PreparedMesh prepared = prepare_mesh(mesh);
  EXPECT_NE(prepared.report.repairs.at(0).find("1 zero-area face"), std::string::npos) << prepared.report.repairs[0];
  EXPECT_TRUE(prepared.report.closed);
  EXPECT_EQ(prepared.report.euler_characteristic, 2);
  EXPECT_EQ(prepared.report.faces, 8);
  EXPECT_EQ(prepared.to_mesh_vertex(6), prepared.to_mesh_vertex(0));
}

TEST(PrepareMesh, ThirdFaceOnAnEdgeIsANonManifoldError) {
  Mesh mesh = octahedron();
  mesh.vertices.conservativeResize(7, 3);
  mesh.vertices.row(6) << 2, 2, 2;
  mesh.faces.conservativeResize(9, 3);
  mesh.faces.row(8) << 0, 2, 6;
  expect_invalid([&] { prepare_mesh(mesh); }, "face 8 uses edge (0, 2), which already has two faces: non-manifold edge");
}

TEST(PrepareMesh, MobiusStripIsNotOrientable) {
  expect_invalid([] { prepare_mesh(mobius_strip(12)); }, "surface is not orientable (conflict at edge (");
}

TEST(PrepareMesh, LargestComponentByAreaIsKept) {
  // The small tetrahedron comes first in the file: area decides, not order.
  const Mesh mesh = disjoint_union(tetrahedron(0.1, Eigen::Vector3d(5, 0, 0)), octahedron());
  const PreparedMesh prepared = prepare_mesh(mesh);
  const MeshReport& report = prepared.report;
  EXPECT_EQ(report.components, 2);
  ASSERT_EQ(report.repairs.size(), 1u);
  EXPECT_EQ(report.repairs[0],
            "kept the largest of 2 connected components by area (8 faces); dropped 1 component with 4 faces");
  EXPECT_EQ(report.vertices, 6);
  EXPECT_EQ(report.faces, 8);
  EXPECT_TRUE(report.closed);
  for (int v = 0; v < 4; ++v) EXPECT_EQ(prepared.mesh_vertex[v], -1);
  for (int v = 0; v < 6; ++v) {
    EXPECT_EQ(prepared.to_mesh_vertex(v + 4), v);
    EXPECT_EQ(prepared.input_vertex[v], v + 4);
  }
  EXPECT_EQ(prepared.input_face.front(), 4);
  expect_invalid([&] { prepared.to_mesh_vertex(2); }, "vertex id 2 is not part of the prepared mesh");
  expect_invalid([&] { prepared.to_mesh_vertex(10); }, "vertex id 10 is out of range: the input mesh has 10 vertices");
  expect_invalid([&] { prepared.to_mesh_vertex(-1); }, "vertex id -1 is out of range");

  PrepareOptions strict;
  strict.keep_largest_component = false;
  expect_invalid([&] { prepare_mesh(mesh, strict); }, "mesh has 2 connected components");
}

TEST(PrepareMesh, UnreferencedVerticesAreIgnoredAndReported) {
  Mesh mesh = octahedron();
  mesh.vertices.conservativeResize(8, 3);
  mesh.vertices.row(6) << 9, 9, 9;
  mesh.vertices.row(7) << -9, 9, 9;
  const PreparedMesh prepared = prepare_mesh(mesh);
  ASSERT_EQ(prepared.report.repairs.size(), 1u);
  EXPECT_EQ(prepared.report.repairs[0], "ignored 2 unreferenced vertices (used by no face)");
  EXPECT_EQ(prepared.report.vertices, 6);
  EXPECT_EQ(prepared.mesh_vertex[7], -1);
  // Unreferenced far-away vertices do not move the centroid.
  EXPECT_LT(prepared.centroid.norm(), 1e-15);
}

TEST(PrepareMesh, BoundaryLoopsAreCounted) {
  const PreparedMesh plane = prepare_mesh(plane_patch(4));
  EXPECT_EQ(plane.report.boundary_loops, 1);
  EXPECT_FALSE(plane.report.closed);
  EXPECT_EQ(plane.report.euler_characteristic, 1);
  EXPECT_EQ(plane.report.genus, 0);
  EXPECT_TRUE(any_contains(plane.report.warnings, "mesh has 1 boundary loop:"));

  const PreparedMesh cylinder = prepare_mesh(open_cylinder(16, 3));
  EXPECT_EQ(cylinder.report.boundary_loops, 2);
  EXPECT_EQ(cylinder.report.euler_characteristic, 0);
  EXPECT_EQ(cylinder.report.genus, 0);
  EXPECT_TRUE(any_contains(cylinder.report.warnings, "mesh has 2 boundary loops:"));
}

TEST(PrepareMesh, TorusHasGenusOne) {
  const PreparedMesh prepared = prepare_mesh(torus(24, 12));
  EXPECT_TRUE(prepared.report.closed);
  EXPECT_EQ(prepared.report.euler_characteristic, 0);
  EXPECT_EQ(prepared.report.genus, 1);
  EXPECT_GT(signed_volume(prepared.mesh), 0);
}

TEST(PrepareMesh, InconsistentOrientationIsFixedByReversingTheMinority) {
  Mesh mesh = octahedron();
  for (int f : {1, 6}) std::swap(mesh.faces(f, 1), mesh.faces(f, 2));
  ASSERT_FALSE(consistently_oriented(mesh));
  const PreparedMesh prepared = prepare_mesh(mesh);
  ASSERT_EQ(prepared.report.repairs.size(), 1u);
  EXPECT_EQ(prepared.report.repairs[0], "reversed 2 faces to make the orientation consistent with their neighbours");
  EXPECT_FALSE(prepared.report.flipped_orientation);
  EXPECT_TRUE(consistently_oriented(prepared.mesh));
  EXPECT_EQ(prepared.mesh.faces, octahedron().faces);
}

TEST(PrepareMesh, InwardClosedMeshIsFlippedToPositiveVolume) {
  const Mesh inward = reversed(octahedron());
  ASSERT_LT(signed_volume(inward), 0);
  const PreparedMesh prepared = prepare_mesh(inward);
  EXPECT_TRUE(prepared.report.flipped_orientation);
  EXPECT_TRUE(any_contains(prepared.report.repairs, "enclosed signed volume was negative"));
  EXPECT_GT(signed_volume(prepared.mesh), 0);
  EXPECT_TRUE(consistently_oriented(prepared.mesh));
  EXPECT_TRUE(prepared.report.warnings.empty());

  PrepareOptions keep;
  keep.orient_outward = false;
  const PreparedMesh kept = prepare_mesh(inward, keep);
  EXPECT_FALSE(kept.report.flipped_orientation);
  EXPECT_LT(signed_volume(kept.mesh), 0);
}

TEST(PrepareMesh, OpenMeshIsOrientedByItsFanClosedVolume) {
  const PreparedMesh outward = prepare_mesh(open_cylinder(16, 3));
  EXPECT_FALSE(outward.report.flipped_orientation);
  EXPECT_TRUE(any_contains(outward.report.warnings, "closed by a fan over each boundary loop"));

  const PreparedMesh inward = prepare_mesh(reversed(open_cylinder(16, 3)));
  EXPECT_TRUE(inward.report.flipped_orientation);
  EXPECT_TRUE(any_contains(inward.report.repairs, "fan-closed signed volume was negative"));
  EXPECT_EQ(inward.mesh.faces, outward.mesh.faces);
}

TEST(PrepareMesh, FlatPatchKeepsItsInputOrientation) {
  for (const bool flip : {false, true}) {
    SCOPED_TRACE(flip ? "-z" : "+z");
    const Mesh patch = flip ? reversed(plane_patch(3)) : plane_patch(3);
    const PreparedMesh prepared = prepare_mesh(patch);
    EXPECT_FALSE(prepared.report.flipped_orientation);
    EXPECT_EQ(prepared.mesh.faces, patch.faces);
    EXPECT_TRUE(any_contains(prepared.report.warnings, "encloses no volume, so outward is undefined"));
  }
}

TEST(PrepareMesh, NormalisationGivesUnitAreaAndZeroCentroid) {
  Mesh input = torus(30, 10);
  input.vertices.col(0) *= 3.0;
  input.vertices.col(2) *= 0.5;
  input.vertices.rowwise() += Eigen::RowVector3d(10, -4, 7);
  const double input_area = total_area(input);
  const PreparedMesh prepared = prepare_mesh(input);
  const Mesh& mesh = prepared.mesh;
  EXPECT_NEAR(total_area(mesh), 1.0, 1e-12);
  EXPECT_NEAR(prepared.report.input_area, input_area, 1e-12 * input_area);
  EXPECT_NEAR(prepared.scale, 1.0 / std::sqrt(input_area), 1e-15);
  const Eigen::VectorXd areas = face_areas(mesh);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int f = 0; f < mesh.num_faces(); ++f)
    centroid += areas[f] * (mesh.vertices.row(mesh.faces(f, 0)) + mesh.vertices.row(mesh.faces(f, 1)) +
                            mesh.vertices.row(mesh.faces(f, 2))).transpose() / 3.0;
  EXPECT_LT(centroid.norm(), 1e-12);
  EXPECT_NEAR((prepared.centroid - Eigen::Vector3d(10, -4, 7)).norm(), 0, 1e-9);
  for (int v = 0; v < mesh.num_vertices(); ++v)
    EXPECT_LT((mesh.vertices.row(v) - (input.vertices.row(v) - prepared.centroid.transpose()) * prepared.scale).norm(),
              1e-15);

  PrepareOptions raw;
  raw.normalise = false;
  const PreparedMesh same = prepare_mesh(input, raw);
  EXPECT_EQ(same.mesh.vertices, input.vertices);
  EXPECT_EQ(same.scale, 1.0);
  EXPECT_EQ(same.centroid, Eigen::Vector3d::Zero());
}

// --- The steps of prepare_mesh one by one (core/mesh_repair.hpp), exact results.

using internal::BoundaryLoop;
using internal::MeshRepair;
using internal::Triangle;

std::vector<Triangle> triangles(const Mesh& mesh) {
  std::vector<Triangle> out;
  for (int f = 0; f < mesh.num_faces(); ++f) out.push_back({mesh.faces(f, 0), mesh.faces(f, 1), mesh.faces(f, 2)});
  return out;
}

TEST(MeshRepairSteps, EdgeAdjacencyOfTheOctahedron) {
  const Mesh octa = octahedron();
  MeshRepair r(octa, {});
  internal::edge_adjacency(r);
  EXPECT_EQ(r.edges.num_edges, 12);
  EXPECT_TRUE(r.edges.boundary.empty());
  // Face 0 is (0, 2, 4): edge 0→2 is shared with face 4 (2, 0, 5), 2→4 with face 1 (2, 1, 4),
  // 4→0 with face 3 (3, 0, 4); every neighbour runs the edge the other way.
  EXPECT_EQ(std::vector<int>(r.edges.across.begin(), r.edges.across.begin() + 3), (std::vector<int>{4, 1, 3}));
  EXPECT_EQ(std::count(r.edges.same_direction.begin(), r.edges.same_direction.end(), 1), 0);
  for (int h = 0; h < 24; ++h) {
    const int g = r.edges.across[h];
    ASSERT_GE(g, 0);
    EXPECT_NE(g, h / 3);
    EXPECT_EQ(std::count(r.edges.across.begin() + 3 * g, r.edges.across.begin() + 3 * g + 3, h / 3), 1);
  }
}

// Whichever face is flipped, the BFS seed (face 0) included, exactly that face is turned back.
TEST(MeshRepairSteps, OrientConsistentlyReversesTheOneFlippedFace) {
  for (const int flipped : {0, 5}) {
    SCOPED_TRACE("flipped face " + std::to_string(flipped));
    Mesh mesh = octahedron();
    std::swap(mesh.faces(flipped, 1), mesh.faces(flipped, 2));
    MeshRepair r(mesh, {});
    internal::edge_adjacency(r);
    EXPECT_EQ(std::count(r.edges.same_direction.begin(), r.edges.same_direction.end(), 1), 6);
    internal::orient_consistently(r);
    EXPECT_EQ(r.faces, triangles(octahedron()));
    EXPECT_EQ(r.patches.size, std::vector<int>{8});
    EXPECT_EQ(r.patches.of_face, std::vector<int>(8, 0));
    EXPECT_EQ(r.report.repairs,
              std::vector<std::string>{"reversed 1 face to make the orientation consistent with their neighbours"});
  }
}

// open_cylinder(6, 2): rings of vertices 0-5 (z = 0), 6-11, 12-17 (z = 2). The bottom edges run
// i → i+1 in faces 0, 2, ..., 10; the top ones 12+i+1 → 12+i in faces 13, 15, ..., 23.
TEST(MeshRepairSteps, BoundaryLoopsOfAnOpenCylinder) {
  const Mesh cylinder = open_cylinder(6, 2);
  MeshRepair r(cylinder, {});
  internal::edge_adjacency(r);
  internal::orient_consistently(r);
  internal::boundary_loops(r);
  ASSERT_EQ(r.loops.size(), 2u);
  const auto from = [](const BoundaryLoop& loop) {
    std::vector<int> out;
    for (const auto& edge : loop) out.push_back(edge.from);
    return out;
  };
  const auto face = [](const BoundaryLoop& loop) {
    std::vector<int> out;
    for (const auto& edge : loop) out.push_back(edge.face);
    return out;
  };
  EXPECT_EQ(from(r.loops[0]), (std::vector<int>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(face(r.loops[0]), (std::vector<int>{0, 2, 4, 6, 8, 10}));
  EXPECT_EQ(from(r.loops[1]), (std::vector<int>{12, 17, 16, 15, 14, 13}));
  EXPECT_EQ(face(r.loops[1]), (std::vector<int>{23, 21, 19, 17, 15, 13}));
  for (const BoundaryLoop& loop : r.loops)
    for (size_t e = 0; e < loop.size(); ++e) EXPECT_EQ(loop[e].to, loop[(e + 1) % loop.size()].from);
  EXPECT_EQ(r.edges.num_edges, 6 * 2 * 3 + 6);
}

TEST(MeshRepairSteps, KeepLargestComponentKeepsTheOctahedronsFaces) {
  const Mesh two = disjoint_union(tetrahedron(0.1, Eigen::Vector3d(5, 0, 0)), octahedron());
  MeshRepair r(two, {});
  internal::keep_largest_component(r);
  std::vector<Triangle> expected = triangles(octahedron());
  for (Triangle& t : expected)
    for (int& v : t) v += 4;
  EXPECT_EQ(r.faces, expected);
  EXPECT_EQ(r.input_face, (std::vector<int>{4, 5, 6, 7, 8, 9, 10, 11}));
  EXPECT_EQ(r.report.components, 2);
  EXPECT_EQ(r.report.repairs, std::vector<std::string>{"kept the largest of 2 connected components by area "
                                                       "(8 faces); dropped 1 component with 4 faces"});
}

// The cap of ZeroAreaCapIsCollapsedAndTheSurfaceStaysClosed: face 9 = (0, 2, 6) loses its
// shortest edge (0, 6), which also empties face 0 = (0, 6, 4); face 8 = (6, 2, 4) becomes (0, 2, 4).
TEST(MeshRepairSteps, CollapseZeroAreaFacesMergesIntoTheSmallerId) {
  const Mesh capped = octahedron_with_flat_cap();
  MeshRepair r(capped, {});
  internal::collapse_zero_area_faces(r);
  EXPECT_EQ(r.merged_into, (std::vector<int>{0, 1, 2, 3, 4, 5, 0}));
  EXPECT_EQ(r.input_face, (std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8}));
  EXPECT_EQ(r.faces.back(), (Triangle{0, 2, 4}));
  EXPECT_EQ(r.after_collapse, " (after collapsing 1 zero-area face)");
}

TEST(PrepareMesh, HundredThousandVertexMeshPreparesQuickly) {
  const Mesh input = torus(400, 250);  // 100 000 vertices, 200 000 faces
  const auto start = std::chrono::steady_clock::now();
  const PreparedMesh prepared = prepare_mesh(input);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cout << "prepare_mesh: 100k-vertex torus in " << ms << " ms\n";
  RecordProperty("prepare_ms", std::to_string(ms));
  EXPECT_EQ(prepared.report.vertices, 100000);
  EXPECT_EQ(prepared.report.genus, 1);
  EXPECT_TRUE(prepared.report.repairs.empty());
}

TEST(PrepareMesh, Shrec07Mesh8IsOneClosedSphere) {
  const std::string path = std::string(SRD_DATA_DIR) + "/shrec07/meshes/8.off";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not found";
  const PreparedMesh prepared = prepare_mesh(read_mesh(path));
  const MeshReport& report = prepared.report;
  EXPECT_EQ(report.input_vertices, 11015);
  EXPECT_EQ(report.vertices, 11015);
  EXPECT_EQ(report.components, 1);
  EXPECT_TRUE(report.closed);
  EXPECT_EQ(report.euler_characteristic, 2);
  EXPECT_EQ(report.genus, 0);
  EXPECT_GT(signed_volume(prepared.mesh), 0);
  EXPECT_NEAR(total_area(prepared.mesh), 1.0, 1e-12);
}

}  // namespace
}  // namespace srd
