#include "client/eval/exact_geodesic.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/geodesic.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd::eval {
namespace {

// The unit-area sphere (radius 1/sqrt(4π)), 2,562 vertices, three sources; the great-circle
// distance between vertices (which lie on the sphere) is the smooth truth.
struct Sphere {
  Mesh mesh = testing::unit_area(icosphere(4));
  std::vector<int> sources = {0, 700, 1900};
  Eigen::MatrixXd great_circle;
  Sphere() {
    const double r = std::sqrt(1.0 / (4 * std::numbers::pi));  // of the sphere of area 1
    great_circle.resize(mesh.num_vertices(), 3);
    for (int v = 0; v < mesh.num_vertices(); ++v)
      for (int c = 0; c < 3; ++c) {
        const Eigen::Vector3d p = mesh.vertices.row(v).normalized(), q = mesh.vertices.row(sources[c]).normalized();
        great_circle(v, c) = r * std::acos(std::clamp(p.dot(q), -1.0, 1.0));
      }
  }
};

TEST(EvaluationGeodesics, ExactAndSteinerAgainstTheGreatCircleOnASphere) {
  const Sphere s;
  const Eigen::MatrixXd exact = exact_geodesic_distances(s.mesh, s.sources);
  const Eigen::MatrixXd steiner = SteinerGeodesicDistance(s.mesh, 3).distances(s.sources);
  const Eigen::MatrixXd heat = heat_geodesic_distances(s.mesh, s.sources);
  const double floor = 0.05;  // area-1 units: about 4 mean edge lengths
  const RelativeErrors e_exact = relative_errors(exact, s.great_circle, floor);
  const RelativeErrors e_steiner = relative_errors(steiner, s.great_circle, floor);
  const RelativeErrors e_heat = relative_errors(heat, s.great_circle, floor);
  const RelativeErrors e_steiner_exact = relative_errors(steiner, exact, floor);
  std::printf("[ measured ] vs great circle (d > %.2f): exact mean %.5f max %.5f; Steiner m=3 mean %.5f max %.5f; "
              "heat mean %.5f max %.5f; Steiner vs exact mean %.5f max %.5f\n",
              floor, e_exact.mean, e_exact.max, e_steiner.mean, e_steiner.max, e_heat.mean, e_heat.max,
              e_steiner_exact.mean, e_steiner_exact.max);
  // The polyhedral geodesic is shorter than the great circle by the chordal error of the
  // inscribed mesh, measured 0.003 % mean, 0.04 % max here.
  EXPECT_LT(e_exact.max, 0.002);
  EXPECT_LT(e_steiner_exact.max, 0.02);   // measured 0.59 % mean, 1.43 % max (heat: 0.94 %, 6.1 %)
  EXPECT_LT(e_steiner.mean, e_heat.mean); // the evaluation's distances beat the method's
  // Steiner paths are paths on the surface: never shorter than the exact geodesic.
  EXPECT_GE((steiner - exact).minCoeff(), -1e-9);
  EXPECT_EQ(exact(s.sources[1], 1), 0.0);
}

TEST(EvaluationGeodesics, SteinerConvergesWithMorePointsPerEdge) {
  const Sphere s;
  const Eigen::MatrixXd exact = exact_geodesic_distances(s.mesh, s.sources);
  double previous = 1;
  for (int m : {0, 1, 3, 6}) {
    const double mean = relative_errors(SteinerGeodesicDistance(s.mesh, m).distances(s.sources), exact, 0.05).mean;
    EXPECT_LT(mean, previous) << "m = " << m;
    previous = mean;
  }
}

TEST(EvaluationGeodesics, SteinerAgainstExactOnShrecHuman) {
  SRD_REQUIRE_SHREC();
  const Mesh mesh = prepare_mesh(read_mesh(testing::shrec_mesh(8))).mesh;
  const std::vector<int> sources = {0, mesh.num_vertices() / 2};
  const Eigen::MatrixXd exact = exact_geodesic_distances(mesh, sources);
  const RelativeErrors e = relative_errors(SteinerGeodesicDistance(mesh, 3).distances(sources), exact, 0.05);
  std::printf("[ measured ] SHREC'07 human 8, Steiner m=3 vs exact: mean %.5f max %.5f\n", e.mean, e.max);
  EXPECT_LT(e.mean, 0.01);  // measured 0.57 % mean, 1.7 % max
  EXPECT_LT(e.max, 0.03);
}

TEST(EvaluationGeodesics, RejectsBadSources) {
  const Mesh mesh = icosphere(1);
  EXPECT_THROW(exact_geodesic_distances(mesh, {mesh.num_vertices()}), Error);
  EXPECT_THROW(SteinerGeodesicDistance(mesh, 2).distances({-1}), Error);
  EXPECT_THROW(SteinerGeodesicDistance(mesh, -1), Error);
}

TEST(EvaluationGeodesics, RelativeErrorsOverEntriesFartherThanTheFloor) {
  Eigen::MatrixXd reference(3, 2), d(3, 2);
  reference << 0.01, 1.0, 2.0, 4.0, 0.5, 0.02;
  d << 5.0, 1.1, 2.0, 3.0, 0.6, 7.0;  // the entries at reference ≤ 0.05 are far off but ignored
  const RelativeErrors e = relative_errors(d, reference, 0.05);
  EXPECT_NEAR(e.mean, (0.1 + 0.0 + 0.25 + 0.2) / 4, 1e-15);
  EXPECT_NEAR(e.max, 0.25, 1e-15);
  const RelativeErrors none = relative_errors(d, reference, 10.0);
  EXPECT_EQ(none.mean, 0.0);
  EXPECT_EQ(none.max, 0.0);
  EXPECT_THROW(relative_errors(d.leftCols(1), reference, 0.05), Error);
}

}  // namespace
}  // namespace srd::eval
