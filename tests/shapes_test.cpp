// Generated shapes (core/shapes.hpp): counts, topology, orientation, and the humanoid's landmarks,
// poses, near-isometry, triangle quality and chirality. Figures printed here ("[measured]") are the
// ones the tolerances below were set from.

#include "core/shapes.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <map>
#include <numeric>
#include <thread>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/mesh_check.hpp"
#include "core/srd.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

// ---- topology and geometry helpers -----------------------------------------------------------

struct EdgeReport {
  int edges = 0;          // undirected
  int boundary = 0;       // in one face
  int non_manifold = 0;   // in three or more faces
  int same_direction = 0; // in two faces that traverse it the same way (inconsistent orientation)
};

std::int64_t key(int a, int b) { return (static_cast<std::int64_t>(a) << 32) | static_cast<std::uint32_t>(b); }

EdgeReport edge_report(const Mesh& mesh) {
  // For the undirected edge {a, b}: count of a→b and b→a traversals.
  std::unordered_map<std::int64_t, std::array<int, 2>> uses;
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      if (a < b) ++uses[key(a, b)][0];
      else ++uses[key(b, a)][1];
    }
  EdgeReport r;
  r.edges = static_cast<int>(uses.size());
  for (const auto& [k, u] : uses) {
    const int total = u[0] + u[1];
    if (total == 1) ++r.boundary;
    else if (total > 2) ++r.non_manifold;
    else if (u[0] != 1) ++r.same_direction;
  }
  return r;
}

// Closed, manifold, consistently oriented: each undirected edge in exactly two faces, once each way.
void expect_closed_oriented_manifold(const Mesh& mesh) {
  const EdgeReport r = edge_report(mesh);
  EXPECT_EQ(r.boundary, 0);
  EXPECT_EQ(r.non_manifold, 0);
  EXPECT_EQ(r.same_direction, 0);
  EXPECT_EQ(2 * r.edges, 3 * mesh.num_faces());
}

int euler_characteristic(const Mesh& mesh) {
  return mesh.num_vertices() - edge_report(mesh).edges + mesh.num_faces();
}

int connected_components(const Mesh& mesh) {
  std::vector<int> parent(mesh.num_vertices());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 1; k < 3; ++k) parent[find(mesh.faces(f, k))] = find(mesh.faces(f, 0));
  int roots = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v) roots += find(v) == v;
  return roots;
}

double signed_volume(const Mesh& mesh) {
  double v = 0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)), b = mesh.vertices.row(mesh.faces(f, 1)),
                          c = mesh.vertices.row(mesh.faces(f, 2));
    v += a.dot(b.cross(c)) / 6;
  }
  return v;
}

double min_angle_degrees(const Mesh& mesh) {
  double worst = 180;
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = mesh.vertices.row(mesh.faces(f, k));
      const Eigen::Vector3d a = Eigen::Vector3d(mesh.vertices.row(mesh.faces(f, (k + 1) % 3))) - p;
      const Eigen::Vector3d b = Eigen::Vector3d(mesh.vertices.row(mesh.faces(f, (k + 2) % 3))) - p;
      worst = std::min(worst, std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg);
    }
  return worst;
}

// Fraction of triangles with their smallest angle below `degrees`.
double fraction_below(const Mesh& mesh, double degrees) {
  int below = 0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    double m = 180;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = mesh.vertices.row(mesh.faces(f, k));
      const Eigen::Vector3d a = Eigen::Vector3d(mesh.vertices.row(mesh.faces(f, (k + 1) % 3))) - p;
      const Eigen::Vector3d b = Eigen::Vector3d(mesh.vertices.row(mesh.faces(f, (k + 2) % 3))) - p;
      m = std::min(m, std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg);
    }
    below += m < degrees;
  }
  return static_cast<double>(below) / mesh.num_faces();
}

// Segment pq against triangle abc (Möller-Trumbore), strictly inside both.
bool segment_hits_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& a,
                           const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d d = q - p, e1 = b - a, e2 = c - a;
  const Eigen::Vector3d h = d.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-300) return false;
  const Eigen::Vector3d s = p - a;
  const double u = s.dot(h) / det;
  if (u <= 0 || u >= 1) return false;
  const Eigen::Vector3d qv = s.cross(e1);
  const double v = d.dot(qv) / det;
  if (v <= 0 || u + v >= 1) return false;
  const double t = e2.dot(qv) / det;
  return t > 0 && t < 1;
}

// Pairs of triangles without a shared vertex that cross each other. Two non-coplanar triangles
// intersect iff an edge of one crosses the other, so six segment tests decide a pair; a uniform
// grid of bounding boxes keeps the candidate pairs few.
int self_intersections(const Mesh& mesh) {
  const int nf = mesh.num_faces();
  const double cell = 2 * mean_edge_length(mesh);
  const Eigen::RowVector3d lo = mesh.vertices.colwise().minCoeff();
  std::unordered_map<std::int64_t, std::vector<int>> grid;
  auto cell_of = [&](double x, double l) { return static_cast<std::int64_t>(std::floor((x - l) / cell)); };
  for (int f = 0; f < nf; ++f) {
    Eigen::RowVector3d bmin = mesh.vertices.row(mesh.faces(f, 0)), bmax = bmin;
    for (int k = 1; k < 3; ++k) {
      bmin = bmin.cwiseMin(mesh.vertices.row(mesh.faces(f, k)));
      bmax = bmax.cwiseMax(mesh.vertices.row(mesh.faces(f, k)));
    }
    for (auto i = cell_of(bmin.x(), lo.x()); i <= cell_of(bmax.x(), lo.x()); ++i)
      for (auto j = cell_of(bmin.y(), lo.y()); j <= cell_of(bmax.y(), lo.y()); ++j)
        for (auto k = cell_of(bmin.z(), lo.z()); k <= cell_of(bmax.z(), lo.z()); ++k)
          grid[(i * 4096 + j) * 4096 + k].push_back(f);
  }
  std::vector<std::int64_t> pairs;
  for (const auto& [c, faces] : grid)
    for (std::size_t i = 0; i < faces.size(); ++i)
      for (std::size_t j = i + 1; j < faces.size(); ++j)
        pairs.push_back(key(std::min(faces[i], faces[j]), std::max(faces[i], faces[j])));
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  int crossings = 0;
  for (std::int64_t pr : pairs) {
    const int f = static_cast<int>(pr >> 32), g = static_cast<int>(pr & 0xffffffff);
    bool shared = false;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) shared |= mesh.faces(f, a) == mesh.faces(g, b);
    if (shared) continue;
    auto v = [&](int face, int k) -> Eigen::Vector3d { return mesh.vertices.row(mesh.faces(face, k)); };
    bool hit = false;
    for (int k = 0; k < 3 && !hit; ++k) {
      hit |= segment_hits_triangle(v(f, k), v(f, (k + 1) % 3), v(g, 0), v(g, 1), v(g, 2));
      hit |= segment_hits_triangle(v(g, k), v(g, (k + 1) % 3), v(f, 0), v(f, 1), v(f, 2));
    }
    crossings += hit;
  }
  return crossings;
}

// Relative change of every edge's length and of the total area between two embeddings of the
// same connectivity.
struct Distortion {
  double area_change = 0;  // |A1 − A0| / A0
  double edge_median = 0, edge_p95 = 0, edge_max = 0;
};

Distortion distortion(const Mesh& a, const Mesh& b) {
  Distortion d;
  d.area_change = std::abs(total_area(b) - total_area(a)) / total_area(a);
  std::vector<double> changes;
  for (int f = 0; f < a.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int i = a.faces(f, k), j = a.faces(f, (k + 1) % 3);
      if (i > j) continue;  // each interior edge once
      const double la = (a.vertices.row(i) - a.vertices.row(j)).norm();
      const double lb = (b.vertices.row(i) - b.vertices.row(j)).norm();
      changes.push_back(std::abs(lb - la) / la);
    }
  std::sort(changes.begin(), changes.end());
  d.edge_median = changes[changes.size() / 2];
  d.edge_p95 = changes[changes.size() * 95 / 100];
  d.edge_max = changes.back();
  return d;
}

// Breadth-first hop distances over mesh edges: pose-independent, so they tell connectivity-level
// facts (which hand carries the thumb) apart from geometry.
std::vector<int> hop_distances(const Mesh& mesh, int source) {
  std::vector<std::vector<int>> adjacent(mesh.num_vertices());
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) adjacent[mesh.faces(f, k)].push_back(mesh.faces(f, (k + 1) % 3));
  std::vector<int> hops(mesh.num_vertices(), -1);
  std::vector<int> queue = {source};
  hops[source] = 0;
  for (std::size_t head = 0; head < queue.size(); ++head)
    for (int w : adjacent[queue[head]])
      if (hops[w] < 0) {
        hops[w] = hops[queue[head]] + 1;
        queue.push_back(w);
      }
  return hops;
}

Eigen::Vector3d position(const Humanoid& h, int vertex) { return h.mesh.vertices.row(vertex); }
Eigen::Vector3d position(const Humanoid& h, Landmark l) { return position(h, h.landmark(l)); }

// A pose from joint angles in degrees, in HumanoidPose's order.
HumanoidPose pose_degrees(double left_shoulder, double right_shoulder, double left_elbow, double right_elbow,
                          double left_hip, double right_hip, double left_knee, double right_knee, double neck) {
  return {left_shoulder * kDeg, right_shoulder * kDeg, left_elbow * kDeg, right_elbow * kDeg, left_hip * kDeg,
          right_hip * kDeg,     left_knee * kDeg,      right_knee * kDeg, neck * kDeg};
}

// ~40-60° bends at shoulders, elbows, hips and knees, plus a neck tilt.
HumanoidPose bent_pose() { return pose_degrees(50, -40, 60, 45, 50, -40, 60, 45, 20); }

// Every joint at ~70°, the stated range free of self-intersections; the right shoulder only 40°,
// since lowering 45°+ presses the arm against the torso.
HumanoidPose extreme_pose() { return pose_degrees(70, 40, 70, 70, 70, -40, 70, 70, -30); }

// ---- icosphere, torus, plane ------------------------------------------------------------------

TEST(Icosphere, CountsRadiusEulerAndOrientation) {
  for (int n = 0; n <= 4; ++n) {
    const Mesh m = icosphere(n, 2.5);
    const int p = 1 << (2 * n);
    EXPECT_EQ(m.num_vertices(), 10 * p + 2);
    EXPECT_EQ(m.num_faces(), 20 * p);
    EXPECT_NEAR((m.vertices.rowwise().norm().array() - 2.5).abs().maxCoeff(), 0.0, 1e-12);
    EXPECT_EQ(euler_characteristic(m), 2);
    expect_closed_oriented_manifold(m);
    EXPECT_GT(signed_volume(m), 0);
    // Each face's normal points away from the centre, not just the sum.
    const auto normals = face_normals(m);
    for (int f = 0; f < m.num_faces(); ++f)
      ASSERT_GT(normals.row(f).dot(m.vertices.row(m.faces(f, 0))), 0) << "face " << f;
  }
  // Inscribed polyhedron: volume approaches 4/3 π r³ from below (measured ratio 0.99784 at n = 4).
  const Mesh fine = icosphere(4, 1.0);
  EXPECT_LT(signed_volume(fine), 4.0 / 3 * kPi);
  EXPECT_GT(signed_volume(fine), 0.997 * 4.0 / 3 * kPi);
}

TEST(Torus, CountsEulerZeroClosedOutward) {
  const Mesh m = torus(48, 24, 1.0, 0.35);
  EXPECT_EQ(m.num_vertices(), 48 * 24);
  EXPECT_EQ(m.num_faces(), 2 * 48 * 24);
  EXPECT_EQ(euler_characteristic(m), 0);
  expect_closed_oriented_manifold(m);
  EXPECT_EQ(connected_components(m), 1);
  // 2π² R r² for the smooth torus; the inscribed polyhedron is slightly smaller (measured 0.98580).
  const double exact = 2 * kPi * kPi * 1.0 * 0.35 * 0.35;
  EXPECT_GT(signed_volume(m), 0.984 * exact);
  EXPECT_LT(signed_volume(m), exact);
}

TEST(PlanePatch, CountsPlanarCounterClockwiseFromAbove) {
  const Mesh m = plane_patch(10, 2.0);
  EXPECT_EQ(m.num_vertices(), 121);
  EXPECT_EQ(m.num_faces(), 200);
  EXPECT_EQ(m.vertices.col(2).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_NEAR(total_area(m), 4.0, 1e-12);
  EXPECT_DOUBLE_EQ(m.vertices.col(0).minCoeff(), 0.0);
  EXPECT_DOUBLE_EQ(m.vertices.col(1).maxCoeff(), 2.0);
  const auto normals = face_normals(m);
  EXPECT_NEAR(normals.col(2).minCoeff(), 1.0, 1e-12);
  const EdgeReport r = edge_report(m);
  EXPECT_EQ(r.boundary, 40);  // 4 sides × 10 edges
  EXPECT_EQ(r.non_manifold, 0);
  EXPECT_EQ(r.same_direction, 0);
  EXPECT_EQ(euler_characteristic(m), 1);
}

TEST(Shapes, InvalidArgumentsThrowTyped) {
  auto kind_of = [](auto&& make) {
    try {
      make();
    } catch (const Error& e) {
      return e.kind();
    }
    return ErrorKind::kInternal;
  };
  EXPECT_EQ(kind_of([] { icosphere(-1); }), ErrorKind::kInvalidArgument);
  EXPECT_EQ(kind_of([] { icosphere(2, 0.0); }), ErrorKind::kInvalidArgument);
  EXPECT_EQ(kind_of([] { torus(2, 8); }), ErrorKind::kInvalidArgument);
  EXPECT_EQ(kind_of([] { torus(8, 8, 0.3, 0.35); }), ErrorKind::kInvalidArgument);
  EXPECT_EQ(kind_of([] { plane_patch(0); }), ErrorKind::kInvalidArgument);
  EXPECT_EQ(kind_of([] { humanoid({.subdivisions = 0, .pose = {}}); }), ErrorKind::kInvalidArgument);
  EXPECT_EQ(kind_of([] { humanoid({.subdivisions = 6, .pose = {}}); }), ErrorKind::kInvalidArgument);
  HumanoidOptions nan_pose;
  nan_pose.pose.left_knee = std::nan("");
  EXPECT_EQ(kind_of([&] { humanoid(nan_pose); }), ErrorKind::kInvalidArgument);
  EXPECT_EQ(kind_of([] { humanoid({.subdivisions = 2, .pose = {}, .left_arm_scale = 0.4}); }),
            ErrorKind::kInvalidArgument);
}

TEST(Shapes, LandmarkNames) {
  EXPECT_STREQ(landmark_name(Landmark::kHeadTop), "head_top");
  EXPECT_STREQ(landmark_name(Landmark::kLeftHand), "left_hand");
  EXPECT_STREQ(landmark_name(Landmark::kRightHand), "right_hand");
  EXPECT_STREQ(landmark_name(Landmark::kLeftFoot), "left_foot");
  EXPECT_STREQ(landmark_name(Landmark::kRightFoot), "right_foot");
}

// ---- humanoid ---------------------------------------------------------------------------------

// Vertex counts: the cage has 226 quads (V0 = 228), so level n has 226·4^n + 2 vertices and
// 2·226·4^n triangles.
TEST(Humanoid, VertexCountsPerLevel) {
  const std::array<int, 4> expected = {906, 3618, 14466, 57858};
  for (int n = 1; n <= 4; ++n) {
    const Humanoid h = humanoid({.subdivisions = n, .pose = {}});
    EXPECT_EQ(h.mesh.num_vertices(), expected[n - 1]) << "level " << n;
    EXPECT_EQ(h.mesh.num_faces(), 2 * (expected[n - 1] - 2)) << "level " << n;
  }
}

TEST(Humanoid, ClosedManifoldGenusZeroOneComponentOutward) {
  for (int n = 1; n <= 4; ++n) {
    for (const HumanoidPose& pose : {HumanoidPose{}, bent_pose()}) {
      const Humanoid h = humanoid({.subdivisions = n, .pose = pose});
      SCOPED_TRACE("level " + std::to_string(n));
      expect_closed_oriented_manifold(h.mesh);
      EXPECT_EQ(euler_characteristic(h.mesh), 2);
      EXPECT_EQ(connected_components(h.mesh), 1);
      EXPECT_GT(signed_volume(h.mesh), 0.05);  // measured 0.0638 at level 3 (zero pose)
      EXPECT_TRUE(h.mesh.vertices.allFinite());
    }
  }
}

TEST(Humanoid, LandmarksAreTheFiveTipsInTheZeroPose) {
  const Humanoid h = humanoid();
  const Mesh& m = h.mesh;
  std::vector<int> ids(h.landmarks.begin(), h.landmarks.end());
  std::sort(ids.begin(), ids.end());
  EXPECT_EQ(std::unique(ids.begin(), ids.end()), ids.end()) << "landmark ids must be distinct";
  for (int id : h.landmarks) {
    EXPECT_GE(id, 0);
    EXPECT_LT(id, m.num_vertices());
  }
  // Proportions of a person 1.8 tall: measured bbox x ±0.719, y −0.340..0.276, z 0.028..1.826
  // (the deep back reaches y = 0.276). The hop, thumb and volume figures below were measured on
  // the first, front/back symmetric version; the present body passes the same bounds.
  const Eigen::RowVector3d lo = m.vertices.colwise().minCoeff(), hi = m.vertices.colwise().maxCoeff();
  EXPECT_NEAR(hi.z() - lo.z(), 1.8, 0.05);
  EXPECT_NEAR(lo.z(), 0.0, 0.05);

  const Eigen::Vector3d head = position(h, Landmark::kHeadTop), lh = position(h, Landmark::kLeftHand),
                        rh = position(h, Landmark::kRightHand), lf = position(h, Landmark::kLeftFoot),
                        rf = position(h, Landmark::kRightFoot);
  EXPECT_DOUBLE_EQ(head.z(), hi.z());  // the head top is the highest vertex
  EXPECT_GT(lh.x(), 0.6);              // its own left is +x
  EXPECT_LT(rh.x(), -0.6);
  EXPECT_GT(lh.x(), rh.x());
  EXPECT_GT(lf.x(), 0);
  EXPECT_LT(rf.x(), 0);
  // Hands: the far end of each arm along the zero pose's 45°-down arm direction (the arm is the
  // part with |x| > 0.3; torso and legs stay within |x| < 0.2).
  for (const double side : {1.0, -1.0}) {
    const Eigen::Vector3d dir = Eigen::Vector3d(side, 0, -1).normalized();
    const int tip = h.landmark(side > 0 ? Landmark::kLeftHand : Landmark::kRightHand);
    for (int v = 0; v < m.num_vertices(); ++v) {
      if (side * m.vertices(v, 0) > 0.3) {
        ASSERT_LE(dir.dot(m.vertices.row(v)), dir.dot(position(h, tip)) + 1e-12) << "vertex " << v;
      }
    }
  }
  // Feet: the toes are the front-most (−y) vertices, each on its own side.
  for (int v = 0; v < m.num_vertices(); ++v) {
    const double y = m.vertices(v, 1);
    ASSERT_GE(y, (m.vertices(v, 0) > 0 ? lf : rf).y() - 1e-12) << "vertex " << v;
  }
  // Far apart: Euclidean (the feet are closest, measured 0.215) and along the surface (hops).
  for (int a = 0; a < kNumLandmarks; ++a)
    for (int b = a + 1; b < kNumLandmarks; ++b)
      EXPECT_GT((position(h, h.landmarks[a]) - position(h, h.landmarks[b])).norm(), 0.2)
          << landmark_name(static_cast<Landmark>(a)) << " – " << landmark_name(static_cast<Landmark>(b));
  // Measured at level 3: 176 hops between the feet, 136-188 between any two tips.
  for (int a = 0; a < kNumLandmarks; ++a) {
    const std::vector<int> hops = hop_distances(m, h.landmarks[a]);
    for (int b = 0; b < kNumLandmarks; ++b)
      if (b != a) {
        EXPECT_GT(hops[h.landmarks[b]], 120);
      }
  }
  // The thumb is near the left hand tip but not at it (measured 0.133).
  EXPECT_GT((position(h, h.thumb_tip) - lh).norm(), 0.1);
  EXPECT_LT((position(h, h.thumb_tip) - lh).norm(), 0.2);
}

TEST(Humanoid, PosesKeepConnectivityLandmarksAndRigidSegments) {
  const Humanoid zero = humanoid();
  for (const HumanoidPose& pose : {bent_pose(), extreme_pose()}) {
    const Humanoid h = humanoid({.subdivisions = 3, .pose = pose});
    ASSERT_EQ(h.mesh.num_vertices(), zero.mesh.num_vertices());
    EXPECT_TRUE((h.mesh.faces.array() == zero.mesh.faces.array()).all());
    EXPECT_EQ(h.landmarks, zero.landmarks);
    EXPECT_EQ(h.thumb_tip, zero.thumb_tip);
    // The hand is rigid: tip-to-thumb distance unchanged; but the hand did move.
    const double d0 = (position(zero, zero.thumb_tip) - position(zero, Landmark::kLeftHand)).norm();
    const double d1 = (position(h, h.thumb_tip) - position(h, Landmark::kLeftHand)).norm();
    EXPECT_NEAR(d1, d0, 1e-12);
    EXPECT_GT((position(h, Landmark::kLeftHand) - position(zero, Landmark::kLeftHand)).norm(), 0.3);
  }
  // The torso does not move with the limbs: a pose leaves the torso vertices where they were.
  HumanoidPose neck_only;
  neck_only.neck = 0.3;
  const Humanoid tilted = humanoid({.subdivisions = 3, .pose = neck_only});
  EXPECT_NEAR((position(tilted, Landmark::kLeftHand) - position(zero, Landmark::kLeftHand)).norm(), 0, 1e-12);
  EXPECT_GT((position(tilted, Landmark::kHeadTop) - position(zero, Landmark::kHeadTop)).norm(), 0.05);
  // Positive neck tilt leans the head towards its own left (+x).
  EXPECT_GT(position(tilted, Landmark::kHeadTop).x(), 0.05);
}

// docs/design.md §1's deliberate chirality: a longer left arm, same ids, no self-intersection.
TEST(Humanoid, LongerLeftArmKeepsIdsAndStretchesOnlyThatArm) {
  const Humanoid base = humanoid({.subdivisions = 2, .pose = bent_pose()});
  const Humanoid chiral = humanoid({.subdivisions = 2, .pose = bent_pose(), .left_arm_scale = 1.3});
  ASSERT_EQ(chiral.mesh.num_vertices(), base.mesh.num_vertices());
  EXPECT_TRUE((chiral.mesh.faces.array() == base.mesh.faces.array()).all());
  EXPECT_EQ(chiral.landmarks, base.landmarks);
  auto reach = [](const Humanoid& h, Landmark hand) {  // head top to hand tip
    return (position(h, hand) - position(h, Landmark::kHeadTop)).norm();
  };
  EXPECT_NEAR(reach(chiral, Landmark::kRightHand), reach(base, Landmark::kRightHand), 1e-12);
  EXPECT_NEAR(reach(chiral, Landmark::kLeftFoot), reach(base, Landmark::kLeftFoot), 1e-12);
  EXPECT_GT(reach(chiral, Landmark::kLeftHand), reach(base, Landmark::kLeftHand) + 0.12);
  EXPECT_EQ(self_intersections(chiral.mesh), 0);
  EXPECT_EQ(self_intersections(humanoid({.subdivisions = 2, .pose = extreme_pose(), .left_arm_scale = 1.3}).mesh), 0);
}

TEST(Humanoid, JointDirectionsFollowThePoseFields) {
  const Humanoid zero = humanoid();
  HumanoidPose p;
  p.left_shoulder = p.right_shoulder = 0.5;  // raise both arms
  p.left_hip = 0.5;                          // left leg forward (−y)
  p.right_hip = -0.5;                        // right leg back (+y)
  const Humanoid h = humanoid({.subdivisions = 3, .pose = p});
  EXPECT_GT(position(h, Landmark::kLeftHand).z(), position(zero, Landmark::kLeftHand).z() + 0.2);
  EXPECT_GT(position(h, Landmark::kRightHand).z(), position(zero, Landmark::kRightHand).z() + 0.2);
  EXPECT_LT(position(h, Landmark::kLeftFoot).y(), position(zero, Landmark::kLeftFoot).y() - 0.2);
  EXPECT_GT(position(h, Landmark::kRightFoot).y(), position(zero, Landmark::kRightFoot).y() + 0.2);
  HumanoidPose q;
  q.left_elbow = q.right_elbow = 1.0;  // forearms forward (−y)
  q.left_knee = q.right_knee = 1.0;    // shins back (+y)
  const Humanoid k = humanoid({.subdivisions = 3, .pose = q});
  EXPECT_LT(position(k, Landmark::kLeftHand).y(), -0.15);
  EXPECT_LT(position(k, Landmark::kRightHand).y(), -0.15);
  EXPECT_GT(position(k, Landmark::kLeftFoot).y(), position(zero, Landmark::kLeftFoot).y() + 0.2);
  EXPECT_GT(position(k, Landmark::kRightFoot).y(), position(zero, Landmark::kRightFoot).y() + 0.2);
}

// Near-isometry between the zero pose and bent_pose() (all nine joints bent 20-60°). Measured:
//   level 2: area 1.18%, edge median 0.02%, p95 15.0%, max 47%
//   level 3: area 1.21%, edge median 0.05%, p95 14.8%, max 47%
//   level 4: area 1.22%, edge median 0.06%, p95 14.8%, max 47%
// (the first, front/back symmetric version: area 1.5%, p95 16%, max 43%).
// The change sits at the joints (inner side compressed, outer stretched, ~30% of the surface is
// next to a joint ring); a single joint at 70° moves area by < 0.8% and the p95 by < 1%.
TEST(Humanoid, ReposingIsNearIsometric) {
  for (int n = 2; n <= 4; ++n) {
    const Distortion d = distortion(humanoid({.subdivisions = n, .pose = {}}).mesh,
                                    humanoid({.subdivisions = n, .pose = bent_pose()}).mesh);
    std::cout << "[measured] level " << n << " bent pose: area change " << d.area_change << ", edge median "
              << d.edge_median << ", p95 " << d.edge_p95 << ", max " << d.edge_max << "\n";
    EXPECT_LT(d.area_change, 0.02);
    EXPECT_LT(d.edge_median, 0.005);
    EXPECT_LT(d.edge_p95, 0.18);
    EXPECT_LT(d.edge_max, 0.5);
  }
  const Mesh zero = humanoid().mesh;
  HumanoidPose single;
  double* fields[] = {&single.left_shoulder, &single.right_elbow, &single.left_hip, &single.right_knee, &single.neck};
  for (double* field : fields) {
    *field = 70 * kDeg;
    const Distortion d = distortion(zero, humanoid({.subdivisions = 3, .pose = single}).mesh);
    EXPECT_LT(d.area_change, 0.008);
    EXPECT_LT(d.edge_p95, 0.01);
    *field = 0;
  }
}

// Minimum triangle angle, zero pose / bent_pose() / extreme_pose(), measured:
//   level 2: 20.20° / 19.58° / 18.90°
//   level 3: 19.77° / 18.44° / 17.75°
//   level 4: 19.66° / 18.67° / 17.91°
// The zero pose's worst triangles are in the crotch cap and at the hip rings: the deep back
// (buttocks) stretches the bottom cells front to back. The first, front/back symmetric version
// measured 25.4° / 19.8° / 20.3° at level 3; the intrinsic asymmetry the SRD needs
// (IntrinsicallyFrontBackAsymmetric) costs ~5° in the zero pose.
TEST(Humanoid, TriangleQuality) {
  for (int n = 2; n <= 4; ++n) {
    const double zero = min_angle_degrees(humanoid({.subdivisions = n, .pose = {}}).mesh);
    const double bent = min_angle_degrees(humanoid({.subdivisions = n, .pose = bent_pose()}).mesh);
    const double extreme = min_angle_degrees(humanoid({.subdivisions = n, .pose = extreme_pose()}).mesh);
    std::cout << "[measured] level " << n << " min angle: zero " << zero << "°, bent " << bent << "°, extreme "
              << extreme << "°\n";
    EXPECT_GT(zero, 19.0);
    EXPECT_GT(bent, 17.5);
    EXPECT_GT(extreme, 17.0);
  }
  // Distribution at level 3, zero pose: none below 19°, 4.4% below 25°, 17.9% below 30°;
  // bent_pose(): 4.9% below 25°.
  const Mesh zero = humanoid().mesh;
  EXPECT_EQ(fraction_below(zero, 19.0), 0.0);
  EXPECT_LT(fraction_below(zero, 25.0), 0.06);
  EXPECT_LT(fraction_below(zero, 30.0), 0.20);
  EXPECT_LT(fraction_below(humanoid({.subdivisions = 3, .pose = bent_pose()}).mesh, 25.0), 0.06);
}

// Rings at the joints are spaced so that bends up to ~70° do not make the surface cross itself.
// Lowering an arm by more than 45° from the zero pose presses it into the torso (measured: 70°
// lower gives ~350 crossing pairs) — that range is outside what the pose promises.
TEST(Humanoid, NoSelfIntersectionsUpToSeventyDegrees) {
  EXPECT_EQ(self_intersections(humanoid({.subdivisions = 2, .pose = {}}).mesh), 0);
  EXPECT_EQ(self_intersections(humanoid({.subdivisions = 2, .pose = bent_pose()}).mesh), 0);
  EXPECT_EQ(self_intersections(humanoid({.subdivisions = 2, .pose = extreme_pose()}).mesh), 0);
  HumanoidPose other_way;  // the opposite senses at 70° (knees and elbows hyper-extended)
  other_way.left_shoulder = -45 * kDeg;
  other_way.right_shoulder = 70 * kDeg;
  other_way.left_elbow = other_way.right_elbow = -70 * kDeg;
  other_way.left_hip = -70 * kDeg;
  other_way.right_hip = 70 * kDeg;
  other_way.left_knee = other_way.right_knee = -70 * kDeg;
  other_way.neck = 70 * kDeg;
  EXPECT_EQ(self_intersections(humanoid({.subdivisions = 2, .pose = other_way}).mesh), 0);
  // The check itself finds crossings: an arm lowered into the torso.
  HumanoidPose into_torso;
  into_torso.left_shoulder = -70 * kDeg;
  EXPECT_GT(self_intersections(humanoid({.subdivisions = 2, .pose = into_torso}).mesh), 0);
}

TEST(Humanoid, MirrorSwapsLabelsAndIsNotAPose) {
  const Humanoid h = humanoid();
  const Humanoid m = mirrored(h);
  expect_closed_oriented_manifold(m.mesh);
  EXPECT_NEAR(signed_volume(m.mesh), signed_volume(h.mesh), 1e-12);
  EXPECT_NEAR(total_area(m.mesh), total_area(h.mesh), 1e-12);
  // Labels are swapped so that the mirror's left hand is again on its own left (+x).
  EXPECT_GT(position(m, Landmark::kLeftHand).x(), 0.6);
  EXPECT_LT(position(m, Landmark::kRightHand).x(), -0.6);
  EXPECT_GT(position(m, Landmark::kLeftFoot).x(), 0);
  EXPECT_EQ(m.landmark(Landmark::kLeftHand), h.landmark(Landmark::kRightHand));
  EXPECT_EQ(m.landmark(Landmark::kHeadTop), h.landmark(Landmark::kHeadTop));
  EXPECT_EQ(m.thumb_tip, h.thumb_tip);
  // Mirroring twice gives the original back.
  const Humanoid back = mirrored(m);
  EXPECT_EQ((back.mesh.vertices - h.mesh.vertices).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE((back.mesh.faces.array() == h.mesh.faces.array()).all());
  EXPECT_EQ(back.landmarks, h.landmarks);

  // Not congruent to any pose: in every pose the thumb sits on the left hand, rigidly (measured
  // 0.133 from its tip); the mirror's thumb is on its right hand, across the body (measured 1.42).
  // The same holds along the surface, which no pose changes: hop counts from the labelled left
  // hand to the thumb tip.
  const double original = (position(h, h.thumb_tip) - position(h, Landmark::kLeftHand)).norm();
  const double mirror = (position(m, m.thumb_tip) - position(m, Landmark::kLeftHand)).norm();
  EXPECT_LT(original, 0.2);
  EXPECT_GT(mirror, 1.0);
  for (const HumanoidPose& pose : {bent_pose(), extreme_pose()}) {
    const Humanoid p = humanoid({.subdivisions = 3, .pose = pose});
    EXPECT_NEAR((position(p, p.thumb_tip) - position(p, Landmark::kLeftHand)).norm(), original, 1e-12);
  }
  const int hops_original = hop_distances(h.mesh, h.landmark(Landmark::kLeftHand))[h.thumb_tip];
  const int hops_mirror = hop_distances(m.mesh, m.landmark(Landmark::kLeftHand))[m.thumb_tip];
  EXPECT_LT(hops_original, 30);  // measured 24 at level 3
  EXPECT_GT(hops_mirror, 150);   // measured 168
  // And geometry near the tip: without the thumb, the mirror's left hand has fewer vertices
  // within 0.17 of its tip.
  auto near_count = [](const Humanoid& x) {
    int count = 0;
    const Eigen::Vector3d tip = position(x, Landmark::kLeftHand);
    for (int v = 0; v < x.mesh.num_vertices(); ++v) count += (position(x, v) - tip).norm() < 0.17;
    return count;
  };
  EXPECT_GT(near_count(h), near_count(m) + 150);  // measured 876 against 625
}

// The SRD is intrinsic, so a body that is intrinsically front/back symmetric has an SRD equal to
// its own reflection for the paper's tuple [right foot, left hand, left foot, right hand], and
// the descriptor cannot tell left from right on it; the first version of the humanoid measured
// 0.0006 (L1, k = 6, default threshold). The deep back, the forward shoulders and hips and the
// neck set back (core/shapes.cpp, kTorsoLevels) make it asymmetric the way a person is. Measured
// (level 3, area 1), L1 to the reflection: zero pose 0.632 (k = 6) / 0.646 (k = 8), bent_pose()
// 0.647 / 0.655; SHREC'07 humans with their labelled tips 0.22-0.72 (model 8: 0.70).
TEST(Humanoid, IntrinsicallyFrontBackAsymmetric) {
  for (const HumanoidPose& pose : {HumanoidPose{}, bent_pose()}) {
    const Humanoid h = testing::normalised(humanoid({.subdivisions = 3, .pose = pose}));
    const std::array<int, 4> tuple = {h.landmark(Landmark::kRightFoot), h.landmark(Landmark::kLeftHand),
                                      h.landmark(Landmark::kLeftFoot), h.landmark(Landmark::kRightHand)};
    for (int bins : {6, 8}) {
      const Eigen::MatrixXd srd = tuple_descriptor(h.mesh, tuple, {bins}).histogram;
      const double to_mirror = descriptor_distance(srd, mirrored_descriptor(srd), SrdMetric::kL1);
      std::cout << "[measured] SRD distance to its reflection, " << bins << " bins: " << to_mirror << "\n";
      EXPECT_GT(to_mirror, 0.55);
    }
  }
}

TEST(Humanoid, DeterministicAcrossThreads) {
  // The subdivision plan is built lazily under a lock; four threads racing for it must agree
  // with each other and with a later call, bit for bit.
  std::array<Humanoid, 4> results;
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&results, t] { results[t] = humanoid({.subdivisions = 2, .pose = bent_pose()}); });
  for (auto& thread : threads) thread.join();
  const Humanoid again = humanoid({.subdivisions = 2, .pose = bent_pose()});
  for (const Humanoid& r : results) {
    EXPECT_EQ((r.mesh.vertices - again.mesh.vertices).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_TRUE((r.mesh.faces.array() == again.mesh.faces.array()).all());
    EXPECT_EQ(r.landmarks, again.landmarks);
  }
}

}  // namespace
}  // namespace srd

// ---- issue 22: the unseen poses and the open-boundary variants -------------------------------

namespace srd {
namespace {

TEST(Humanoid, OutOfPlaneTurnsMoveOnlyTheirLimbAndTheRightWay) {
  const Humanoid zero = humanoid({.subdivisions = 2, .pose = {}});
  HumanoidPose swing;
  swing.left_arm_swing = 0.6;
  const Humanoid swung = humanoid({.subdivisions = 2, .pose = swing});
  // Forward is −y: the left hand comes forward, the right hand stays exactly where it was.
  EXPECT_LT(position(swung, Landmark::kLeftHand).y(), position(zero, Landmark::kLeftHand).y() - 0.2);
  EXPECT_EQ(position(swung, Landmark::kRightHand), position(zero, Landmark::kRightHand));
  EXPECT_EQ(position(swung, Landmark::kLeftFoot), position(zero, Landmark::kLeftFoot));
  HumanoidPose cross;
  cross.left_leg_cross = cross.right_leg_cross = 0.3;
  const Humanoid crossed = humanoid({.subdivisions = 2, .pose = cross});
  // Toward the midline: each foot's x moves toward 0 (and past it: the legs cross).
  EXPECT_LT(position(crossed, Landmark::kLeftFoot).x(), position(zero, Landmark::kLeftFoot).x() - 0.2);
  EXPECT_GT(position(crossed, Landmark::kRightFoot).x(), position(zero, Landmark::kRightFoot).x() + 0.2);
  EXPECT_EQ(position(crossed, Landmark::kHeadTop), position(zero, Landmark::kHeadTop));
  // A turn is rigid on the limb: the hand's shape is unchanged.
  const double d0 = (position(zero, zero.thumb_tip) - position(zero, Landmark::kLeftHand)).norm();
  EXPECT_NEAR((position(swung, swung.thumb_tip) - position(swung, Landmark::kLeftHand)).norm(), d0, 1e-12);
  // Mirror-symmetric turns give a left-right symmetric body (but for the thumb): the feet at ±x.
  EXPECT_NEAR(position(crossed, Landmark::kLeftFoot).x(), -position(crossed, Landmark::kRightFoot).x(), 1e-9);
}

TEST(Humanoid, NamedPosesShareConnectivityAndRefuseOtherNames) {
  const Humanoid zero = humanoid({.subdivisions = 2, .pose = {}});
  for (const char* name : {"sitting", "crouching", "crossed"}) {
    const Humanoid h = humanoid({.subdivisions = 2, .pose = named_pose(name)});
    ASSERT_EQ(h.mesh.num_vertices(), zero.mesh.num_vertices()) << name;
    EXPECT_TRUE((h.mesh.faces.array() == zero.mesh.faces.array()).all()) << name;
    EXPECT_GT((position(h, Landmark::kLeftFoot) - position(zero, Landmark::kLeftFoot)).norm() +
                  (position(h, Landmark::kLeftHand) - position(zero, Landmark::kLeftHand)).norm(),
              0.3)
        << name;
  }
  // Sitting: the feet come forward (−y) and up, the knees bent back under.
  const Humanoid sitting = humanoid({.subdivisions = 2, .pose = named_pose("sitting")});
  EXPECT_LT(position(sitting, Landmark::kLeftFoot).y(), position(zero, Landmark::kLeftFoot).y() - 0.2);
  EXPECT_GT(position(sitting, Landmark::kLeftFoot).z(), position(zero, Landmark::kLeftFoot).z() + 0.2);
  EXPECT_THROW(named_pose("lying"), Error);
  HumanoidPose bad;
  bad.right_leg_cross = std::nan("");
  EXPECT_THROW(humanoid({.subdivisions = 2, .pose = bad}), Error);
}

TEST(Humanoid, CutLandmarksOpensOneBoundaryLoopPerCut) {
  const Humanoid h = humanoid({.subdivisions = 2, .pose = {}});
  const CutHumanoid cut = cut_landmarks(
      h, {Landmark::kLeftHand, Landmark::kRightHand, Landmark::kLeftFoot, Landmark::kRightFoot}, 0.12);
  // Every kept vertex is the humanoid's vertex at the same place; the four tips are gone.
  ASSERT_EQ(static_cast<int>(cut.kept_vertex.size()), cut.mesh.num_vertices());
  for (int v = 0; v < cut.mesh.num_vertices(); ++v)
    ASSERT_EQ(Eigen::Vector3d(cut.mesh.vertices.row(v)), position(h, cut.kept_vertex[v]));
  for (Landmark l : {Landmark::kLeftHand, Landmark::kRightHand, Landmark::kLeftFoot, Landmark::kRightFoot})
    EXPECT_EQ(std::count(cut.kept_vertex.begin(), cut.kept_vertex.end(), h.landmark(l)), 0);
  EXPECT_EQ(std::count(cut.kept_vertex.begin(), cut.kept_vertex.end(), h.landmark(Landmark::kHeadTop)), 1);
  // Each cut removes a hand or a foot: between 50 and 200 vertices of the 3,618 at level 2.
  EXPECT_LT(cut.mesh.num_vertices(), h.mesh.num_vertices() - 4 * 50);
  EXPECT_GT(cut.mesh.num_vertices(), h.mesh.num_vertices() - 4 * 200);
  // Four boundary loops, one component, genus 0, every face oriented as before.
  const PreparedMesh prepared = prepare_mesh(cut.mesh);
  EXPECT_EQ(prepared.report.boundary_loops, 4);
  EXPECT_EQ(prepared.report.components, 1);
  EXPECT_EQ(prepared.report.genus, 0);
  EXPECT_THROW(cut_landmarks(h, {Landmark::kLeftHand}, 0), Error);
  EXPECT_THROW(cut_landmarks(h, {static_cast<Landmark>(7)}, 0.1), Error);
}

}  // namespace
}  // namespace srd
