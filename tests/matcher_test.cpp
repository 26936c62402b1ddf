#include "core/matcher.hpp"

#include <map>
#include <set>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

HumanoidPose bent() {
  HumanoidPose p;
  p.left_shoulder = 0.5, p.right_shoulder = -0.3, p.left_elbow = 0.7, p.right_elbow = 0.4;
  p.left_hip = 0.4, p.right_hip = -0.3, p.left_knee = 0.6, p.right_knee = 0.3, p.neck = 0.2;
  return p;
}

struct Shape {
  Humanoid humanoid;
  ShapeFeatures features;
};

Shape shape(const Humanoid& h) {
  const PreparedMesh prepared = prepare_mesh(h.mesh);
  return {h, compute_features(prepared)};
}

const Shape& rest() {
  static const Shape s = shape(humanoid());
  return s;
}

// The landmark nearest (Euclidean, in the prepared mesh) to a vertex: the tips are far apart.
int nearest_landmark(const Shape& s, int vertex) {
  const PreparedMesh prepared = prepare_mesh(s.humanoid.mesh);
  int best = -1;
  double best_d = 1e300;
  for (int l = 0; l < kNumLandmarks; ++l) {
    const double d = (prepared.mesh.vertices.row(vertex) - prepared.mesh.vertices.row(s.humanoid.landmarks[l])).norm();
    if (d < best_d) best_d = d, best = l;
  }
  return best;
}

// For each extreme correspondence: (landmark of the source extreme, landmark of its image).
std::map<int, int> landmark_map(const Shape& a, const Shape& b, const MatchResult& r) {
  std::map<int, int> out;
  for (const auto& [s, t] : r.extreme) out[nearest_landmark(a, s)] = nearest_landmark(b, t);
  return out;
}

TEST(Features, HumanoidHasItsFiveTipsAsExtremePoints) {
  const ShapeFeatures& f = rest().features;
  ASSERT_EQ(f.num_extreme(), 5);
  std::set<int> landmarks;
  for (int i = 0; i < 5; ++i) landmarks.insert(nearest_landmark(rest(), f.extreme_vertex(i)));
  EXPECT_EQ(landmarks.size(), 5u);
  EXPECT_EQ(f.tuple_srds.num_points(), 5);
  EXPECT_EQ(f.tuple_srds.histograms().size(), 5u * 3 * 36);
  EXPECT_NEAR(static_cast<double>(f.sparse.size()), 100.0, 10.0);
  EXPECT_EQ(f.vertex_sparse_distances.rows(), f.num_vertices);
}

TEST(Matcher, RecoversTheIdentityOnTheTipsOfAReposedCopy) {
  const Shape posed = shape(humanoid({3, bent()}));
  for (MatchMethod method : {MatchMethod::kPaper, MatchMethod::kExhaustive}) {
    MatchOptions options;
    options.method = method;
    const MatchResult r = Matcher(options).match(rest().features, posed.features);
    ASSERT_EQ(r.extreme.size(), 5u);
    for (const auto& [from, to] : landmark_map(rest(), posed, r))
      EXPECT_EQ(from, to) << landmark_name(static_cast<Landmark>(from)) << " went to "
                          << landmark_name(static_cast<Landmark>(to)) << " (" << match_method_name(method) << ")";
  }
}

TEST(Matcher, MapsLeftToLeftOnTheMirrorWhereASymmetryBlindScoreIsAmbiguous) {
  // mirrored() swaps the labels: the mirror's left hand is on its own left. Matching
  // label-to-label is orientation-preserving and must succeed (DESIGN §1).
  const Shape mirror = shape(mirrored(humanoid({3, bent()})));
  const MatchResult r = Matcher().match(rest().features, mirror.features);
  for (const auto& [from, to] : landmark_map(rest(), mirror, r))
    EXPECT_EQ(from, to) << landmark_name(static_cast<Landmark>(from)) << " went to "
                        << landmark_name(static_cast<Landmark>(to));
  // Jain-Zhang's criterion (summed embedding distance) cannot tell the candidate SRD chose from
  // its left/right flip: the best candidate's embedding cost and the best among those whose
  // extreme assignment is the flip are about equal, while their SRD costs are far apart.
  const MatchCandidate& chosen = r.chosen_candidate();
  double flipped_embedding = 1e300, flipped_srd = 0;
  for (const MatchCandidate& c : r.candidates) {
    if (c.extreme_target == chosen.extreme_target) continue;
    if (c.embedding_cost < flipped_embedding) flipped_embedding = c.embedding_cost, flipped_srd = c.srd_cost;
  }
  std::printf("embedding cost: chosen %.4f, best other %.4f; SRD cost: chosen %.4f, that other %.4f\n",
              chosen.embedding_cost, flipped_embedding, chosen.srd_cost, flipped_srd);
  EXPECT_LT(std::abs(chosen.embedding_cost - flipped_embedding), 0.05 * chosen.embedding_cost);
  EXPECT_GT(flipped_srd, 1.5 * chosen.srd_cost);
}

TEST(Matcher, SameAnswerWithOneAndTwoThreads) {
  const Shape posed = shape(humanoid({3, bent()}));
  MatchResult one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = Matcher(MatchOptions{.dense = true}).match(rest().features, posed.features);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = Matcher(MatchOptions{.dense = true}).match(rest().features, posed.features);
  }
  EXPECT_EQ(one.chosen, two.chosen);
  EXPECT_EQ(one.extreme, two.extreme);
  EXPECT_EQ(one.sparse, two.sparse);
  EXPECT_EQ(one.dense, two.dense);
  ASSERT_EQ(one.candidates.size(), two.candidates.size());
  for (size_t i = 0; i < one.candidates.size(); ++i)
    EXPECT_EQ(one.candidates[i].srd_cost, two.candidates[i].srd_cost);
}

TEST(Matcher, DenseMapOfAReposedCopyLandsNearTheSameVertex) {
  const Shape posed = shape(humanoid({3, bent()}));
  const MatchResult r = Matcher(MatchOptions{.dense = true}).match(rest().features, posed.features);
  // Same connectivity: vertex v of one pose is vertex v of the other. Error in the target's
  // area-1 geodesic units through its distances to the sparse points (a lower bound on the
  // Euclidean nearest-sparse-point scale): report the median Euclidean error.
  const PreparedMesh target = prepare_mesh(posed.humanoid.mesh);
  std::vector<double> errors;
  for (int v = 0; v < static_cast<int>(r.dense.size()); ++v)
    errors.push_back((target.mesh.vertices.row(r.dense[v]) - target.mesh.vertices.row(v)).norm());
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  const double median = errors[errors.size() / 2];
  std::printf("dense map median error %.4f (area-1 units)\n", median);
  EXPECT_LT(median, 0.05);
}

TEST(Matcher, RefusesFeaturesOfDifferentParameters) {
  FeatureOptions other;
  other.srd.bins = 8;
  const ShapeFeatures f = compute_features(prepare_mesh(humanoid().mesh), other);
  EXPECT_THROW(Matcher().match(rest().features, f), Error);
}

TEST(Matcher, CyclicTuplesFollowTheCanonicalOrder) {
  const auto t = cyclic_tuples(5);
  ASSERT_EQ(t.size(), 5u);
  EXPECT_EQ(t[0], (std::array<int, 4>{0, 1, 2, 3}));
  EXPECT_EQ(t[4], (std::array<int, 4>{4, 0, 1, 2}));
  EXPECT_TRUE(cyclic_tuples(3).empty());
}

}  // namespace
}  // namespace srd
