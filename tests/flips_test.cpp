// The flip detector (core/orientation_consistency.hpp) and the flip repair (core/flip_repair.hpp)
// on the generated humanoid, whose poses share vertex ids: the identity is the true map between
// two poses, and its composition with the body's left-right reflection σ is the flip.

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/flip_repair.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/orientation_consistency.hpp"
#include "core/protrusion_frame.hpp"
#include "core/shapes.hpp"
#include "core/srd.hpp"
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


// ---- The limbs' frame (MatchOptions::limb_frame_side, docs/design.md §4.7): on by default, with
// kLimbFrameSide, for pairs of 5-extreme shapes; srd_alone() turns it off.

MatchOptions limbs(Chirality chirality = Chirality::kSame) {
  MatchOptions o;
  o.chirality = chirality;
  return o;
}

MatchOptions srd_alone() {
  MatchOptions o;
  o.limb_frame_side = 0;
  return o;
}

// Per source extreme, the target extreme nearest (in space) the same landmark of the humanoid,
// the landmarks named by the extreme nearest them: the true assignment between two humanoids.
std::vector<int> landmark_assignment(const Humanoid& hs, const ShapeFeatures& s, const Humanoid& ht,
                                     const ShapeFeatures& t, bool swap_sides) {
  auto nearest_landmark = [](const Humanoid& h, int vertex) {
    int best = 0;
    double d = std::numeric_limits<double>::infinity();
    for (int l = 0; l < kNumLandmarks; ++l) {
      const double e = (h.mesh.vertices.row(vertex) - h.mesh.vertices.row(h.landmarks[l])).norm();
      if (e < d) d = e, best = l;
    }
    return best;
  };
  constexpr int kSwapped[kNumLandmarks] = {0, 2, 1, 4, 3};  // head; left ↔ right hand and foot
  std::vector<int> out(s.num_extreme(), -1);
  for (int i = 0; i < s.num_extreme(); ++i) {
    int l = nearest_landmark(hs, s.extreme_vertex(i));
    if (swap_sides) l = kSwapped[l];
    for (int j = 0; j < t.num_extreme(); ++j)
      if (nearest_landmark(ht, t.extreme_vertex(j)) == l) out[i] = j;
  }
  return out;
}

TEST(LimbFrame, KeepsTheTrueAssignmentAndReversesTheLeftRightSwap) {
  // Standing → bent and → sitting: the frame with u on the toes' side (0.7) agrees with the
  // true assignment and disagrees with its left-right swap, by a wide margin.
  const Humanoid standing = humanoid({.subdivisions = 2, .pose = {}});
  const ShapeFeatures fs = features_of(standing);
  for (const HumanoidPose& pose : {testing::bent_pose(), named_pose("sitting")}) {
    const Humanoid other = humanoid({.subdivisions = 2, .pose = pose});
    const ShapeFeatures ft = features_of(other);
    ASSERT_EQ(fs.num_extreme(), 5);
    ASSERT_EQ(ft.num_extreme(), 5);
    const std::vector<int> truth = landmark_assignment(standing, fs, other, ft, false);
    const std::vector<int> swap = landmark_assignment(standing, fs, other, ft, true);
    ASSERT_EQ(std::count(truth.begin(), truth.end(), -1), 0);
    ASSERT_EQ(std::count(swap.begin(), swap.end(), -1), 0);
    const double base = MatchOptions{}.chirality_frame_base, side = kLimbFrameSide;
    EXPECT_GT(protrusion_frame_agreement(fs, ft, truth, base, side), 0.5);
    EXPECT_LT(protrusion_frame_agreement(fs, ft, swap, base, side), -0.5);
    // The match with the rule keeps the true assignment, without a replacement.
    const MatchResult r = Matcher(limbs()).match(fs, ft);
    EXPECT_EQ(r.extreme_assignment, truth);
    EXPECT_GT(r.limb_frame, 0.5);
    EXPECT_FALSE(r.limb_frame_replaced);
  }
}

// The features with every tuple SRD replaced by the mean of itself and its mirror image: C(π)
// then cannot tell an assignment from its composition with the body's left-right reflection — what
// the sitting human's near front-back symmetry does to the SRD (docs/flips.md).
ShapeFeatures chirality_blind(ShapeFeatures f) {
  std::vector<float> h = f.tuple_srds.histograms();
  const int k = f.tuple_srds.bins();
  for (size_t block = 0; block + k * k <= h.size(); block += k * k)
    for (int i = 0; i < k * k / 2; ++i) {
      const float mean = 0.5f * (h[block + i] + h[block + k * k - 1 - i]);
      h[block + i] = h[block + k * k - 1 - i] = mean;
    }
  f.tuple_srds = TupleDescriptors(f.tuple_srds.num_points(), k, std::move(h));
  return f;
}

TEST(LimbFrame, RefusesAnAssignmentThatSwapsTheLimbsWhereTheSrdCannotTell) {
  // The target's sparse positions reflected (x → −x) while its surface, and so every intrinsic
  // feature, stays: to the frame its left limbs are where its right ones were, and the
  // intrinsically true assignment swaps them. With chirality-blind SRDs the SRD cannot tell that
  // assignment from its left-right composition, and the rule takes the one the frame keeps.
  // Level 2 → level 3 of the standing body: there the blind SRD's swap is within the margin of the
  // truth (0.0040 against 0.0027); standing → bent it is not (0.0061 against 0.0036, 0.26 apart).
  const Humanoid standing = humanoid({.subdivisions = 2, .pose = {}});
  const Humanoid finer = humanoid({.subdivisions = 3, .pose = {}});  // the same body, remeshed
  const ShapeFeatures fs = chirality_blind(features_of(standing));
  ShapeFeatures ft = chirality_blind(features_of(finer));
  const std::vector<int> truth = landmark_assignment(standing, fs, finer, ft, false);
  const std::vector<int> swap = landmark_assignment(standing, fs, finer, ft, true);
  ft.sparse_positions.col(0) *= -1;
  const MatchResult without = Matcher(srd_alone()).match(fs, ft), with = Matcher(limbs()).match(fs, ft);
  EXPECT_EQ(without.extreme_assignment, truth);
  EXPECT_TRUE(std::isnan(without.limb_frame));  // off: not read
  EXPECT_TRUE(with.limb_frame_replaced);
  EXPECT_EQ(with.extreme_assignment, swap);
  EXPECT_GT(with.limb_frame, 0.5);
  ASSERT_FALSE(with.warnings.empty());
  EXPECT_NE(with.warnings.back().find("limbs' frame"), std::string::npos);
  // With the SRD's own chirality the truth wins by more than the margin: nothing is replaced.
  ShapeFeatures reflected = features_of(finer);
  reflected.sparse_positions.col(0) *= -1;
  const MatchResult clear = Matcher(limbs()).match(features_of(standing), reflected);
  EXPECT_FALSE(clear.limb_frame_replaced);
  EXPECT_LT(clear.limb_frame, -0.5);
}

TEST(LimbFrame, ExactMirrorsStayMirroredAndKAnyIsUntouched) {
  // Chirality any never reads the limbs' frame; chirality mirror against the exact mirror keeps
  // the true (orientation-reversing) assignment, whose frame says "reversed".
  const Humanoid h = humanoid({.subdivisions = 2, .pose = testing::bent_pose(), .left_arm_scale = 1.3});
  const Humanoid m = mirrored(h);
  const ShapeFeatures fh = features_of(h), fm = features_of(m);
  const MatchResult a = Matcher(limbs(Chirality::kAny)).match(fh, fm);
  EXPECT_TRUE(a.chosen_candidate().mirrored);
  EXPECT_TRUE(std::isnan(a.limb_frame));
  const MatchResult r = Matcher(limbs(Chirality::kMirror)).match(fh, fm);
  EXPECT_FALSE(r.limb_frame_replaced);
  EXPECT_LT(r.limb_frame, -0.5);
  // mirrored() keeps the vertex ids: the true map is the identity of vertices.
  for (const auto& [vs, vt] : r.extreme) EXPECT_EQ(vs, vt);
}

TEST(LimbFrame, RejectsABadSideFractionOrExtremeCount) {
  for (double bad : {-0.1, 1.0, std::numeric_limits<double>::quiet_NaN()}) {
    MatchOptions o;
    o.limb_frame_side = bad;
    EXPECT_THROW(o.validate(), Error) << bad;
  }
  MatchOptions o;
  o.limb_frame_extremes = -1;
  EXPECT_THROW(o.validate(), Error);
}

TEST(LimbFrame, ReadsOnlyPairsWithTheBodysExtremeCount) {
  // The same swapped-limbs pair as above: with the gate at another count than the shapes' 5 the
  // frame is not read and the SRD's assignment stands, bit for bit; at 0 (every pair) it is read.
  const ShapeFeatures fs = chirality_blind(features_of(humanoid({.subdivisions = 2, .pose = {}})));
  ShapeFeatures ft = chirality_blind(features_of(humanoid({.subdivisions = 3, .pose = {}})));
  ft.sparse_positions.col(0) *= -1;
  ASSERT_EQ(fs.num_extreme(), 5);
  ASSERT_EQ(ft.num_extreme(), 5);
  MatchOptions gated = limbs(), every = limbs();
  gated.limb_frame_extremes = 6;
  every.limb_frame_extremes = 0;
  const MatchResult alone = Matcher(srd_alone()).match(fs, ft), g = Matcher(gated).match(fs, ft),
                    e = Matcher(every).match(fs, ft);
  EXPECT_TRUE(std::isnan(g.limb_frame));
  EXPECT_FALSE(g.limb_frame_replaced);
  EXPECT_EQ(g.extreme_assignment, alone.extreme_assignment);
  EXPECT_EQ(g.cost, alone.cost);
  EXPECT_TRUE(e.limb_frame_replaced);
  EXPECT_NE(e.extreme_assignment, alone.extreme_assignment);
}

// SHREC'07 13 → 15 (the sitting human): the lowest C(π) is the half turn (left ↔ right hands and
// feet); the limbs' frame takes the true assignment. Each source extreme is named by the nearest
// of the five tip labels (0, 1 toes, 11, 12 middle fingers, 33 head), as srd eval frames does.
TEST(LimbFrame, TheSittingHumansHalfTurnIsUndone) {
  SRD_REQUIRE_SHREC();
  auto tips = [](int id, const ShapeFeatures& f, const PreparedMesh& p) {
    const std::vector<int> labels = testing::shrec_labels(id);
    std::vector<int> out;
    for (int e = 0; e < f.num_extreme(); ++e) {
      int best = 0;
      double d = std::numeric_limits<double>::infinity();
      for (int k : {0, 1, 11, 12, 33}) {
        const double x = (p.mesh.vertices.row(p.to_mesh_vertex(labels[k])) - p.mesh.vertices.row(f.extreme_vertex(e))).norm();
        if (x < d) d = x, best = k;
      }
      out.push_back(best);
    }
    return out;
  };
  for (const auto& [s, t] : {std::pair{13, 15}, std::pair{15, 6}}) {
    const PreparedMesh ps = prepare_mesh(read_mesh(testing::shrec_mesh(s))), pt = prepare_mesh(read_mesh(testing::shrec_mesh(t)));
    const ShapeFeatures fs = compute_features(ps), ft = compute_features(pt);
    const std::vector<int> ts = tips(s, fs, ps), tt = tips(t, ft, pt);
    const MatchResult before = Matcher(srd_alone()).match(fs, ft), after = Matcher().match(fs, ft);
    int right_before = 0, right_after = 0;
    for (int i = 0; i < fs.num_extreme(); ++i) {
      right_before += before.extreme_assignment[i] >= 0 && ts[i] == tt[before.extreme_assignment[i]];
      right_after += after.extreme_assignment[i] >= 0 && ts[i] == tt[after.extreme_assignment[i]];
    }
    EXPECT_EQ(right_before, 1) << s << " → " << t << ": only the head, as measured";
    EXPECT_EQ(right_after, 5) << s << " → " << t;
    EXPECT_TRUE(after.limb_frame_replaced);
  }
}

}  // namespace
}  // namespace srd
