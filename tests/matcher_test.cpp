#include "core/matcher.hpp"

#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <string>
#include <utility>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "core/consensus.hpp"
#include "core/error.hpp"
#include "core/features.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

// The kind and message of the srd::Error that f throws (kInternal and "" when it throws none).
template <typename F>
std::pair<ErrorKind, std::string> error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return {e.kind(), e.what()};
  }
  return {ErrorKind::kInternal, ""};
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
  const Shape posed = shape(humanoid({3, testing::bent_pose()}));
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
  // label-to-label is orientation-preserving and must succeed (docs/design.md §1).
  const Shape mirror = shape(mirrored(humanoid({3, testing::bent_pose()})));
  const MatchResult r = Matcher().match(rest().features, mirror.features);
  for (const auto& [from, to] : landmark_map(rest(), mirror, r))
    EXPECT_EQ(from, to) << landmark_name(static_cast<Landmark>(from)) << " went to "
                        << landmark_name(static_cast<Landmark>(to));
  // A symmetry-blind score cannot tell this assignment from its left/right flip. GDD over the
  // extreme points (summed differences of pairwise geodesic distances) of the chosen assignment
  // and of the same assignment with left and right swapped are about equal; the SRD costs of the
  // two are far apart.
  const ShapeFeatures& fs = rest().features;
  const ShapeFeatures& ft = mirror.features;
  std::map<int, int> target_extreme_of_landmark;  // landmark → target extreme position
  for (int j = 0; j < ft.num_extreme(); ++j) target_extreme_of_landmark[nearest_landmark(mirror, ft.extreme_vertex(j))] = j;
  const auto swap_side = [](int l) {
    switch (static_cast<Landmark>(l)) {
      case Landmark::kLeftHand: return static_cast<int>(Landmark::kRightHand);
      case Landmark::kRightHand: return static_cast<int>(Landmark::kLeftHand);
      case Landmark::kLeftFoot: return static_cast<int>(Landmark::kRightFoot);
      case Landmark::kRightFoot: return static_cast<int>(Landmark::kLeftFoot);
      default: return l;
    }
  };
  std::vector<int> chosen(fs.num_extreme()), flipped(fs.num_extreme());
  for (int i = 0; i < fs.num_extreme(); ++i) {
    const int l = nearest_landmark(rest(), fs.extreme_vertex(i));
    chosen[i] = target_extreme_of_landmark.at(l);
    flipped[i] = target_extreme_of_landmark.at(swap_side(l));
  }
  const auto gdd = [&](const std::vector<int>& pi) {
    double sum = 0;
    for (int i = 0; i < fs.num_extreme(); ++i)
      for (int j = i + 1; j < fs.num_extreme(); ++j)
        sum += std::abs(fs.sparse_distances(fs.extreme[i], fs.extreme[j]) -
                        ft.sparse_distances(ft.extreme[pi[i]], ft.extreme[pi[j]]));
    return sum;
  };
  const double srd_chosen = srd_assignment_cost(fs.tuple_srds, ft.tuple_srds, chosen, MatchOptions{}.metric, Chirality::kSame);
  const double srd_flipped = srd_assignment_cost(fs.tuple_srds, ft.tuple_srds, flipped, MatchOptions{}.metric, Chirality::kSame);
  std::printf("GDD: left-to-left %.4f, flipped %.4f; SRD: left-to-left %.4f, flipped %.4f; "
              "Jain-Zhang's own choice agrees with SRD's: %s\n",
              gdd(chosen), gdd(flipped), srd_chosen, srd_flipped, r.jain_zhang_choice == r.chosen ? "yes" : "no");
  EXPECT_NEAR(srd_chosen, r.cost, 1e-12);  // the match's extreme assignment is the left-to-left one
  // Measured: GDD 0.111 and 0.113 (1.8% apart); SRD (chi-squared) 0.0047 and 0.48. Jain-Zhang's own criterion
  // (summed embedding distance) picked another candidate than SRD on this pair.
  EXPECT_LT(std::abs(gdd(chosen) - gdd(flipped)), 0.05 * gdd(chosen));
  EXPECT_GT(srd_flipped, 3.0 * srd_chosen);
}

// The SRD sees a map's orientation, the extreme distortion its lengths. On a chiral body (left
// arm 1.3× the right), an orientation-preserving map to the mirror must send the long arm to the
// short one: distorted; the mirror comparison (orientation-reversing) is not.
TEST(Matcher, ExtremeDistortionSeesTheChiralMirrorsArmLengths) {
  const Shape a = shape(humanoid({.subdivisions = 2, .pose = {}, .left_arm_scale = 1.3}));
  const Shape posed = shape(humanoid({.subdivisions = 2, .pose = testing::bent_pose(), .left_arm_scale = 1.3}));
  const Shape mirror = shape(mirrored(humanoid({.subdivisions = 2, .pose = testing::bent_pose(), .left_arm_scale = 1.3})));
  const double to_pose = Matcher().match(a.features, posed.features).distortion;
  const MatchResult same = Matcher().match(a.features, mirror.features);
  const MatchResult reflected = Matcher({.chirality = Chirality::kMirror}).match(a.features, mirror.features);
  std::printf("distortion: pose %.4f, mirror (same) %.4f, mirror (mirror) %.4f\n", to_pose, same.distortion,
              reflected.distortion);
  EXPECT_NEAR(extreme_distortion(a.features, a.features, {0, 1, 2, 3, 4}), 0, 1e-15);
  EXPECT_LT(to_pose, 0.02);               // measured 0.0072
  EXPECT_LT(reflected.distortion, 0.02);  // measured 0.0072
  EXPECT_GT(same.distortion, 4 * std::max(to_pose, reflected.distortion));  // measured 0.059
}

TEST(Matcher, SameAnswerWithOneAndTwoThreads) {
  const Shape posed = shape(humanoid({3, testing::bent_pose()}));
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

// Matcher::decide stops at the decision (docs/design.md §6.8): every field is match()'s, bit for
// bit, for each method and chirality, on a pose, the mirror and a chiral body's mirror.
TEST(Matcher, DecideIsTheMatchsDecisionBitForBit) {
  const Shape posed = shape(humanoid({3, testing::bent_pose()}));
  const Shape mirror = shape(mirrored(humanoid({3, testing::bent_pose()})));
  const Shape chiral = shape(mirrored(humanoid({3, {}, 1.3})));
  int compared = 0;
  for (const Shape* target : {&posed, &mirror, &chiral})
    for (const MatchMethod method : {MatchMethod::kPaper, MatchMethod::kExhaustive, MatchMethod::kPartial})
      for (const Chirality chirality : {Chirality::kAny, Chirality::kSame, Chirality::kMirror}) {
        const Matcher matcher(MatchOptions{.method = method, .chirality = chirality});
        const MatchResult full = matcher.match(rest().features, target->features);
        const MatchDecision d = matcher.decide(rest().features, target->features);
        const std::string what = std::string(match_method_name(method)) + " " + std::to_string(static_cast<int>(chirality));
        EXPECT_EQ(d.srd_decided, full.srd_decided) << what;
        EXPECT_EQ(d.extreme_assignment, full.extreme_assignment) << what;
        EXPECT_EQ(d.cost, full.cost) << what;
        EXPECT_EQ(d.distortion, full.distortion) << what;
        EXPECT_EQ(d.mirrored, full.chosen_candidate().mirrored) << what;
        EXPECT_EQ(std::isnan(d.chirality_margin), std::isnan(full.chirality_margin)) << what;
        if (!std::isnan(full.chirality_margin)) {
          EXPECT_EQ(d.chirality_margin, full.chirality_margin) << what;
        }
        EXPECT_EQ(std::isnan(d.chirality_frame), std::isnan(full.chirality_frame)) << what;
        if (!std::isnan(full.chirality_frame)) {
          EXPECT_EQ(d.chirality_frame, full.chirality_frame) << what;
        }
        EXPECT_EQ(d.warnings, full.warnings) << what;
        // Without Jain-Zhang's criterion (the Match RPC's) the whole match is the same but for it.
        MatchOptions without{.method = method, .chirality = chirality};
        without.jain_zhang = false;
        const MatchResult lean = Matcher(without).match(rest().features, target->features);
        EXPECT_EQ(lean.chosen, full.chosen) << what;
        EXPECT_EQ(lean.extreme, full.extreme) << what;
        EXPECT_EQ(lean.sparse, full.sparse) << what;
        EXPECT_EQ(lean.cost, full.cost) << what;
        EXPECT_EQ(lean.chosen_candidate().mirrored, full.chosen_candidate().mirrored) << what;
        EXPECT_EQ(std::isnan(lean.orientation_consistency), std::isnan(full.orientation_consistency)) << what;
        if (!std::isnan(full.orientation_consistency)) {
          EXPECT_EQ(lean.orientation_consistency, full.orientation_consistency) << what;
        }
        EXPECT_EQ(lean.jain_zhang_choice, -1) << what;
        ++compared;
      }
  EXPECT_EQ(compared, 27);
  // Fewer than 4 extremes a side (the pose's first 3): SRD cannot decide, and neither says mirrored.
  ShapeFeatures three = posed.features;
  three.extreme.resize(3);
  ASSERT_EQ(three.num_extreme(), 3);
  const Matcher any(MatchOptions{.chirality = Chirality::kAny});
  const MatchDecision d = any.decide(rest().features, three);
  const MatchResult full = any.match(rest().features, three);
  EXPECT_FALSE(d.srd_decided);
  EXPECT_EQ(d.srd_decided, full.srd_decided);
  EXPECT_EQ(d.mirrored, full.chosen_candidate().mirrored);
  EXPECT_EQ(d.extreme_assignment, full.extreme_assignment);
  EXPECT_EQ(d.distortion, full.distortion);
}

TEST(Matcher, DenseMapOfAReposedCopyLandsNearTheSameVertex) {
  const Shape posed = shape(humanoid({3, testing::bent_pose()}));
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

// MatchOptions::orient_embedding: the candidates of the winning extreme assignment differ in the
// embedding's other signs, which decide where the other sparse points go. Same connectivity, so
// a sparse point's right image is the same vertex id: measure the sparse map's error both ways.
TEST(Matcher, OrientEmbeddingChoosesTheSignsWhoseSparseMapCarriesTheAngleFields) {
  const Shape posed = shape(humanoid({3, testing::bent_pose()}));
  const ShapeFeatures& fs = rest().features;
  const ShapeFeatures& ft = posed.features;
  ASSERT_EQ(fs.sparse_gradients.gradients.rows(), static_cast<Eigen::Index>(fs.sparse.size()));
  ASSERT_EQ(fs.sparse_gradients.gradients.cols(), 3 * 10);  // 5 extremes: 10 pairs
  const PreparedMesh target = prepare_mesh(posed.humanoid.mesh);
  auto median_error = [&](const MatchResult& r) {
    std::vector<double> e;
    for (const auto& [s, t] : r.sparse) e.push_back((target.mesh.vertices.row(t) - target.mesh.vertices.row(s)).norm());
    std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
    return e[e.size() / 2];
  };
  const MatchResult on = Matcher().match(fs, ft);
  const MatchResult off = Matcher(MatchOptions{.orient_embedding = false}).match(fs, ft);
  std::vector<int> winners;
  for (size_t i = 0; i < on.candidates.size(); ++i)
    if (on.candidates[i].extreme_target == on.chosen_candidate().extreme_target) winners.push_back(static_cast<int>(i));
  ASSERT_GT(winners.size(), 1u);
  for (int w : winners) {
    ASSERT_FALSE(std::isnan(on.candidates[w].orientation));
    EXPECT_LE(on.candidates[w].orientation, on.chosen_candidate().orientation);
  }
  EXPECT_EQ(on.chosen_candidate().extreme_target, off.chosen_candidate().extreme_target);
  EXPECT_TRUE(std::isnan(off.chosen_candidate().orientation));
  std::printf("%zu candidates give the winning assignment; orientation agreement %.3f (chosen) vs %.3f (lowest "
              "index); sparse map median error %.4f vs %.4f\n",
              winners.size(), on.chosen_candidate().orientation, on.candidates[winners[0]].orientation,
              median_error(on), median_error(off));
  EXPECT_LT(median_error(on), 0.03);
  // The eigensolver's sign of each embedding eigenvector is arbitrary. Negate one target column at
  // a time: with orient_embedding the sparse map stays the same; the lowest index follows the sign.
  int off_changed = 0;
  for (Eigen::Index d = 0; d < ft.embedding.cols(); ++d) {
    ShapeFeatures negated = ft;
    negated.embedding.col(d) *= -1;
    EXPECT_EQ(Matcher().match(fs, negated).sparse, on.sparse) << "column " << d;
    const MatchResult r = Matcher(MatchOptions{.orient_embedding = false}).match(fs, negated);
    if (r.sparse != off.sparse) {
      ++off_changed;
      std::printf("column %td negated: lowest index's sparse map median error %.4f\n", d, median_error(r));
    }
  }
  EXPECT_GT(off_changed, 0);
  // A shape against itself under the identity agrees exactly; its left/right swap does not.
  std::vector<int> identity(fs.sparse.size());
  std::iota(identity.begin(), identity.end(), 0);
  const std::vector<int> extremes = {0, 1, 2, 3, 4};
  const auto tuples = tuple_set(5, TupleSet::kCyclic);
  EXPECT_NEAR(orientation_agreement(fs, fs, tuples, extremes, identity), 1.0, 1e-6);
}

// FeatureOptions::dense_basis: the features carry a ZoomOut basis, nothing else changes, and
// the matcher's dense map of a re-posed copy gets closer to the identity.
TEST(Matcher, DenseBasisRefinesTheDenseMapByZoomOut) {
  FeatureOptions with_basis;
  with_basis.dense_basis = 40;
  const PreparedMesh a = prepare_mesh(humanoid({.subdivisions = 2, .pose = {}}).mesh);
  const PreparedMesh b = prepare_mesh(humanoid({.subdivisions = 2, .pose = testing::bent_pose()}).mesh);
  const ShapeFeatures fa = compute_features(a, with_basis), fb = compute_features(b, with_basis);
  const ShapeFeatures plain = compute_features(a);
  ASSERT_EQ(fa.dense_basis.cols(), 40);
  EXPECT_EQ(fa.vertex_mass.size(), fa.num_vertices);
  EXPECT_EQ(fa.extreme, plain.extreme);
  EXPECT_EQ(fa.sparse, plain.sparse);
  EXPECT_EQ(fa.eigenvalues.size(), plain.eigenvalues.size());
  EXPECT_LT((fa.eigenvalues - plain.eigenvalues).cwiseAbs().maxCoeff(), 1e-6 * plain.eigenvalues.maxCoeff());
  auto mean_error = [&](const std::vector<int>& map) {
    double sum = 0;
    for (int v = 0; v < static_cast<int>(map.size()); ++v)
      sum += (b.mesh.vertices.row(map[v]) - b.mesh.vertices.row(v)).norm();
    return sum / static_cast<double>(map.size());
  };
  const MatchResult refined = Matcher(MatchOptions{.dense = true}).match(fa, fb);
  const MatchResult raw = Matcher(MatchOptions{.dense = true, .zoomout = false}).match(fa, fb);
  EXPECT_TRUE(refined.timings_ms.count("zoomout"));
  EXPECT_FALSE(raw.timings_ms.count("zoomout"));
  std::printf("dense map mean error: %.4f, with ZoomOut %.4f\n", mean_error(raw.dense), mean_error(refined.dense));
  EXPECT_LT(mean_error(refined.dense), 0.8 * mean_error(raw.dense));
  FeatureOptions too_small;
  too_small.dense_basis = 3;
  EXPECT_THROW(compute_features(a, too_small), Error);
}

// MatchOptions::orient_zoomout on SHREC'07 humans 10 → 2. ZoomOut from 4 pairs, whose first
// bases cannot tell a body's front from its back, trades the matcher's dense map for the
// orientation-reversing near-isometry "the same map composed with the front/back flip": the
// angle fields' agreement falls, and the labels' error grows. Started also from 10 and 20 pairs,
// the matcher keeps the run that preserves orientation.
TEST(Matcher, OrientZoomOutKeepsTheRefinedMapThatCarriesTheAngleFields) {
  SRD_REQUIRE_SHREC();
  FeatureOptions with_basis;
  with_basis.dense_basis = 40;
  struct Human {
    PreparedMesh prepared;
    ShapeFeatures features;
    std::vector<int> labels;  // prepared vertex per SHREC label
  };
  auto load = [&](int id) {
    Human h{prepare_mesh(read_mesh(testing::shrec_mesh(id))), {}, {}};
    h.features = compute_features(h.prepared, with_basis);
    for (int v : testing::shrec_labels(id)) h.labels.push_back(h.prepared.to_mesh_vertex(v));
    return h;
  };
  const Human a = load(10), b = load(2);
  ASSERT_EQ(a.labels.size(), 36u);
  ASSERT_EQ(b.labels.size(), 36u);
  auto label_error = [&](const std::vector<int>& dense) {  // mean Euclidean, area-1 units
    double sum = 0;
    for (size_t l = 0; l < a.labels.size(); ++l)
      sum += (b.prepared.mesh.vertices.row(dense[a.labels[l]]) - b.prepared.mesh.vertices.row(b.labels[l])).norm();
    return sum / static_cast<double>(a.labels.size());
  };
  const MatchResult plain = Matcher(MatchOptions{.dense = true, .zoomout = false}).match(a.features, b.features);
  const MatchResult from4 = Matcher(MatchOptions{.dense = true, .orient_zoomout = false}).match(a.features, b.features);
  const MatchResult oriented = Matcher(MatchOptions{.dense = true}).match(a.features, b.features);
  const std::vector<int>& assignment = oriented.chosen_candidate().extreme_target;
  ASSERT_EQ(assignment, from4.chosen_candidate().extreme_target);
  const auto tuples = tuple_set(static_cast<int>(assignment.size()), TupleSet::kCyclic);
  auto agreement = [&](const MatchResult& r) {
    return dense_orientation_agreement(a.features, b.features, tuples, assignment, r.dense);
  };
  std::printf("[ measured ] SHREC 10 -> 2: agreement / label error: unrefined %.3f / %.4f, ZoomOut from 4 %.3f / %.4f, "
              "oriented (from %d) %.3f / %.4f\n", agreement(plain), label_error(plain.dense), agreement(from4),
              label_error(from4.dense), oriented.zoomout_start, agreement(oriented), label_error(oriented.dense));
  EXPECT_EQ(plain.zoomout_start, 0);
  EXPECT_EQ(from4.zoomout_start, 4);
  EXPECT_TRUE(oriented.zoomout_start == 10 || oriented.zoomout_start == 20);
  EXPECT_LT(agreement(from4), 0.4);
  EXPECT_GT(agreement(oriented), 0.8);
  EXPECT_GT(agreement(plain), agreement(from4) + 0.3);
  EXPECT_LT(label_error(oriented.dense), 0.6 * label_error(from4.dense));
  EXPECT_LT(label_error(oriented.dense), label_error(plain.dense));
}

// best_partial_assignment's tables and incremental sums against a direct evaluation of its score
// for every partial injective assignment of the humanoids' extremes (written again here).
TEST(Matcher, PartialAssignmentIsTheBestOfEveryPartialInjection) {
  const Shape posed = shape(humanoid({.subdivisions = 2, .pose = testing::bent_pose()}));
  const ShapeFeatures& a = rest().features;
  const ShapeFeatures& b = posed.features;
  const int ns = a.num_extreme(), nt = b.num_extreme();
  ASSERT_GE(std::min(ns, nt), 4);
  struct Case {
    Chirality chirality;
    double w, lambda, u;
  };
  auto log_hks = [](const ShapeFeatures& f, int e) { return std::log(f.sparse_hks[f.extreme[e]]); };
  for (const Case& k : {Case{Chirality::kSame, 0.2, 0.14, 0.5}, Case{Chirality::kSame, 0.0, 0.0, 0.0},
                        Case{Chirality::kSame, 0.0, 0.1, 3.0}, Case{Chirality::kAny, 0.5, 0.01, 0.2},
                        Case{Chirality::kMirror, 0.2, 0.1, 0.0}}) {
    double best = std::numeric_limits<double>::infinity();
    std::vector<int> best_assignment;
    std::vector<int> sigma(ns, -1);
    std::vector<char> used(nt, 0);
    std::function<void(int)> visit = [&](int i) {
      if (i == ns) {
        std::vector<int> matched;
        for (int p = 0; p < ns; ++p)
          if (sigma[p] >= 0) matched.push_back(p);
        if (matched.size() < 4) return;
        double same = 0, mirror = 0, hks = 0;
        for (int p : matched) hks += std::abs(log_hks(a, p) - log_hks(b, sigma[p]));
        const auto tuples = tuple_set(static_cast<int>(matched.size()), TupleSet::kAll);
        for (const auto& t : tuples) {
          const Eigen::MatrixXd hs = a.tuple_srds.descriptor(matched[t[0]], matched[t[1]], matched[t[2]], matched[t[3]]);
          const Eigen::MatrixXd ht = b.tuple_srds.descriptor(sigma[matched[t[0]]], sigma[matched[t[1]]],
                                                             sigma[matched[t[2]]], sigma[matched[t[3]]]);
          same += descriptor_distance(hs, ht, SrdMetric::kChiSquared);
          mirror += descriptor_distance(mirrored_descriptor(hs), ht, SrdMetric::kChiSquared);
        }
        const double srd = k.chirality == Chirality::kSame     ? same
                           : k.chirality == Chirality::kMirror ? mirror
                                                               : std::min(same, mirror);
        const double score = srd / static_cast<double>(tuples.size()) + k.w * extreme_distortion(a, b, sigma) +
                             k.lambda * (std::min(ns, nt) - static_cast<int>(matched.size())) +
                             k.u * hks / static_cast<double>(matched.size());
        if (score < best) best = score, best_assignment = sigma;
        return;
      }
      visit(i + 1);
      for (int t = 0; t < nt; ++t) {
        if (used[t]) continue;
        used[t] = 1, sigma[i] = t;
        visit(i + 1);
        used[t] = 0, sigma[i] = -1;
      }
    };
    visit(0);
    const PartialAssignment partial = best_partial_assignment(
        a, b, SrdMetric::kChiSquared, k.chirality, {.distortion_weight = k.w, .unmatched_cost = k.lambda, .hks_weight = k.u});
    const std::vector<int>& found = partial.assignment;
    const double score = partial.score;
    std::printf("[ measured ] w %.1f, lambda %.2f, u %.1f: %d of %d extremes matched, score %.5f\n", k.w, k.lambda, k.u,
                static_cast<int>(std::count_if(found.begin(), found.end(), [](int t) { return t >= 0; })), ns, score);
    EXPECT_NEAR(score, best, 1e-5 * std::max(1.0, best)) << "w " << k.w << " lambda " << k.lambda << " u " << k.u;
    EXPECT_EQ(found, best_assignment) << "w " << k.w << " lambda " << k.lambda << " u " << k.u;
  }
  // λ = 0 lets the mean choose a smaller set; the default λ keeps every tip, each on its own.
  const MatchResult r = Matcher(MatchOptions{.method = MatchMethod::kPartial}).match(a, b);
  ASSERT_EQ(static_cast<int>(r.extreme.size()), std::min(ns, nt));
  for (const auto& [l, image] : landmark_map(rest(), posed, r)) EXPECT_EQ(l, image);
  // Bad options are a bad argument; features the search cannot run on (more extremes than
  // max_points) a failed precondition.
  EXPECT_EQ(error_of([&] { best_partial_assignment(a, b, SrdMetric::kChiSquared, Chirality::kSame, {.max_points = 3}); })
                .first,
            ErrorKind::kInvalidArgument);
  ASSERT_GT(std::max(ns, nt), 4);
  const auto [kind, message] =
      error_of([&] { best_partial_assignment(a, b, SrdMetric::kChiSquared, Chirality::kSame, {.max_points = 4}); });
  EXPECT_EQ(kind, ErrorKind::kFailedPrecondition) << message;
  EXPECT_NE(message.find("needs 4 to 4 extreme points"), std::string::npos) << message;
}

// Two SHREC'07 meshes with their labels (prepared vertex ids), and how a match treats them.
class ShrecPair {
 public:
  ShrecPair(int source, int target) : a_(load(source)), b_(load(target)) {}
  const ShapeFeatures& source() const { return a_.features; }
  const ShapeFeatures& target() const { return b_.features; }
  size_t source_labels() const { return a_.labels.size(); }
  MatchResult match(const MatchOptions& options) const { return Matcher(options).match(a_.features, b_.features); }
  MatchResult match(const MatchOptions& options, const std::vector<int>& assignment) const {
    return Matcher(options).match(a_.features, b_.features, assignment);
  }
  // Labelled extreme pairs (an extreme within 0.15 of a label, area-1 units) on the same label / not.
  std::pair<int, int> tally(const MatchResult& r) const {
    std::pair<int, int> out{0, 0};
    for (const auto& [s, t] : r.extreme) {
      const int ls = label_of(a_, s), lt = label_of(b_, t);
      if (ls < 0 || lt < 0) continue;
      (ls == lt ? out.first : out.second)++;
    }
    return out;
  }
  // The dense map's mean Euclidean error over the labels, area-1 units.
  double label_error(const MatchResult& r) const {
    double sum = 0;
    for (size_t l = 0; l < a_.labels.size(); ++l)
      sum += (b_.prepared.mesh.vertices.row(r.dense[a_.labels[l]]) - b_.prepared.mesh.vertices.row(b_.labels[l])).norm();
    return sum / static_cast<double>(a_.labels.size());
  }

 private:
  struct Model {
    PreparedMesh prepared;
    ShapeFeatures features;
    std::vector<int> labels;
  };
  static Model load(int id) {
    Model m{prepare_mesh(read_mesh(testing::shrec_mesh(id))), {}, {}};
    m.features = compute_features(m.prepared);
    for (int v : testing::shrec_labels(id)) m.labels.push_back(m.prepared.to_mesh_vertex(v));
    return m;
  }
  static int label_of(const Model& m, int vertex) {  // the label within 0.15 of a vertex, or −1
    int best = -1;
    double best_d = 0.15;
    for (size_t l = 0; l < m.labels.size(); ++l) {
      const double d = (m.prepared.mesh.vertices.row(m.labels[l]) - m.prepared.mesh.vertices.row(vertex)).norm();
      if (d < best_d) best_d = d, best = static_cast<int>(l);
    }
    return best;
  }
  Model a_, b_;
};

// SHREC'07 armadillo 281 → 283: 281 has seven extreme points and 283 six; five are the same
// labelled protrusions (hands, feet, label 0), the others are not shared. A full assignment must
// send those somewhere, spoiling the tuples they enter: the exhaustive search's cheapest one puts
// none of the five on its own label. The partial search leaves one out and gets all five.
TEST(Matcher, PartialAssignmentLeavesOutTheArmadilloExtremesTheOtherLacks) {
  SRD_REQUIRE_SHREC();
  const ShrecPair pair(281, 283);
  ASSERT_EQ(pair.source_labels(), 28u);
  const MatchResult exhaustive = pair.match({.method = MatchMethod::kExhaustive, .dense = true});
  const MatchResult partial = pair.match({.method = MatchMethod::kPartial, .dense = true});
  const auto [er, ew] = pair.tally(exhaustive);
  const auto [pr, pw] = pair.tally(partial);
  std::printf("[ measured ] SHREC 281 -> 283 (%d, %d extremes): exhaustive %d right %d wrong, label error %.3f; "
              "partial %zu matched, %d right %d wrong, label error %.3f\n", pair.source().num_extreme(),
              pair.target().num_extreme(), er, ew, pair.label_error(exhaustive), partial.extreme.size(), pr, pw,
              pair.label_error(partial));
  EXPECT_EQ(er, 0);
  EXPECT_GE(ew, 4);
  EXPECT_GE(pr, 5);
  EXPECT_EQ(pw, 0);
  EXPECT_LT(partial.extreme.size(), static_cast<size_t>(pair.source().num_extreme()));
  EXPECT_LT(pair.label_error(partial), 0.5 * pair.label_error(exhaustive));
}

// SHREC'07 armadillo 298 → 291: 298's extremes are the four limbs and the mouth; 291 has nine,
// among them the mouth, the ears and the tail. Sending the mouth to the tail and swapping left and
// right is a half turn about the body's axis: orientation-preserving, as isometric as the truth
// (distortion 0.093 against 0.094), and its SRDs are closer (0.033 per tuple against 0.062). The
// HKS of the matched extremes tells the mouth from the tail (3.45 on 298; 3.64 and 2.28 on 291).
TEST(Matcher, PartialAssignmentTellsTheMouthFromTheTailByTheirHks) {
  SRD_REQUIRE_SHREC();
  const ShrecPair pair(298, 291);
  const MatchResult blind = pair.match({.method = MatchMethod::kPartial, .dense = true, .partial = {.hks_weight = 0}});
  const MatchResult partial = pair.match({.method = MatchMethod::kPartial, .dense = true});
  const auto [br, bw] = pair.tally(blind);
  const auto [pr, pw] = pair.tally(partial);
  std::printf("[ measured ] SHREC 298 -> 291 (%d, %d extremes): without the HKS term %d right %d wrong, label "
              "error %.3f; with it %d right %d wrong, label error %.3f\n", pair.source().num_extreme(),
              pair.target().num_extreme(), br, bw, pair.label_error(blind), pr, pw, pair.label_error(partial));
  EXPECT_EQ(br, 0);
  EXPECT_GE(bw, 4);
  EXPECT_GE(pr, 4);
  EXPECT_LE(pw, 1);
  EXPECT_LT(pair.label_error(partial), 0.5 * pair.label_error(blind));
}

// SHREC'07 human 13 → 15: mesh 15 is the one sitting human, and the front/back asymmetry the SRD's
// left/right decision rests on is reversed on it, so the pairwise match swaps left and right (so
// does BIM's), as do 6 of the 16 other humans' matches to it. Composed through each of the other
// humans (those BIM's pairs use), 13 → x → 15, the right assignment comes out 11 times, the swap 5
// times; their consensus replaces the direct assignment.
TEST(Matcher, ConsensusThroughOtherHumansUndoesTheSittingHumansFlip) {
  SRD_REQUIRE_SHREC();
  const ShrecPair pair(13, 15);
  const std::vector<int> through = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14, 17, 19, 20};
  std::vector<ShapeFeatures> others(through.size());
  tbb::parallel_for(0, static_cast<int>(through.size()), [&](int i) {
    others[i] = compute_features(prepare_mesh(read_mesh(testing::shrec_mesh(through[i]))));
  });
  // The SRD alone (the limbs' frame off): consensus is what undoes the flip here. With the
  // default the limbs' frame undoes it already in the direct match (docs/design.md §4.7).
  const MatchOptions partial{.method = MatchMethod::kPartial, .dense = true, .limb_frame_side = 0};
  const MatchResult direct = pair.match(partial);
  const auto [fr, fw] = pair.tally(pair.match({.method = MatchMethod::kPartial, .dense = true}));
  EXPECT_EQ(fr, 5);
  EXPECT_EQ(fw, 0);
  std::vector<const ShapeFeatures*> collection;
  for (const ShapeFeatures& x : others) collection.push_back(&x);
  const ConsensusMatch match = consensus_match(pair.source(), pair.target(), collection, partial);
  const ConsensusResult& c = match.consensus;
  ASSERT_GE(c.through, 0);
  const MatchResult& consensus = match.match;
  const auto [dr, dw] = pair.tally(direct);
  const auto [cr, cw] = pair.tally(consensus);
  std::printf("[ measured ] SHREC 13 -> 15: direct %d right %d wrong, label error %.3f, support %d; consensus "
              "through mesh %d %d right %d wrong, label error %.3f, support %d\n", dr, dw, pair.label_error(direct),
              c.direct_support, through[c.through], cr, cw, pair.label_error(consensus), c.support);
  EXPECT_LE(dr, 1);
  EXPECT_GE(dw, 4);
  EXPECT_EQ(cr, 5);
  EXPECT_EQ(cw, 0);
  EXPECT_LT(pair.label_error(consensus), 0.5 * pair.label_error(direct));
  EXPECT_EQ(consensus.extreme_assignment, c.assignment);
}

// A match with a given extreme assignment keeps it, chooses the embedding as the exhaustive and
// partial methods do (so the partial search's own assignment gives the partial match), and refuses
// assignments that are not partial injections of at least 4 points.
TEST(Matcher, MatchWithAGivenAssignmentKeepsItAndRefusesBadOnes) {
  const Shape posed = shape(humanoid({3, testing::bent_pose()}));
  const ShapeFeatures& a = rest().features;
  const ShapeFeatures& b = posed.features;
  const MatchOptions options{.method = MatchMethod::kPartial, .dense = true};
  const MatchResult searched = Matcher(options).match(a, b);
  const MatchResult given = Matcher(options).match(a, b, searched.extreme_assignment);
  EXPECT_EQ(given.extreme, searched.extreme);
  EXPECT_EQ(given.sparse, searched.sparse);
  EXPECT_EQ(given.chosen, searched.chosen);
  // Left and right hands swapped: the extremes follow the assignment.
  std::vector<int> swapped = searched.extreme_assignment;
  int left = -1, right = -1;
  for (int i = 0; i < a.num_extreme(); ++i) {
    const int l = nearest_landmark(rest(), a.extreme_vertex(i));
    if (l == static_cast<int>(Landmark::kLeftHand)) left = i;
    if (l == static_cast<int>(Landmark::kRightHand)) right = i;
  }
  ASSERT_GE(left, 0);
  ASSERT_GE(right, 0);
  std::swap(swapped[left], swapped[right]);
  const MatchResult r = Matcher(options).match(a, b, swapped);
  EXPECT_EQ(r.extreme_assignment, swapped);
  const auto landmarks = landmark_map(rest(), posed, r);
  EXPECT_EQ(landmarks.at(static_cast<int>(Landmark::kLeftHand)), static_cast<int>(Landmark::kRightHand));
  EXPECT_GT(r.cost, given.cost);  // the mean SRD distance of the swap's tuples
  std::printf("[ measured ] mean SRD distance per tuple: searched %.4f, hands swapped %.4f\n", given.cost, r.cost);

  auto refused = [&](std::vector<int> assignment) {  // a malformed argument
    const auto [kind, message] = error_of([&] { Matcher(options).match(a, b, assignment); });
    EXPECT_EQ(kind, ErrorKind::kInvalidArgument) << message;
  };
  refused(std::vector<int>(a.num_extreme() + 1, -1));  // wrong size
  std::vector<int> bad = searched.extreme_assignment;
  bad[0] = b.num_extreme();  // out of range
  refused(bad);
  bad = searched.extreme_assignment;
  bad[1] = bad[0];  // not injective
  refused(bad);
  bad = std::vector<int>(a.num_extreme(), -1);
  for (int i = 0; i < 3; ++i) bad[i] = searched.extreme_assignment[i];  // 3 points
  refused(bad);
}

TEST(Matcher, RefusesFeaturesOfDifferentParameters) {
  FeatureOptions other;
  other.srd.bins = 8;
  const ShapeFeatures f = compute_features(prepare_mesh(humanoid().mesh), other);
  // Valid features the match cannot run on: a failed precondition, as a dense map of features
  // without dense data is.
  const auto [kind, message] = error_of([&] { Matcher().match(rest().features, f); });
  EXPECT_EQ(kind, ErrorKind::kFailedPrecondition) << message;
  EXPECT_NE(message.find("different parameters"), std::string::npos) << message;
  ShapeFeatures sparse_only = rest().features;
  sparse_only.drop_dense_data();
  EXPECT_EQ(error_of([&] { Matcher(MatchOptions{.dense = true}).match(rest().features, sparse_only); }).first,
            ErrorKind::kFailedPrecondition);
}

// MatchOptions::validate, which the Matcher's constructor calls: one specific kInvalidArgument
// per bad field, naming it.
TEST(Matcher, OptionsValidateNamesEachBadField) {
  EXPECT_NO_THROW(MatchOptions{}.validate());
  EXPECT_NO_THROW(PartialAssignmentOptions{}.validate());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<std::pair<MatchOptions, std::string>> bad = {
      {{.method = static_cast<MatchMethod>(7)}, "method"},
      {{.metric = static_cast<SrdMetric>(7)}, "metric"},
      {{.chirality = static_cast<Chirality>(7)}, "chirality"},
      {{.tuples = static_cast<TupleSet>(7)}, "tuples"},
      {{.degenerate_gap = -0.01}, "degenerate_gap"},
      {{.degenerate_gap = nan}, "degenerate_gap"},
      {{.dense_landmarks = 0}, "dense_landmarks"},
      {{.max_exhaustive_points = 3}, "max_exhaustive_points"},
      {{.max_exhaustive_points = kMaxExhaustivePoints + 1}, "max_exhaustive_points"},
      {{.partial = {.distortion_weight = -1}}, "distortion_weight"},
      {{.partial = {.unmatched_cost = nan}}, "unmatched_cost"},
      {{.partial = {.hks_weight = -0.5}}, "hks_weight"},
      {{.partial = {.max_points = 3}}, "max_points"},
      {{.partial = {.max_points = kMaxPartialPoints + 1}}, "max_points"},
  };
  for (const auto& [options, field] : bad) {
    const auto [kind, message] = error_of([&o = options] { return Matcher(o).options(); });  // clang 14: no binding captures
    EXPECT_EQ(kind, ErrorKind::kInvalidArgument) << field << ": " << message;
    EXPECT_NE(message.find(field), std::string::npos) << field << ": " << message;
  }
}

TEST(Matcher, CyclicTuplesFollowTheCanonicalOrder) {
  const auto t = cyclic_tuples(5);
  ASSERT_EQ(t.size(), 5u);
  EXPECT_EQ(t[0], (std::array<int, 4>{0, 1, 2, 3}));
  EXPECT_EQ(t[4], (std::array<int, 4>{4, 0, 1, 2}));
  EXPECT_TRUE(cyclic_tuples(3).empty());
}

// TupleSet::kAll: every 4-subset with its three pair partitions, each histogram once.
TEST(Matcher, AllTuplesCoverEverySubsetAndPartitionOnce) {
  const auto all = tuple_set(5, TupleSet::kAll);
  ASSERT_EQ(all.size(), 15u);  // C(5, 4) · 3
  // A field is a partition of the subset into two pairs, named by the partner of its lowest
  // point; a tuple's histogram is a pair of distinct partitions (field 1, field 2).
  std::set<std::array<int, 4>> histograms;  // (subset's missing point, lowest, partner 1, partner 2)
  for (const auto& t : all) {
    auto partner_of_lowest = [](int a, int b, int c, int d) {
      const int low = std::min({a, b, c, d});
      return low == a ? b : low == b ? a : low == c ? d : c;
    };
    const int p1 = partner_of_lowest(t[0], t[1], t[2], t[3]), p2 = partner_of_lowest(t[0], t[2], t[1], t[3]);
    EXPECT_NE(p1, p2);
    const int missing = 10 - (t[0] + t[1] + t[2] + t[3]);
    histograms.insert({missing, std::min({t[0], t[1], t[2], t[3]}), std::min(p1, p2), std::max(p1, p2)});
  }
  EXPECT_EQ(histograms.size(), 15u);  // each (subset, partition pair) once
  EXPECT_EQ(tuple_set(5, TupleSet::kCyclic), cyclic_tuples(5));
  EXPECT_TRUE(tuple_set(3, TupleSet::kAll).empty());
  EXPECT_EQ(parse_tuple_set("all"), TupleSet::kAll);
  EXPECT_THROW(parse_tuple_set("some"), Error);
  // On a re-posed copy the identity of the tips still scores below their left/right flip.
  const Shape posed = shape(humanoid({3, testing::bent_pose()}));
  MatchOptions options;
  options.tuples = TupleSet::kAll;
  const MatchResult r = Matcher(options).match(rest().features, posed.features);
  for (const auto& [from, to] : landmark_map(rest(), posed, r)) EXPECT_EQ(from, to);
  EXPECT_NEAR(srd_assignment_cost(rest().features.tuple_srds, rest().features.tuple_srds, {0, 1, 2, 3, 4},
                                  SrdMetric::kL1, Chirality::kSame, nullptr, TupleSet::kAll), 0, 1e-12);
}

}  // namespace
}  // namespace srd
