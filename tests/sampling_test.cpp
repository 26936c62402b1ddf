#include "core/sampling.hpp"

#include <algorithm>
#include <chrono>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/geodesic.hpp"
#include "core/laplacian.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "core/spectrum.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// docs/design.md §4's inputs of sparse_points, computed as the pipeline computes them: HKS at
// t = 1/λ₁ with the default number of eigenpairs, one heat-method solver per shape.
struct Sampled {
  Mesh mesh;
  Eigen::VectorXd hks;
  std::unique_ptr<HeatMethodDistance> geodesics;
  SparsePoints sparse;
  double sparse_points_ms = 0;
};

std::unique_ptr<Sampled> sample(const Mesh& mesh) {
  auto s = std::make_unique<Sampled>();
  s->mesh = mesh;
  const SparseMatrix L = cotangent_laplacian(mesh), M = mass_matrix(mesh);
  const Spectrum spectrum = laplacian_spectrum(L, M);
  s->hks = heat_kernel_signature(spectrum, 1.0 / spectrum.eigenvalues[1]);
  s->geodesics = std::make_unique<HeatMethodDistance>(mesh, L, M);
  const auto start = Clock::now();
  s->sparse = sparse_points(mesh, s->hks, *s->geodesics);
  s->sparse_points_ms = ms_since(start);
  return s;
}

// Two bent poses within the brief's ranges (±0.3 … 0.8 rad at shoulders, elbows, hips, knees).
HumanoidPose bent_pose(int which) {
  HumanoidPose p;
  if (which == 1) {
    p.left_shoulder = 0.6, p.right_shoulder = -0.4, p.left_elbow = 0.8;
    p.left_hip = 0.5, p.right_knee = 0.7;
  } else {
    p.left_shoulder = -0.3, p.right_shoulder = 0.8, p.right_elbow = 0.6;
    p.left_hip = 0.3, p.right_hip = -0.4, p.left_knee = 0.5;
  }
  return p;
}

// The humanoid cases: 0 the zero pose, 1 and 2 bent, 3 the mirror of the zero pose. Computed
// once per test program (about 1 s each).
struct HumanoidCase {
  Humanoid humanoid;
  std::unique_ptr<Sampled> sampled;
};

const HumanoidCase& humanoid_case(int index) {
  static std::map<int, HumanoidCase> cache;
  auto it = cache.find(index);
  if (it == cache.end()) {
    HumanoidCase c;
    if (index == 3) {
      c.humanoid = testing::normalised(mirrored(humanoid()));
    } else {
      HumanoidOptions options;
      if (index > 0) options.pose = bent_pose(index);
      c.humanoid = testing::normalised(humanoid(options));
    }
    c.sampled = sample(c.humanoid.mesh);
    it = cache.emplace(index, std::move(c)).first;
  }
  return it->second;
}

const Sampled& sphere_case() {
  static const std::unique_ptr<Sampled> s = sample(testing::normalised(icosphere(5)));
  return *s;
}

constexpr const char* kCaseNames[] = {"zero pose", "bent pose 1", "bent pose 2", "mirror"};

// Measured (target 100): humanoid (14,466 vertices) 99-100 points in each of the zero pose, the
// two bent poses and the mirror, r = 0.1068-0.1078; icosphere(5) 103-104 points, r ≈ 0.1061 (its
// count jumps from 104 to 84: a ring of equal-HKS vertices changes hands at once). The ±1 spread
// is between builds: the humanoid's left and right HKS values tie to rounding, so a change of
// solver (simplicial or supernodal CHOLMOD) can reorder them.
TEST(SparsePoints, CountWithinTenPercentOfTarget) {
  for (int c = 0; c < 4; ++c) {
    const SparsePoints& sp = humanoid_case(c).sampled->sparse;
    EXPECT_NEAR(static_cast<double>(sp.vertices.size()), 100.0, 10.0) << kCaseNames[c];
    std::cout << "humanoid " << kCaseNames[c] << ": " << sp.vertices.size() << " sparse points, r = "
              << sp.radius << ", " << sp.extreme.size() << " extreme points\n";
  }
  const SparsePoints& sp = sphere_case().sparse;
  EXPECT_NEAR(static_cast<double>(sp.vertices.size()), 100.0, 10.0);
  std::cout << "icosphere(5): " << sp.vertices.size() << " sparse points, r = " << sp.radius << "\n";
}

// The cover's distance is the edge-graph Dijkstra distance, so the exact Dijkstra of
// core/geodesic.hpp must find every vertex within r up to rounding (the two implementations sum
// the same edge lengths, possibly along different equal-length paths: 1e-12 relative). The
// greedy rule also makes the points pairwise farther than r apart (measured: the closest pair at
// 1.0006 r, 1.001 r, 1.003 r). Measured edge covering radius: 0.887 r (humanoid), 0.998 r (bent
// pose 1), 0.998 r (icosphere(5)); by the heat method, which is shorter than edge paths: 0.78 r,
// 0.957 r, 0.913 r.
void expect_covered(const Sampled& s, const std::string& name) {
  const SparsePoints& sp = s.sparse;
  const Eigen::MatrixXd exact = dijkstra_distances(s.mesh, sp.vertices);
  const double exact_cover = exact.rowwise().minCoeff().maxCoeff();
  EXPECT_LE(exact_cover, sp.radius * (1 + 1e-12)) << name;
  EXPECT_NEAR(covering_radius(s.mesh, sp.vertices), exact_cover, 1e-12 * exact_cover) << name;
  double closest_pair = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < sp.vertices.size(); ++i)
    for (size_t j = 0; j < sp.vertices.size(); ++j)
      if (i != j) closest_pair = std::min(closest_pair, exact(sp.vertices[i], static_cast<Eigen::Index>(j)));
  EXPECT_GT(closest_pair, sp.radius) << name;
  const double heat_cover = s.geodesics->distances(sp.vertices).rowwise().minCoeff().maxCoeff();
  EXPECT_LT(heat_cover, sp.radius) << name;
  std::cout << name << ": edge cover " << exact_cover / sp.radius << " r, heat cover "
            << heat_cover / sp.radius << " r, closest pair " << closest_pair / sp.radius << " r\n";
}

TEST(SparsePoints, EveryVertexWithinRadiusByExactDijkstra) {
  expect_covered(*humanoid_case(0).sampled, "humanoid");
  expect_covered(*humanoid_case(1).sampled, "humanoid bent pose 1");
  expect_covered(sphere_case(), "icosphere(5)");
}

TEST(SparsePoints, SelectedInDescendingHksOrder) {
  for (const Sampled* s : {static_cast<const Sampled*>(humanoid_case(0).sampled.get()), &sphere_case()}) {
    const SparsePoints& sp = s->sparse;
    Eigen::Index argmax;
    s->hks.maxCoeff(&argmax);
    EXPECT_EQ(sp.vertices.front(), static_cast<int>(argmax));  // the first is the global maximum
    for (size_t i = 1; i < sp.vertices.size(); ++i)
      EXPECT_GE(s->hks[sp.vertices[i - 1]], s->hks[sp.vertices[i]]) << "position " << i;
    EXPECT_EQ(std::set<int>(sp.vertices.begin(), sp.vertices.end()).size(), sp.vertices.size());
  }
}

// The n × n matrix is the heat-method distance between sparse points: symmetric, zero diagonal,
// and below the edge-graph distance, which zig-zags along the subdivided quads' edges. Measured
// on the humanoid for pairs at least 2r apart: heat / Dijkstra in [0.75, 1.014] (many pairs near
// 0.83; above 1 only by the heat method's own error of about 1%). The same spread is the
// anisotropy of the edge-distance cover: its balls are up to 25% shorter, in true geodesic
// terms, along directions that cut across the edges.
TEST(SparsePoints, DistancesAreSymmetricHeatGeodesics) {
  const Sampled& s = *humanoid_case(0).sampled;
  const SparsePoints& sp = s.sparse;
  const Eigen::Index n = static_cast<Eigen::Index>(sp.vertices.size());
  ASSERT_EQ(sp.distances.rows(), n);
  ASSERT_EQ(sp.distances.cols(), n);
  EXPECT_EQ((sp.distances - sp.distances.transpose()).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(sp.distances.diagonal().cwiseAbs().maxCoeff(), 0.0);
  const Eigen::MatrixXd edge = dijkstra_distances(s.mesh, sp.vertices);
  double low = 10, high = 0;
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < n; ++i) {
      const double e = 0.5 * (edge(sp.vertices[static_cast<size_t>(i)], j) +
                              edge(sp.vertices[static_cast<size_t>(j)], i));
      if (e < 2 * sp.radius) continue;
      low = std::min(low, sp.distances(i, j) / e);
      high = std::max(high, sp.distances(i, j) / e);
    }
  std::cout << "heat / Dijkstra between sparse points at least 2r apart: [" << low << ", " << high << "]\n";
  EXPECT_GT(low, 0.7);
  EXPECT_LT(high, 1.03);
}

// docs/design.md §4: with HKS at t = 1/λ₁ and 8 neighbours, the humanoid's extreme points are exactly its
// five tips, in every pose and in the mirror. Measured: head and hands exactly at the landmark
// vertex (distance 0), each foot 0.0028 from its landmark (the HKS maximum is the next vertex),
// in all four cases.
TEST(ExtremePoints, AreTheFiveTipsOfTheHumanoid) {
  for (int c = 0; c < 4; ++c) {
    const HumanoidCase& hc = humanoid_case(c);
    const SparsePoints& sp = hc.sampled->sparse;
    ASSERT_EQ(sp.extreme.size(), 5u) << kCaseNames[c];
    const std::vector<int> tips(hc.humanoid.landmarks.begin(), hc.humanoid.landmarks.end());
    const Eigen::MatrixXd from_tip = hc.sampled->geodesics->distances(tips);
    std::set<int> matched;
    for (int t = 0; t < kNumLandmarks; ++t) {
      double nearest = std::numeric_limits<double>::infinity();
      int which = -1;
      for (const int e : sp.extreme) {
        const double d = from_tip(sp.vertices[static_cast<size_t>(e)], t);
        if (d < nearest) nearest = d, which = e;
      }
      EXPECT_LT(nearest, 0.01) << kCaseNames[c] << ", " << landmark_name(static_cast<Landmark>(t));
      matched.insert(which);
      std::cout << kCaseNames[c] << " " << landmark_name(static_cast<Landmark>(t))
                << ": extreme point at " << nearest << "\n";
    }
    EXPECT_EQ(matched.size(), 5u) << kCaseNames[c] << ": two tips share an extreme point";
    for (size_t i = 1; i < sp.extreme.size(); ++i) {
      EXPECT_LT(sp.extreme[i - 1], sp.extreme[i]);  // positions ascend = HKS descends
      EXPECT_GE(hc.sampled->hks[sp.vertices[static_cast<size_t>(sp.extreme[i - 1])]],
                hc.sampled->hks[sp.vertices[static_cast<size_t>(sp.extreme[i])]]);
    }
  }
}

// Five points on a line, distances |i − j|: with one neighbour a point is extreme when it beats
// its nearer neighbour (distance ties to the lower position); with two, both neighbours.
TEST(ExtremePoints, HandBuiltLine) {
  Eigen::MatrixXd d(5, 5);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) d(i, j) = std::abs(i - j);
  Eigen::VectorXd hks(5);
  hks << 3, 1, 2, 5, 4;
  // 1 neighbour: 0 (beats 1), 2 (its nearest tie is 1 < 3 by position: 2 > 1), 3 (beats 2), 4 loses to 3.
  EXPECT_EQ(extreme_points(hks, d, 1, 12), (std::vector<int>{3, 0, 2}));
  // 2 neighbours: 0 beats {1, 2}; 2 loses to 3; 3 beats {2, 4}.
  EXPECT_EQ(extreme_points(hks, d, 2, 12), (std::vector<int>{3, 0}));
  EXPECT_EQ(extreme_points(hks, d, 2, 1), (std::vector<int>{3}));  // keeps the highest HKS
  EXPECT_TRUE(extreme_points(hks, d, 2, 0).empty());
  // More neighbours than points: the global maximum only. Equal HKS is not "exceeds".
  EXPECT_EQ(extreme_points(hks, d, 100, 12), (std::vector<int>{3}));
  hks[0] = 5;
  EXPECT_TRUE(extreme_points(hks, d, 100, 12).empty());
}

TEST(SparsePoints, RejectsBadInput) {
  const Sampled& s = sphere_case();
  auto expect_invalid = [](auto&& call) {
    try {
      call();
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
    }
  };
  expect_invalid([&] { sparse_points(s.mesh, s.hks.head(10), *s.geodesics); });
  Eigen::VectorXd nan_hks = s.hks;
  nan_hks[7] = std::numeric_limits<double>::quiet_NaN();
  expect_invalid([&] { sparse_points(s.mesh, nan_hks, *s.geodesics); });
  SamplingOptions zero_target;
  zero_target.target_sparse_points = 0;
  expect_invalid([&] { sparse_points(s.mesh, s.hks, *s.geodesics, zero_target); });
  const Mesh other = testing::normalised(icosphere(2));
  expect_invalid([&] { sparse_points(other, Eigen::VectorXd::Ones(other.num_vertices()), *s.geodesics); });
  expect_invalid([&] { extreme_points(Eigen::VectorXd::Ones(3), Eigen::MatrixXd::Zero(4, 4), 8, 12); });
  expect_invalid([&] { extreme_points(Eigen::VectorXd::Ones(3), Eigen::MatrixXd::Zero(3, 3), 0, 12); });
}

// Timing of sparse_points (radius search with edge-distance covers + the one multi-column heat
// solve + extreme points) on one core, and of the heat solve alone; printed, not asserted (the
// machine's load varies). SHREC'07 model 8 (the paper's Table 1 human, 11,015 vertices) also
// has exactly five extreme points, as the paper reports for it.
void print_timing(const std::string& name, const Sampled& s) {
  const auto start = Clock::now();
  const Eigen::MatrixXd d = s.geodesics->distances(s.sparse.vertices);
  const double heat_ms = ms_since(start);
  std::cout << "sparse_points on " << name << " (" << s.mesh.num_vertices() << " vertices): "
            << s.sparse_points_ms << " ms, of which the " << d.cols() << "-column heat solve takes about "
            << heat_ms << " ms; " << s.sparse.vertices.size() << " points, r = " << s.sparse.radius
            << ", " << s.sparse.extreme.size() << " extreme points\n";
}

TEST(SparsePoints, TimingOnHumanoidAndShrecModel8) {
  print_timing("the humanoid", *humanoid_case(0).sampled);
  SRD_REQUIRE_SHREC();
  const auto s = sample(testing::normalised(read_mesh(testing::shrec_mesh(8))));
  print_timing("SHREC'07 model 8", *s);
  EXPECT_NEAR(static_cast<double>(s->sparse.vertices.size()), 100.0, 10.0);
  EXPECT_EQ(s->sparse.extreme.size(), 5u);
}

}  // namespace
}  // namespace srd
