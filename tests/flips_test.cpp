// The flip detector (core/orientation_consistency.hpp) and the flip repair (core/flip_repair.hpp)
// on the generated humanoid, whose poses share vertex ids: the identity is the true map between
// two poses, and its composition with the body's left-right reflection σ is the flip.

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/flip_repair.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/orientation_consistency.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

struct Pair {
  ShapeFeatures source, target;
  std::vector<int> reflection;  // σ: per vertex, the vertex at its mirror position (zero pose)
};

ShapeFeatures features_of(const Humanoid& h) {
  const PreparedMesh prepared = prepare_mesh(h.mesh);
  ShapeFeatures f = compute_features(prepared);
  for (int v = 0; v < f.num_vertices; ++v)
    if (f.input_vertex[v] != v) throw std::runtime_error("prepare_mesh reordered the humanoid's vertices");
  return f;
}

// The standing humanoid → the bent one (level 2), and σ from the zero pose, which is left-right
// symmetric but for the thumb bump: the vertex nearest each vertex's reflection x → −x.
const Pair& pair() {
  static const Pair p = [] {
    const Humanoid rest = humanoid({.subdivisions = 2, .pose = {}});
    Pair out{features_of(rest), features_of(humanoid({.subdivisions = 2, .pose = testing::bent_pose()})), {}};
    const Eigen::MatrixXd& x = rest.mesh.vertices;
    out.reflection.resize(x.rows());
    for (Eigen::Index v = 0; v < x.rows(); ++v) {
      const Eigen::RowVector3d r(-x(v, 0), x(v, 1), x(v, 2));
      Eigen::Index best = 0;
      (x.rowwise() - r).rowwise().squaredNorm().minCoeff(&best);
      out.reflection[v] = static_cast<int>(best);
    }
    return out;
  }();
  return p;
}

// Per source extreme, the target extreme geodesically nearest the image of its vertex.
std::vector<int> extreme_images(const ShapeFeatures& s, const ShapeFeatures& t, const std::vector<int>& map) {
  std::vector<int> out(s.num_extreme());
  for (int i = 0; i < s.num_extreme(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (int j = 0; j < t.num_extreme(); ++j) {
      const double d = t.vertex_sparse_distances(map[s.extreme_vertex(i)], t.extreme[j]);
      if (d < best) best = d, out[i] = j;
    }
  }
  return out;
}

std::vector<int> identity(int n) {
  std::vector<int> v(n);
  for (int i = 0; i < n; ++i) v[i] = i;
  return v;
}

TEST(OrientationConsistency, TheTrueMapKeepsOrientationAndItsReflectionReversesIt) {
  const Pair& p = pair();
  ASSERT_GE(p.source.num_extreme(), 5);
  const std::vector<int> id = identity(p.source.num_vertices);
  std::vector<int> flip(id.size());
  for (size_t v = 0; v < id.size(); ++v) flip[v] = p.reflection[v];
  const OrientationConsistency kept =
      dense_orientation_consistency(p.source, p.target, extreme_images(p.source, p.target, id), id);
  const OrientationConsistency reversed =
      dense_orientation_consistency(p.source, p.target, extreme_images(p.source, p.target, flip), flip);
  // The reflection is exact up to the thumb and the pose's bends: far from 1/2 on both sides.
  EXPECT_GT(kept.consistency, 0.9);
  EXPECT_LT(reversed.consistency, 0.1);
  EXPECT_EQ(kept.points, static_cast<int>(p.source.sparse.size()));
  EXPECT_EQ(kept.fields, 2 * 3 * 5 * (p.source.num_extreme() >= 6 ? 3 : 1));  // 2 · 3·C(m, 4) for m = 5 or 6
  // Expecting a mirror match turns the verdicts around.
  EXPECT_NEAR(dense_orientation_consistency(p.source, p.target, extreme_images(p.source, p.target, flip), flip,
                                            /*reversed=*/true).consistency,
              1 - reversed.consistency, 1e-12);
}

TEST(OrientationConsistency, TheMatchReportsItAndAMirrorMatchIsConsistent) {
  const Pair& p = pair();
  MatchOptions options;
  options.dense = true;
  const MatchResult r = Matcher(options).match(p.source, p.target);
  EXPECT_GT(r.orientation_consistency, 0.9);
  EXPECT_TRUE(r.timings_ms.count("orientation_consistency"));
  const MatchResult sparse = Matcher().match(p.source, p.target);  // no dense map: the sparse one
  EXPECT_GT(sparse.orientation_consistency, 0.9);
}

TEST(OrientationConsistency, TheMapOntoAMirrorReversesOrientation) {
  // mirrored() keeps vertex ids, so the identity onto the mirror of a pose is the reflection
  // itself: orientation-reversing, which a mirror match expects.
  const Pair& p = pair();
  const ShapeFeatures mirror = features_of(mirrored(humanoid({.subdivisions = 2, .pose = testing::bent_pose()})));
  const std::vector<int> id = identity(p.source.num_vertices);
  const std::vector<int> a = extreme_images(p.source, mirror, id);
  const OrientationConsistency same = dense_orientation_consistency(p.source, mirror, a, id);
  const OrientationConsistency expected_mirror = dense_orientation_consistency(p.source, mirror, a, id, true);
  EXPECT_LT(same.consistency, 0.1);
  EXPECT_GT(expected_mirror.consistency, 0.9);
  EXPECT_NEAR(same.signed_correlation, expected_mirror.signed_correlation, 1e-12);
}

TEST(OrientationConsistency, NotMeasuredWithoutFourAssignedExtremes) {
  const Pair& p = pair();
  std::vector<int> assignment(p.source.num_extreme(), -1);
  for (int i = 0; i < 3; ++i) assignment[i] = i;
  const std::vector<int> id = identity(p.source.num_vertices);
  EXPECT_TRUE(std::isnan(dense_orientation_consistency(p.source, p.target, assignment, id).consistency));
}

TEST(OrientationConsistency, RefusesMapsOfTheWrongSizeOrRange) {
  const Pair& p = pair();
  const std::vector<int> id = identity(p.source.num_vertices);
  const std::vector<int> a = extreme_images(p.source, p.target, id);
  EXPECT_THROW(dense_orientation_consistency(p.source, p.target, a, std::vector<int>(3, 0)), Error);
  std::vector<int> out_of_range = id;
  out_of_range[p.source.sparse[0]] = p.target.num_vertices;
  EXPECT_THROW(dense_orientation_consistency(p.source, p.target, a, out_of_range), Error);
  EXPECT_THROW(dense_orientation_consistency(p.source, p.target, std::vector<int>(2, 0), id), Error);
  std::vector<int> bad = a;
  bad[0] = p.target.num_extreme();
  EXPECT_THROW(dense_orientation_consistency(p.source, p.target, bad, id), Error);
  EXPECT_THROW(sparse_orientation_consistency(p.source, p.target, a, std::vector<int>(1, 0)), Error);
}

TEST(FlipRepair, ChoosesOnlyAFlaggedMatchsMoreConsistentCandidate) {
  EXPECT_EQ(choose_repair(0.8, {0.9, 0.95}, 0.5), -1);  // not flagged
  EXPECT_EQ(choose_repair(0.2, {0.9, 0.95, 0.1}, 0.5), 1);
  EXPECT_EQ(choose_repair(0.2, {0.4, 0.3}, 0.5), -1);  // none reaches the threshold
  EXPECT_EQ(choose_repair(0.2, {}, 0.5), -1);
  EXPECT_EQ(choose_repair(std::numeric_limits<double>::quiet_NaN(), {0.9}, 0.5), -1);  // not measured
  EXPECT_EQ(choose_repair(0.2, {std::numeric_limits<double>::quiet_NaN(), 0.7}, 0.5), 1);
  FlipRepairOptions bad;
  bad.sign_alternatives = -1;
  EXPECT_THROW(bad.validate(), Error);
}

TEST(FlipRepair, UndoesAFlippedAssignment) {
  // The matcher's own answer is right here; force the flip by giving it the reflected
  // assignment, and let the repair find the way back among the sign search's alternatives.
  const Pair& p = pair();
  MatchOptions options;
  options.dense = true;
  const Matcher matcher(options);
  const MatchResult right = matcher.match(p.source, p.target);
  std::vector<int> flip(p.source.num_vertices);
  for (int v = 0; v < p.source.num_vertices; ++v) flip[v] = p.reflection[v];
  const std::vector<int> flipped_assignment = extreme_images(p.source, p.target, flip);
  ASSERT_NE(flipped_assignment, right.extreme_assignment);
  MatchResult wrong = matcher.match(p.source, p.target, flipped_assignment);
  ASSERT_LT(wrong.orientation_consistency, 0.5);
  const FlipRepair repaired = repair_flips(p.source, p.target, options, wrong);
  EXPECT_TRUE(repaired.flagged);
  ASSERT_GE(repaired.kept, 0);
  EXPECT_GT(repaired.match.orientation_consistency, 0.9);
  EXPECT_EQ(repaired.match.extreme_assignment, right.extreme_assignment);
  // A consistent match is left alone: nothing is tried.
  const FlipRepair untouched = repair_flips(p.source, p.target, options, right);
  EXPECT_FALSE(untouched.flagged);
  EXPECT_EQ(untouched.kept, -1);
  EXPECT_TRUE(untouched.candidates.empty());
  EXPECT_EQ(untouched.match.extreme_assignment, right.extreme_assignment);
}

}  // namespace
}  // namespace srd
