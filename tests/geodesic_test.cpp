#include "core/geodesic.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

using testing::Operators;
using testing::unit_area;

// Great-circle distance on a sphere centred at 0.
double great_circle(const Mesh& sphere, int a, int b) {
  const Eigen::Vector3d p = sphere.vertices.row(a), q = sphere.vertices.row(b);
  const double R = p.norm();
  return R * std::acos(std::clamp(p.dot(q) / (p.norm() * q.norm()), -1.0, 1.0));
}

struct ErrorStats {
  double max_relative = 0, mean_relative = 0, max_absolute = 0;
  int count = 0;
};

// Relative errors of column `c` of D against `exact(v)` over vertices with exact(v) ≥ min_distance
// and `keep(v)`; absolute errors over all of them.
template <typename Exact, typename Keep>
ErrorStats error_stats(const Eigen::MatrixXd& D, Eigen::Index c, int num_vertices,
                       double min_distance, Exact exact, Keep keep) {
  ErrorStats s;
  double sum = 0;
  for (int v = 0; v < num_vertices; ++v) {
    const double e = exact(v);
    if (e < min_distance || !keep(v)) continue;
    const double error = std::abs(D(v, c) - e);
    s.max_absolute = std::max(s.max_absolute, error);
    s.max_relative = std::max(s.max_relative, error / e);
    sum += error / e;
    ++s.count;
  }
  s.mean_relative = s.count > 0 ? sum / s.count : 0.0;
  return s;
}

// docs/design.md §4: the heat method is not exact; these are its measured errors with t = h².
// Unit-area icosphere(4): 2,562 vertices, h = 0.0213, radius R = 0.2823. The first rings are
// excluded from the relative error: there t's smoothing rounds the distance cone. Worst over
// all 2,562 sources, max relative error beyond d = 2h 6.9 %, 3h 4.4 %, 4h 3.5 %, 5h 3.0 %, 6h
// 2.73 %, 10h 2.2 % (the same at subdivision 5: it is set in units of h); worst mean beyond 6h
// 1.04 %. Over every vertex the max absolute error is 1.14 % of the half circumference πR.
// Sources 861 and 221 are the worst beyond 6h and 5h, 0 (a valence-5 vertex) beyond 3h.
TEST(HeatMethodDistance, WithinThreePercentOfGreatCircleOnSphere) {
  const Mesh sphere = unit_area(icosphere(4));
  const Operators ops(sphere);
  const HeatMethodDistance solver(sphere, ops.L, ops.M);
  const double h = mean_edge_length(sphere);
  EXPECT_DOUBLE_EQ(solver.time(), h * h);
  const std::vector<int> sources = {0, 221, 861};
  const Eigen::MatrixXd D = solver.distances(sources);
  ASSERT_EQ(D.rows(), sphere.num_vertices());
  ASSERT_EQ(D.cols(), 3);
  const double half_circumference = std::numbers::pi * sphere.vertices.row(0).norm();
  for (int c = 0; c < 3; ++c) {
    SCOPED_TRACE("source " + std::to_string(sources[c]));
    EXPECT_EQ(D(sources[c], c), 0.0);
    const auto exact = [&](int v) { return great_circle(sphere, sources[c], v); };
    const auto all = [](int) { return true; };
    const ErrorStats far = error_stats(D, c, sphere.num_vertices(), 6 * h, exact, all);
    EXPECT_LT(far.max_relative, 0.03);
    EXPECT_LT(far.mean_relative, 0.012);
    const ErrorStats whole = error_stats(D, c, sphere.num_vertices(), 0.0, exact, all);
    EXPECT_LT(whole.max_absolute, 0.015 * half_circumference);
  }
}

// plane_patch(64): 4,225 vertices on [0, 1]², h = 1/64 (axis edges; diagonals √2 h), source at
// the centre. Its triangulation (every diagonal along (1, 1), so the cotangent Laplacian is the
// 5-point stencil) is anisotropic at the scale of t, which bends the level sets: the error is
// largest along the grid axes. Measured beyond 10 h (0.156): interior (≥ 0.1 from the boundary)
// max 3.74 %, mean 1.38 %; boundary band (< 0.1) max 3.35 %, mean 1.50 %; whole max 3.74 %.
// Beyond 3 h the max is 8.3 % (axes, next to the source). The Neumann boundary bias is small
// against the anisotropy here.
TEST(HeatMethodDistance, NearEuclideanOnPlanePatch) {
  constexpr int n = 64;
  const Mesh plane = plane_patch(n);
  const Operators ops(plane);
  const HeatMethodDistance solver(plane, ops.L, ops.M);
  const int centre = (n / 2) * (n + 1) + n / 2;
  const Eigen::MatrixXd D = solver.distances({centre});
  const Eigen::Vector3d p = plane.vertices.row(centre);
  const auto exact = [&](int v) { return (plane.vertices.row(v).transpose() - p).norm(); };
  const auto boundary_distance = [&](int v) {
    const Eigen::Vector3d q = plane.vertices.row(v);
    return std::min({q.x(), q.y(), 1.0 - q.x(), 1.0 - q.y()});
  };
  const double h = 1.0 / n;
  const ErrorStats interior = error_stats(D, 0, plane.num_vertices(), 10 * h, exact,
                                          [&](int v) { return boundary_distance(v) >= 0.1; });
  const ErrorStats band = error_stats(D, 0, plane.num_vertices(), 10 * h, exact,
                                      [&](int v) { return boundary_distance(v) < 0.1; });
  const ErrorStats whole =
      error_stats(D, 0, plane.num_vertices(), 10 * h, exact, [](int) { return true; });
  EXPECT_LT(interior.max_relative, 0.045);
  EXPECT_LT(interior.mean_relative, 0.017);
  EXPECT_LT(band.max_relative, 0.045);
  EXPECT_LT(band.mean_relative, 0.018);
  EXPECT_LT(whole.max_relative, 0.045);
  const ErrorStats near =
      error_stats(D, 0, plane.num_vertices(), 3 * h, exact, [](int) { return true; });
  EXPECT_LT(near.max_relative, 0.10);
}

// The sign of step 4 (L φ = −b with the PSD L): distances must grow away from the source.
TEST(HeatMethodDistance, GrowsAwayFromSource) {
  constexpr int n = 32;
  const Mesh plane = plane_patch(n);
  const Operators plane_ops(plane);
  const int centre = (n / 2) * (n + 1) + n / 2;
  const Eigen::MatrixXd D = HeatMethodDistance(plane, plane_ops.L, plane_ops.M).distances({centre});
  for (int i = n / 2; i < n; ++i) EXPECT_LT(D(centre + i - n / 2, 0), D(centre + i + 1 - n / 2, 0));
  for (int j = n / 2; j < n; ++j)
    EXPECT_LT(D(centre + (j - n / 2) * (n + 1), 0), D(centre + (j + 1 - n / 2) * (n + 1), 0));

  // On the sphere the farthest vertex is the antipode of the source.
  const Mesh sphere = unit_area(icosphere(3));
  const Operators sphere_ops(sphere);
  const Eigen::VectorXd d =
      HeatMethodDistance(sphere, sphere_ops.L, sphere_ops.M).distances({0}).col(0);
  Eigen::Index farthest = 0, antipode = 0;
  d.maxCoeff(&farthest);
  (sphere.vertices * sphere.vertices.row(0).transpose()).minCoeff(&antipode);
  EXPECT_EQ(farthest, antipode);
}

// One multi-column solve per step gives the same columns as one solve per source (measured
// difference 1e-15; the supernodal multi-column solve only reorders floating-point sums).
TEST(HeatMethodDistance, MultiSourceColumnsEqualSingleSourceSolves) {
  const Mesh mesh = testing::normalised(humanoid().mesh);
  const Operators ops(mesh);
  const HeatMethodDistance solver(mesh, ops.L, ops.M);
  const std::vector<int> sources = {5, 17, 3000, 9000, 5};
  const Eigen::MatrixXd D = solver.distances(sources);
  ASSERT_EQ(D.cols(), 5);
  for (size_t c = 0; c < sources.size(); ++c) {
    const Eigen::MatrixXd single = solver.distances({sources[c]});
    EXPECT_LT((D.col(static_cast<Eigen::Index>(c)) - single.col(0)).cwiseAbs().maxCoeff(),
              1e-12 * single.maxCoeff())
        << "source " << sources[c];
  }
  EXPECT_EQ(solver.distances({}).cols(), 0);
}

// A grounded Laplacian shared with the harmonic fields (docs/design.md §2), grounded anywhere, gives the
// same distances as the solver's own (grounded at 0): the ground only moves φ by a constant,
// which step 5 removes. The one-shot function is the same computation.
TEST(HeatMethodDistance, SharedGroundedLaplacianGivesSameDistances) {
  const Mesh mesh = testing::normalised(humanoid().mesh);
  const Operators ops(mesh);
  const std::vector<int> sources = {11, 4000, 12345};
  const Eigen::MatrixXd own = HeatMethodDistance(mesh, ops.L, ops.M).distances(sources);
  const auto shared = std::make_shared<const GroundedLaplacian>(ops.L, 777);
  const HeatMethodDistance with_shared(mesh, ops.L, ops.M, shared);
  EXPECT_EQ(&with_shared.poisson(), shared.get());
  const Eigen::MatrixXd other = with_shared.distances(sources);
  EXPECT_LT((own - other).cwiseAbs().maxCoeff(), 1e-10 * own.maxCoeff());
  const Eigen::MatrixXd one_shot = heat_geodesic_distances(mesh, sources);
  EXPECT_LT((own - one_shot).cwiseAbs().maxCoeff(), 1e-12 * own.maxCoeff());
}

// Steps 2-4 run fused per column (HeatMethodDistance::integrated_divergence); the result is
// bitwise that of the plain form below — sparse products with G and Gᵀ·diag(A) on the whole
// 3F × S field — which is what the project computed before (docs/speed.md, "Whole features").
TEST(HeatMethodDistance, FusedDivergenceIsBitwiseTheSparseProducts) {
  const Mesh mesh = testing::normalised(humanoid({2, {}}).mesh);
  const Operators ops(mesh);
  const HeatMethodDistance solver(mesh, ops.L, ops.M);
  const std::vector<int> sources = {0, 5, 17, 2000, mesh.num_vertices() - 1};
  const Eigen::MatrixXd D = solver.distances(sources);

  SparseMatrix heat = ops.M + solver.time() * ops.L;
  heat.makeCompressed();
  Eigen::MatrixXd delta = Eigen::MatrixXd::Zero(mesh.num_vertices(), 5);
  for (int c = 0; c < 5; ++c) delta(sources[c], c) = 1.0;
  const Eigen::MatrixXd u = Cholesky(heat).solve(delta);
  Eigen::MatrixXd X = solver.gradient() * u;
  for (Eigen::Index c = 0; c < X.cols(); ++c)
    for (Eigen::Index f = 0; f < X.rows(); f += 3) {
      auto g = X.col(c).segment<3>(f);
      const double norm = g.norm();
      if (norm > 0.0) g /= -norm;
      else g.setZero();
    }
  const Eigen::VectorXd areas = face_areas(mesh);
  Eigen::VectorXd weights(3 * mesh.num_faces());
  for (int f = 0; f < mesh.num_faces(); ++f) weights.segment<3>(3 * f).setConstant(areas[f]);
  const SparseMatrix divergence = SparseMatrix(solver.gradient().transpose()) * weights.asDiagonal();
  Eigen::MatrixXd phi = solver.poisson().solve(divergence * X);
  for (int c = 0; c < 5; ++c) {
    auto col = phi.col(c);
    col.array() -= col[sources[c]];
    col = col.cwiseMax(0.0);
  }
  ASSERT_EQ(D.rows(), phi.rows());
  ASSERT_EQ(D.cols(), phi.cols());
  EXPECT_EQ((D.array() != phi.array()).count(), 0);
}

// d(a, b) and d(b, a) come from different heat solves and are not equal. Measured over the 190
// pairs of 20 vertices on the humanoid (14,466 vertices when measured, h = 0.0093):
// max |d_ab − d_ba| = 0.99 h; relative to max(d_ab, d_ba): max 6.6 % (a pair 6.8 h apart, the
// near-source error again), 1.25 % over pairs farther than 10 h apart, mean 0.40 %.
TEST(HeatMethodDistance, NearlySymmetric) {
  const Mesh mesh = testing::normalised(humanoid().mesh);
  const Operators ops(mesh);
  const double h = mean_edge_length(mesh);
  std::vector<int> sources;
  for (int i = 0; i < 20; ++i) sources.push_back((i * 7919) % mesh.num_vertices());
  const Eigen::MatrixXd D = HeatMethodDistance(mesh, ops.L, ops.M).distances(sources);
  double worst_absolute = 0, worst_far = 0, sum = 0;
  for (int a = 0; a < 20; ++a)
    for (int b = a + 1; b < 20; ++b) {
      const double ab = D(sources[b], a), ba = D(sources[a], b);
      const double relative = std::abs(ab - ba) / std::max(ab, ba);
      worst_absolute = std::max(worst_absolute, std::abs(ab - ba));
      if (std::min(ab, ba) > 10 * h) worst_far = std::max(worst_far, relative);
      sum += relative;
    }
  EXPECT_LT(worst_absolute, 1.5 * h);
  EXPECT_LT(worst_far, 0.03);
  EXPECT_LT(sum / 190, 0.01);
}

TEST(HeatMethodDistance, RejectsBadInput) {
  const Mesh mesh = icosphere(2);
  const Operators ops(mesh);
  const HeatMethodDistance solver(mesh, ops.L, ops.M);
  for (const int bad : {-1, mesh.num_vertices()}) {
    try {
      solver.distances({0, bad});
      ADD_FAILURE() << "expected srd::Error for source " << bad;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
    }
  }
  EXPECT_THROW(HeatMethodDistance(mesh, ops.L, ops.M, nullptr, 0.0), Error);
  const Operators other(icosphere(1));
  EXPECT_THROW(HeatMethodDistance(mesh, other.L, ops.M), Error);
  EXPECT_THROW(
      HeatMethodDistance(mesh, ops.L, ops.M, std::make_shared<const GroundedLaplacian>(other.L)),
      Error);
}

// On plane_patch's grid (axis edges h, diagonals along (1, 1)) shortest edge paths are known in
// closed form for a displacement of (a, b) grid steps: along the diagonal's quadrants
// (ab ≥ 0) √2·min + (max − min) steps, across them |a| + |b| (a linear-programming dual certifies
// both). In particular exact along the axes and along the diagonal.
TEST(DijkstraDistances, ExactClosedFormOnPlaneGrid) {
  constexpr int n = 16;
  const Mesh plane = plane_patch(n, 2.0);
  const double h = 2.0 / n;
  const std::vector<std::pair<int, int>> sources = {{8, 8}, {0, 0}, {3, 12}};
  std::vector<int> ids;
  for (const auto& [i, j] : sources) ids.push_back(j * (n + 1) + i);
  const Eigen::MatrixXd D = dijkstra_distances(plane, ids);
  for (size_t c = 0; c < sources.size(); ++c)
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        const int a = i - sources[c].first, b = j - sources[c].second;
        const double lo = std::min(std::abs(a), std::abs(b)),
                     hi = std::max(std::abs(a), std::abs(b));
        const double steps =
            a * b >= 0 ? std::sqrt(2.0) * lo + (hi - lo) : std::abs(a) + std::abs(b);
        EXPECT_NEAR(D(j * (n + 1) + i, static_cast<Eigen::Index>(c)), steps * h, 1e-12)
            << "source " << c << ", vertex (" << i << ", " << j << ")";
      }
}

// Edges of a sphere mesh are chords: an edge subtending the angle α has length 2R sin(α/2),
// shorter than its arc Rα. Projecting a graph path to the sphere gives a curve of arcs from a to
// b, at least the great-circle distance θR long, so the graph distance is at least
// θR · sin(α_max/2) / (α_max/2): it can be (a hair) below the great circle, never below that.
// Measured on icosphere(4), sources 0, 100, 1000: the bound factor is 1 − 2.84e-4 and the
// smallest D/θR is 0.99973 (below 1 indeed, just above the bound: paths along a great circle of
// edges); the largest is 1.21-1.23 (the first rings, where zig-zags dominate); mean D/θR beyond
// 10 h 1.064-1.079.
TEST(DijkstraDistances, NeverBelowChordBoundOnSphere) {
  const Mesh sphere = icosphere(4);
  double alpha_max = 0;
  for (int f = 0; f < sphere.num_faces(); ++f)
    for (int k = 0; k < 3; ++k)
      alpha_max = std::max(alpha_max,
                           great_circle(sphere, sphere.faces(f, k), sphere.faces(f, (k + 1) % 3)));
  const double bound = std::sin(alpha_max / 2) / (alpha_max / 2);
  const std::vector<int> sources = {0, 100, 1000};
  const Eigen::MatrixXd D = dijkstra_distances(sphere, sources);
  const double h = mean_edge_length(sphere);
  for (size_t c = 0; c < sources.size(); ++c) {
    EXPECT_EQ(D(sources[c], static_cast<Eigen::Index>(c)), 0.0);
    double ratio_sum = 0;
    int count = 0;
    for (int v = 0; v < sphere.num_vertices(); ++v) {
      const double theta_R = great_circle(sphere, sources[c], v);
      EXPECT_GE(D(v, static_cast<Eigen::Index>(c)), bound * theta_R - 1e-12) << "vertex " << v;
      if (theta_R > 10 * h) {
        ratio_sum += D(v, static_cast<Eigen::Index>(c)) / theta_R;
        ++count;
      }
    }
    EXPECT_LT(ratio_sum / count, 1.10) << "source " << sources[c];
  }
}

TEST(DijkstraDistances, InfiniteAcrossComponents) {
  Mesh two;
  two.vertices.resize(6, 3);
  two.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 5, 0, 0, 6, 0, 0, 5, 1, 0;
  two.faces.resize(2, 3);
  two.faces << 0, 1, 2, 3, 4, 5;
  const Eigen::MatrixXd D = dijkstra_distances(two, {0});
  EXPECT_DOUBLE_EQ(D(2, 0), 1.0);
  EXPECT_EQ(D(4, 0), std::numeric_limits<double>::infinity());
  EXPECT_THROW(dijkstra_distances(two, {6}), Error);
}

}  // namespace
}  // namespace srd
