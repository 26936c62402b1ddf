#include "client/eval/evaluation.hpp"

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "client/eval/shrec.hpp"
#include "core/error.hpp"
#include "core/mesh.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd::eval {
namespace {

using testing::normalised;

// The SHREC'07 human label order {0, 1, 11, 12, 33}: right toe, left toe, right middle finger,
// left middle finger, top of head.
std::vector<int> labels(const Humanoid& h) {
  return {h.landmark(Landmark::kRightFoot), h.landmark(Landmark::kLeftFoot), h.landmark(Landmark::kRightHand),
          h.landmark(Landmark::kLeftHand), h.landmark(Landmark::kHeadTop)};
}

// The permutation that swaps left and right in the label order above.
const std::vector<int> kLeftRightSwap = {1, 0, 3, 2, 4};

// The generated humanoid is intrinsically front/back asymmetric (core/shapes.hpp), so its SRD
// differs from its reflection and the label-preserving map to its mirror (ids kept) is told
// from the orientation-preserving one. (Before that change the SRD of the symmetric body against
// its mirror scored 0.0008 for the label-preserving map, k = 6, L1: these tests could not pass.)
Humanoid generated(const HumanoidOptions& options) { return normalised(humanoid(options)); }

HumanoidOptions posed() {
  HumanoidOptions o;
  o.pose = {.left_shoulder = 0.3, .right_shoulder = -0.2, .left_elbow = 0.4, .right_elbow = 0.25,
            .left_hip = 0.25, .right_hip = -0.15, .left_knee = 0.35, .right_knee = 0.1, .neck = 0.1};
  return o;
}

int rank_of(const PermutationRanking& r, const std::vector<int>& perm) {
  for (size_t i = 0; i < r.permutations.size(); ++i)
    if (r.permutations[i].perm == perm) return static_cast<int>(i) + 1;
  return -1;
}
double score_of(const PermutationRanking& r, const std::vector<int>& perm) {
  return r.permutations.at(rank_of(r, perm) - 1).score;
}

TEST(Permutation, RankCountsTiesAgainst) {
  EXPECT_EQ(rank_with_ties_against({1.0, 2.0, 3.0}, 0), 1);
  EXPECT_EQ(rank_with_ties_against({1.0, 1.0, 3.0}, 0), 2);
  EXPECT_EQ(rank_with_ties_against({2.0, 1.0, 2.0, 0.5}, 0), 4);
  EXPECT_EQ(rank_with_ties_against({5.0, 1.0, 2.0}, 2), 2);
}

TEST(Permutation, AllPermutationsScoredBestFirstAndGddOfAShapeWithItselfIsZero) {
  const Humanoid h = normalised(humanoid());
  const PointSetData d = point_set_data(h.mesh, labels(h));
  for (PermutationMethod m : {PermutationMethod::kSrd, PermutationMethod::kIcd, PermutationMethod::kGdd}) {
    const PermutationRanking r = rank_permutations(d, d, {.method = m});
    ASSERT_EQ(r.permutations.size(), 120u);
    for (size_t i = 1; i < r.permutations.size(); ++i)
      EXPECT_LE(r.permutations[i - 1].score, r.permutations[i].score);
    // A set against itself: the identity scores exactly 0 for every method.
    EXPECT_EQ(r.permutations.front().score, 0.0) << permutation_method_name(m);
    EXPECT_EQ(r.identity_rank, 1) << permutation_method_name(m);
  }
  // Distances are symmetric and positive off the diagonal.
  EXPECT_TRUE(d.distances.isApprox(d.distances.transpose()));
  EXPECT_GT(d.distances.minCoeff() + 1.0, 1.0 - 1e-15);
}

TEST(Permutation, SrdRanksTheIdentityFirstOnAReposedHumanoid) {
  const Humanoid rest = generated({});
  const Humanoid moved = generated(posed());
  PointSetOptions options;
  options.bins = {4, 6, 8, 10};
  const PointSetData a = point_set_data(rest.mesh, labels(rest), options);
  const PointSetData b = point_set_data(moved.mesh, labels(moved), options);
  for (int k : options.bins)
    for (SrdMetric metric : {SrdMetric::kL1, SrdMetric::kL2, SrdMetric::kChiSquared}) {
      const PermutationRanking r = rank_permutations(a, b, {.method = PermutationMethod::kSrd, .bins = k, .metric = metric});
      EXPECT_EQ(r.identity_rank, 1) << "k = " << k << " " << srd_metric_name(metric);
      // The left/right swap is orientation-reversing: far behind (measured k = 6, chi-squared,
      // gradient weight 0.25: identity 0.0017, the swap 0.424 and runner-up).
      if (k == 6 && metric == RankOptions{}.metric) {
        std::printf("[ measured ] reposed SRD identity %.4f, runner-up %.4f, swap rank %d score %.4f\n",
                    r.permutations[0].score, r.permutations[1].score, rank_of(r, kLeftRightSwap),
                    score_of(r, kLeftRightSwap));
        EXPECT_GT(score_of(r, kLeftRightSwap), 5 * r.permutations[0].score);
      }
    }
}

TEST(Permutation, LabelPreservingMapToTheMirrorIsNotFirstForSrd) {
  // srd::mirrored(mesh) keeps each vertex id: the label-preserving map from the humanoid to its
  // mirror is orientation-reversing. SRD (chirality same) must not rank it first; the
  // orientation-preserving map is the left/right swap, which should.
  const Humanoid rest = generated({});
  const Humanoid moved = generated(posed());
  const PointSetData a = point_set_data(rest.mesh, labels(rest));
  for (const Mesh& target : {mirrored(rest.mesh), mirrored(moved.mesh)}) {
    const PointSetData b = point_set_data(normalised(target), labels(rest));
    const PermutationRanking srd = rank_permutations(a, b, {.method = PermutationMethod::kSrd});
    EXPECT_GT(srd.identity_rank, 1);  // measured 2 for both
    EXPECT_EQ(rank_of(srd, kLeftRightSwap), 1);
    const double identity = score_of(srd, {0, 1, 2, 3, 4});
    std::printf("[ measured ] mirror SRD identity rank %d score %.4f, swap (best) %.4f\n", srd.identity_rank,
                identity, srd.permutations[0].score);
    EXPECT_GT(identity, 5 * srd.permutations[0].score);  // measured 0.424 vs 0.0015, 0.420 vs 0.0031
  }
  // GDD and ICD are intrinsic and unsigned: mirroring changes nothing for them, so every
  // permutation scores as it does against the un-mirrored mesh.
  const PointSetData plain = point_set_data(moved.mesh, labels(moved));
  const PointSetData mirror = point_set_data(normalised(mirrored(moved.mesh)), labels(moved));
  for (PermutationMethod m : {PermutationMethod::kGdd, PermutationMethod::kIcd}) {
    const PermutationRanking x = rank_permutations(a, mirror, {.method = m});
    const PermutationRanking y = rank_permutations(a, plain, {.method = m});
    EXPECT_EQ(x.identity_rank, y.identity_rank) << permutation_method_name(m);
    for (size_t i = 0; i < x.permutations.size(); ++i)
      EXPECT_NEAR(x.permutations[i].score, y.permutations[i].score, 1e-6 * (1 + y.permutations[i].score));
  }
}

// SHREC'07 humans 1 and 2 with their labels {0, 1, 11, 12, 33} (corrs/N.vts).
std::vector<int> shrec_points(const PreparedMesh& mesh, int id, const std::vector<int>& labels) {
  const std::vector<int> all = testing::shrec_labels(id);
  std::vector<int> out;
  for (int l : labels) out.push_back(mesh.to_mesh_vertex(all.at(l)));
  return out;
}

TEST(Permutation, ShrecHumansOneAndTwo) {
  SRD_REQUIRE_SHREC();
  const std::vector<int> labels = {0, 1, 11, 12, 33};
  const PreparedMesh a = prepare_mesh(read_mesh(testing::shrec_mesh(1)));
  const PreparedMesh b = prepare_mesh(read_mesh(testing::shrec_mesh(2)));
  const PointSetData da = point_set_data(a.mesh, shrec_points(a, 1, labels));
  const PointSetData db = point_set_data(b.mesh, shrec_points(b, 2, labels));
  const PermutationRanking srd = rank_permutations(da, db, {.method = PermutationMethod::kSrd});
  // Measured (k = 6, chi-squared, gradient weight 0.25): identity 0.0490, then the left/right
  // swap 0.1485 (with weight 0 and L1: 0.830 and 1.834).
  std::printf("[ measured ] SHREC 1 -> 2: identity %.4f, swap %.4f (rank %d)\n", srd.permutations[0].score,
              score_of(srd, kLeftRightSwap), rank_of(srd, kLeftRightSwap));
  EXPECT_EQ(srd.identity_rank, 1);
  EXPECT_EQ(rank_of(srd, kLeftRightSwap), 2);
  EXPECT_NEAR(srd.permutations[0].score, 0.0490, 0.001);
  // GDD does not rank the identity first here: it ties exactly with the hands-swapped, the
  // feet-swapped and the both-swapped permutations (all 1.19865; identity rank 4, ties against).
  EXPECT_GT(rank_permutations(da, db, {.method = PermutationMethod::kGdd}).identity_rank, 1);
}

TEST(Handedness, RightHandPositiveItsMirrorNegative) {
  // A flat "palm": the plane patch [0, 2]² facing +z (counter-clockwise from above). Seen from
  // +z with x right and y up, a right hand's thumb side is on the right: fore junction at +x,
  // little junction at −x, middle junction above the palm centre.
  const Mesh palm = plane_patch(20, 2.0);  // vertex (i, j) at index j·21 + i, spacing 0.1
  auto at = [](int i, int j) { return j * 21 + i; };
  const int centre = at(10, 8), little = at(5, 12), fore = at(15, 12), middle = at(10, 13);
  const double right = hand_handedness(palm, centre, little, fore, middle);
  EXPECT_NEAR(right, 1.0, 1e-12);  // across ⟂ along, both in the plane: |h| = 1
  // The mirror (x → −x, faces reversed, ids kept) is a left hand.
  EXPECT_NEAR(hand_handedness(mirrored(palm), centre, little, fore, middle), -1.0, 1e-12);
  // Swapping which junction is the little finger's flips the answer too.
  EXPECT_NEAR(hand_handedness(palm, centre, fore, little, middle), -1.0, 1e-12);
  EXPECT_THROW(hand_handedness(palm, centre, little, fore, palm.num_vertices()), Error);
}

TEST(Permutation, ClassesOfTheTestAndTheRankHistogram) {
  const auto& classes = permutation_classes();
  ASSERT_EQ(classes.size(), 3u);
  EXPECT_EQ(classes[0].name, "human");
  EXPECT_EQ(classes[0].labels, (std::vector<int>{0, 1, 11, 12, 33}));
  EXPECT_EQ(classes[0].meshes.size(), 18u);  // 1 … 20 without 16 and 18
  EXPECT_EQ(std::count(classes[0].meshes.begin(), classes[0].meshes.end(), 16), 0);
  EXPECT_EQ(classes[1].name, "hand");
  EXPECT_EQ(classes[1].meshes.front(), 181);
  EXPECT_EQ(classes[2].meshes.back(), 300);
  RankHistogram h;
  for (int rank : {1, 1, 2, 3, 7, 11, 120}) h.add(rank);
  EXPECT_EQ(h.pairs, 7);
  EXPECT_EQ(h.fraction(h.first), 2.0 / 7);
  EXPECT_EQ(h.fraction(h.le2), 3.0 / 7);
  EXPECT_EQ(h.fraction(h.le5), 4.0 / 7);
  EXPECT_EQ(h.fraction(h.le10), 5.0 / 7);
  EXPECT_EQ(RankHistogram{}.fraction(0), 0.0);
}

TEST(Permutation, ShrecLabelVerticesAsTheTestReadsThem) {
  SRD_REQUIRE_SHREC();
  const ShrecData data(std::string(SRD_DATA_DIR) + "/shrec07");
  const PreparedMesh mesh = prepare_mesh(read_mesh(data.mesh_path(2)));
  const std::vector<int> all = data.label_vertices(2, mesh);
  EXPECT_EQ(all.size(), testing::shrec_labels(2).size());
  EXPECT_EQ(data.label_vertices(2, mesh, {0, 1, 11, 12, 33}), shrec_points(mesh, 2, {0, 1, 11, 12, 33}));
  EXPECT_EQ(data.label_vertices(2, mesh, {33})[0], all[33]);
  EXPECT_THROW(data.label_vertices(2, mesh, {static_cast<int>(all.size())}), Error);
  EXPECT_THROW(data.label_vertices(2, mesh, {-1}), Error);
}

TEST(Permutation, RejectsBadInput) {
  const Humanoid h = normalised(humanoid(HumanoidOptions{.subdivisions = 1, .pose = {}}));
  EXPECT_THROW(point_set_data(h.mesh, {1, 2, 3}), Error);
  EXPECT_THROW(point_set_data(h.mesh, {1, 2, 3, 3}), Error);
  EXPECT_THROW(point_set_data(h.mesh, {1, 2, 3, h.mesh.num_vertices()}), Error);
  const PointSetData d = point_set_data(h.mesh, labels(h));
  EXPECT_THROW(rank_permutations(d, d, {.method = PermutationMethod::kSrd, .bins = 8}), Error);
  EXPECT_THROW(parse_permutation_method("xyz"), Error);
}

}  // namespace
}  // namespace srd::eval
