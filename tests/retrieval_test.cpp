// core/retrieval.hpp: the retrieval vector (size, invariance to a reflection, poses nearer than
// other shapes), its distance, the query expansion, the fused score, the ShapeDNA baselines, and
// the rerank: one kAny match of the matcher per candidate.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

ShapeFeatures features_of(const Mesh& mesh) {
  FeatureOptions options;
  options.dense_data = false;
  return compute_features(prepare_mesh(mesh), options);
}

struct Shapes {
  ShapeFeatures rest, posed, mirror, sphere, torus;
};
const Shapes& shapes() {
  static const Shapes s{features_of(humanoid({.subdivisions = 2, .pose = {}}).mesh),
                        features_of(humanoid({.subdivisions = 2, .pose = testing::bent_pose()}).mesh),
                        features_of(mirrored(humanoid({.subdivisions = 2, .pose = testing::bent_pose()})).mesh),
                        features_of(icosphere(3)), features_of(torus(48, 16, 1.0, 0.35))};
  return s;
}

TEST(RetrievalVector, HasItsParametersSize) {
  const ShapeFeatures& f = shapes().rest;
  EXPECT_EQ(static_cast<int>(retrieval_vector(f).size()), retrieval_vector_size(f.parameters));
  EXPECT_EQ(retrieval_vector_size(f.parameters), 19 + 12 + kGeodesicHistogramBins + kKernelSpectrumSize + kHksQuantiles);  // the defaults
  EXPECT_EQ(retrieval_vector(shapes().sphere).size(), retrieval_vector(f).size());    // fewer extremes: padded
}

TEST(RetrievalVector, PoseNearerThanOtherShapesAndBlindToReflection) {
  const Shapes& s = shapes();
  const std::vector<float> rest = retrieval_vector(s.rest), posed = retrieval_vector(s.posed),
                           mirror = retrieval_vector(s.mirror), sphere = retrieval_vector(s.sphere),
                           torus = retrieval_vector(s.torus);
  const double pose = retrieval_distance(rest, posed);
  std::printf("rest-posed %.4f, posed-mirror %.2e, rest-sphere %.3f, rest-torus %.3f\n", pose,
              retrieval_distance(posed, mirror), retrieval_distance(rest, sphere), retrieval_distance(rest, torus));
  EXPECT_LT(pose, 0.5 * retrieval_distance(rest, sphere));
  EXPECT_LT(pose, 0.5 * retrieval_distance(rest, torus));
  // A reflection changes neither the spectrum, nor the HKS, nor the geodesics: chirality is the
  // rerank's.
  EXPECT_LT(retrieval_distance(posed, mirror), 1e-3 * pose);
}

// The two parts after the geodesic histogram, on features small enough to compute by hand: three
// sparse points at geodesic distances 1, 1, 2 (median 1), HKS 1, e, e².
TEST(RetrievalVector, KernelSpectrumAndHksQuantilesOfAKnownSet) {
  ShapeFeatures f;
  f.parameters = feature_parameters(FeatureOptions{});  // 20 eigenpairs, 12 extreme points
  f.eigenvalues = Eigen::VectorXd::LinSpaced(f.parameters.num_eigenpairs, 0, 19);
  f.sparse_hks = Eigen::Vector3d(1, std::exp(1.0), std::exp(2.0));
  f.sparse_distances.resize(3, 3);
  f.sparse_distances << 0, 1, 2, 1, 0, 1, 2, 1, 0;
  RetrievalVectorWeights only;  // the two parts at weight 1, the others 0
  only.shape_dna = only.hks = only.geodesic_histogram = 0;
  only.kernel_spectrum = only.hks_quantiles = 1;
  const std::vector<float> v = retrieval_vector(f, only);
  ASSERT_EQ(static_cast<int>(v.size()), retrieval_vector_size(f.parameters));
  const int spectrum = 19 + f.parameters.max_extreme_points + kGeodesicHistogramBins;
  // The affinity [[1, a, b], [a, 1, a], [b, a, 1]], a = e⁻¹, b = e⁻⁴: eigenvalues 1 − b and
  // (2 + b ± √(b² + 8a²)) / 2 (the symmetric and antisymmetric vectors), over n = 3, as logs,
  // descending, then the floor 1e-9; scaled by the median distance of SHREC'07 meshes 1-10 (2.523).
  const double a = std::exp(-1.0), b = std::exp(-4.0), root = std::sqrt(b * b + 8 * a * a);
  const double mu[3] = {(2 + b + root) / 2, 1 - b, (2 + b - root) / 2};
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(v[spectrum + i], std::log(mu[i] / 3) / 2.523, 1e-6) << i;
  for (int i = 3; i < kKernelSpectrumSize; ++i) EXPECT_NEAR(v[spectrum + i], std::log(1e-9) / 2.523, 1e-5) << i;
  // log HKS 0, 1, 2 at the levels (j + ½) / 16: 2 (j + ½) / 16 by linear interpolation, scaled by 3.557.
  for (int j = 0; j < kHksQuantiles; ++j)
    EXPECT_NEAR(v[spectrum + kKernelSpectrumSize + j], 2 * (j + 0.5) / 16 / 3.557, 1e-6) << j;
  // The parts left out are zero, whatever the features.
  for (int i = 0; i < spectrum; ++i) EXPECT_EQ(v[i], 0.f) << i;
}

TEST(RetrievalVector, RefusesFeaturesOfOtherSizes) {
  ShapeFeatures f = shapes().rest;
  f.eigenvalues.conservativeResize(10);
  EXPECT_THROW(retrieval_vector(f), Error);
}

TEST(RetrievalDistance, IsL1AndChecksSizes) {
  EXPECT_DOUBLE_EQ(retrieval_distance({1.f, 2.f, 3.f}, {0.f, 4.f, 3.f}), 3.0);
  EXPECT_EQ(retrieval_distance({1.f, 2.f}, {1.f, 2.f}), 0.0);
  EXPECT_THROW(retrieval_distance({1.f}, {1.f, 2.f}), Error);
}

TEST(ExpandedDistances, AreTheMeanOverQueryAndNeighbours) {
  const std::vector<double> e = expanded_distances({1, 4}, {{3, 0}, {2, 2}});
  EXPECT_DOUBLE_EQ(e[0], 2.0);
  EXPECT_DOUBLE_EQ(e[1], 2.0);
  EXPECT_EQ(expanded_distances({1, 4}, {}), (std::vector<double>{1, 4}));
  EXPECT_THROW(expanded_distances({1, 4}, {{1}}), Error);
}

// A collection in clusters, as stored shapes are (poses of one body): 60 centres, 40 members each
// within ±0.02 of theirs, 73 floats, and every 7th member a copy of another (exact ties).
std::vector<std::vector<float>> clustered_collection(std::mt19937& rng) {
  std::uniform_real_distribution<float> centre(0.f, 1.f), spread(-0.02f, 0.02f);
  std::vector<std::vector<float>> out;
  for (int c = 0; c < 60; ++c) {
    std::vector<float> mid(73);
    for (float& x : mid) x = centre(rng);
    for (int m = 0; m < 40; ++m) {
      std::vector<float> v = mid;
      for (float& x : v) x += spread(rng);
      out.push_back(m % 7 == 6 ? out[out.size() - 3] : v);
    }
  }
  return out;
}

// expanded_prefix against expanding every candidate: the same values on its prefix, and every
// candidate it leaves out strictly farther than the count-th nearest, for the query's own
// neighbours (srd-server) and for given ones (srd-router's expansion_vectors).
TEST(ExpandedPrefix, HoldsTheNearestByExpandedDistanceAndLeavesOutOnlyFartherOnes) {
  std::mt19937 rng(7);
  const std::vector<std::vector<float>> collection = clustered_collection(rng);
  const int n = static_cast<int>(collection.size());
  for (int q : {0, 123, 1999}) {
    const std::vector<float>& query = collection[q];
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::vector<double> by_index(n);
    for (int x = 0; x < n; ++x) by_index[x] = retrieval_distance(query, collection[x]);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return by_index[a] < by_index[b]; });
    std::vector<double> raw;
    std::vector<const std::vector<float>*> vectors;
    for (int x : order) raw.push_back(by_index[x]), vectors.push_back(&collection[x]);
    const std::vector<const std::vector<float>*> own = {vectors[0], vectors[1], vectors[2]};
    const std::vector<const std::vector<float>*> given = {&collection[(q + 500) % n], &collection[(q + 1000) % n]};
    for (const auto* neighbours : {&own, &given}) {
      std::vector<double> neighbour_raw;
      std::vector<std::vector<double>> rows;
      for (const std::vector<float>* v : *neighbours) {
        neighbour_raw.push_back(retrieval_distance(query, *v));
        rows.emplace_back();
        for (const std::vector<float>* x : vectors) rows.back().push_back(retrieval_distance(*v, *x));
      }
      const std::vector<double> all = expanded_distances(raw, rows);
      for (int count : {1, 11, 41, 300}) {
        const std::vector<double> prefix = expanded_prefix(raw, vectors, *neighbours, neighbour_raw, count);
        ASSERT_GE(prefix.size(), static_cast<size_t>(count));
        ASSERT_LE(prefix.size(), all.size());
        for (size_t x = 0; x < prefix.size(); ++x) ASSERT_EQ(prefix[x], all[x]) << x;  // bit for bit
        std::vector<double> sorted = prefix;
        std::sort(sorted.begin(), sorted.end());
        for (size_t x = prefix.size(); x < all.size(); ++x) ASSERT_GT(all[x], sorted[count - 1]) << x;
        std::printf("query %d, %zu neighbours, count %d: %zu of %d expanded\n", q, neighbours->size(), count,
                    prefix.size(), n);
        if (neighbours == &own && count <= 41) {
          EXPECT_LT(prefix.size(), all.size() / 4);  // it prunes
        }
      }
    }
  }
  EXPECT_THROW(expanded_prefix({2, 1}, {&collection[0], &collection[1]}, {}, {}, 1), Error);  // not ascending
  EXPECT_THROW(expanded_prefix({1}, {}, {}, {}, 1), Error);
}

TEST(FusedScore, NeverBelowTheDistance) {
  RerankScore r;
  r.score = 0.7;
  EXPECT_DOUBLE_EQ(fused_score(2.0, r, 0.5), 2.35);
  EXPECT_DOUBLE_EQ(fused_score(2.0, r, 0.0), 2.0);
  r.score = std::numeric_limits<double>::infinity();  // SRD undecided: last, unless the match has no weight
  EXPECT_EQ(fused_score(2.0, r, 1.0), std::numeric_limits<double>::infinity());
  EXPECT_DOUBLE_EQ(fused_score(2.0, r, 0.0), 2.0);
}

// Retrieve's adaptive stop, shared by srd-server and srd-router: k candidates of the wanted
// handedness with a fused score at or below the next candidate's distance.
TEST(RerankDecided, CountsTheWantedHandednessBelowTheNextDistance) {
  const std::vector<bool> mirrored = {false, true, false, true};
  const std::vector<double> fused = {1.0, 1.5, 2.0, 3.5};
  EXPECT_TRUE(rerank_decided(mirrored, fused, 3, Chirality::kAny, 2.0));   // 1, 1.5, 2 ≤ 2
  EXPECT_FALSE(rerank_decided(mirrored, fused, 4, Chirality::kAny, 2.0));  // 3.5 > 2
  EXPECT_TRUE(rerank_decided(mirrored, fused, 4, Chirality::kAny, 3.5));
  EXPECT_TRUE(rerank_decided(mirrored, fused, 2, Chirality::kSame, 2.0));   // the unmirrored 1 and 2
  EXPECT_FALSE(rerank_decided(mirrored, fused, 3, Chirality::kSame, 9.0));  // only two of them
  EXPECT_FALSE(rerank_decided(mirrored, fused, 2, Chirality::kMirror, 3.0));  // 1.5 only; 3.5 > 3
  EXPECT_TRUE(rerank_decided(mirrored, fused, 2, Chirality::kMirror, 3.5));
  EXPECT_TRUE(rerank_decided({}, {}, 0, Chirality::kAny, 0.0));
  EXPECT_THROW(rerank_decided({true}, {}, 1, Chirality::kAny, 0.0), Error);
}

TEST(RerankBatch, MatchesWhatIsStillMissingAndAtLeastOne) {
  const std::vector<bool> mirrored = {false, true, false, true};
  const std::vector<double> fused = {1.0, 1.5, 2.0, 3.5};
  EXPECT_EQ(rerank_batch({}, {}, 10, Chirality::kAny, 0.0, 100), 10);  // none yet: k
  EXPECT_EQ(rerank_batch({}, {}, 10, Chirality::kAny, 0.0, 6), 6);     // at most what is left
  EXPECT_EQ(rerank_missing(mirrored, fused, 10, Chirality::kAny, 2.0), 7);  // 1, 1.5, 2 ≤ 2
  EXPECT_EQ(rerank_batch(mirrored, fused, 10, Chirality::kAny, 2.0, 100), 7);
  EXPECT_EQ(rerank_missing(mirrored, fused, 5, Chirality::kSame, 9.0), 3);    // the unmirrored 1 and 2
  EXPECT_EQ(rerank_missing(mirrored, fused, 2, Chirality::kMirror, 3.0), 1);  // 1.5 only; 3.5 > 3
  EXPECT_EQ(rerank_missing(mirrored, fused, 3, Chirality::kAny, 2.0), 0);     // decided
  EXPECT_EQ(rerank_batch(mirrored, fused, 3, Chirality::kAny, 2.0, 100), 1);  // never 0
  EXPECT_THROW(rerank_batch({true}, {}, 1, Chirality::kAny, 0.0, 1), Error);
}

TEST(ShapeDnaDistance, ZeroForItselfSymmetricAndPoseNearer) {
  const Shapes& s = shapes();
  for (ShapeDna v : {ShapeDna::kLog, ShapeDna::kOverIndex}) {
    EXPECT_EQ(shape_dna_distance(s.rest, s.rest, v), 0.0);
    EXPECT_DOUBLE_EQ(shape_dna_distance(s.rest, s.torus, v), shape_dna_distance(s.torus, s.rest, v));
    EXPECT_LT(shape_dna_distance(s.rest, s.posed, v), shape_dna_distance(s.rest, s.torus, v));
  }
}

TEST(Rerank, ReportsTheMatchAndItsHandedness) {
  const Shapes& s = shapes();
  const std::vector<RerankScore> r = rerank(s.posed, {&s.rest, &s.sphere, &s.mirror}, 2.0);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_TRUE(std::isfinite(r[0].score));
  EXPECT_DOUBLE_EQ(r[0].score, r[0].srd_cost + 2.0 * r[0].distortion);
  EXPECT_GT(r[1].score, r[0].score);  // the sphere is matched worse than the other pose
  EXPECT_FALSE(r[0].mirrored);        // the rest pose has the query's handedness
  EXPECT_TRUE(r[2].mirrored);         // its own exact mirror
  std::printf("margins: rest %.4f, mirror %.4f\n", r[0].chirality_margin, r[2].chirality_margin);
}

// The rerank's handedness is the matcher's kAny decision itself — one match with the options of
// `srd match --chirality any` — and its score that match's cost per tuple and distortion.
TEST(Rerank, IsOneKAnyMatchOfTheMatcher) {
  const Shapes& s = shapes();
  const std::vector<const ShapeFeatures*> candidates = {&s.rest, &s.mirror, &s.sphere, &s.torus};
  const std::vector<RerankScore> r = rerank(s.posed, candidates, 2.0);
  MatchOptions any;
  any.chirality = Chirality::kAny;
  const Matcher matcher(any);
  ASSERT_EQ(r.size(), candidates.size());
  for (size_t i = 0; i < candidates.size(); ++i) {
    const MatchResult m = matcher.match(s.posed, *candidates[i]);
    const int tuples = std::min(s.posed.num_extreme(), candidates[i]->num_extreme());
    EXPECT_EQ(r[i].mirrored, m.chosen_candidate().mirrored) << i;
    EXPECT_EQ(std::isnan(r[i].chirality_margin), std::isnan(m.chirality_margin)) << i;
    if (!std::isnan(m.chirality_margin)) {
      EXPECT_EQ(r[i].chirality_margin, m.chirality_margin) << i;
    }
    EXPECT_EQ(std::isnan(r[i].chirality_frame), std::isnan(m.chirality_frame)) << i;
    if (!std::isnan(m.chirality_frame)) {
      EXPECT_EQ(r[i].chirality_frame, m.chirality_frame) << i;
    }
    EXPECT_EQ(r[i].distortion, m.distortion) << i;
    if (m.srd_decided) {
      EXPECT_EQ(r[i].srd_cost, m.cost / tuples) << i;
    }
    else EXPECT_TRUE(std::isinf(r[i].srd_cost)) << i;
  }
  EXPECT_EQ(rerank_match_options().chirality, Chirality::kAny);
  EXPECT_FALSE(rerank_match_options().dense);
}

// ---- Collection-aware re-ranking on hand-made distance matrices ----

// The distance matrix of points on a line (row and column 0 the query).
Eigen::MatrixXd line_distances(const std::vector<double>& x) {
  const int n = static_cast<int>(x.size());
  Eigen::MatrixXd d(n, n);
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b) d(a, b) = std::abs(x[a] - x[b]);
  return d;
}

TEST(CollectionRerank, KReciprocalPullsInAReciprocalNeighbourAndPushesOutANonReciprocalOne) {
  // The query at 0; A at 1.15 (its own 3 nearest hold the query); B at -1.0, nearer the query
  // than A, but its 3 nearest are its tight cluster C1-C3, so the query is not among them.
  //                     query   A     B     C1    C2    C3
  const Eigen::MatrixXd d = line_distances({0.0, 1.15, -1.0, -1.1, -1.2, -1.3});
  CollectionRerankOptions o{.method = CollectionRerank::kKReciprocal, .k = 3, .k2 = 1, .lambda = 0};
  const std::vector<double> r = collection_rerank(d, o);
  ASSERT_EQ(r.size(), 5u);
  // R(q) = {q, A} and R(A) = {A, q}, weighted exp(−d / the row's largest d) and normalised:
  // V_q = (1, e^{−1.15/1.3}) / Σ, V_A = (e^{−1.15/2.45}, 1) / Σ over (q, A); the Jaccard distance
  // 1 − Σmin / (2 − Σmin). R(B) = {B, C1, C2, C3} shares nothing with R(q): distance 1.
  const double wq = std::exp(-1.15 / 1.3), wa = std::exp(-1.15 / 2.45);
  const double shared = std::min(1 / (1 + wq), wa / (1 + wa)) + std::min(wq / (1 + wq), 1 / (1 + wa));
  EXPECT_NEAR(r[0], 1 - shared / (2 - shared), 1e-12);
  EXPECT_NEAR(r[0], 0.4883, 1e-4);
  EXPECT_DOUBLE_EQ(r[1], 1.0);
  for (int c = 2; c < 5; ++c) EXPECT_DOUBLE_EQ(r[c], 1.0);
  // λ blends the row-scaled original distance back: λ = 1 is the raw order (B before A).
  o.lambda = 1;
  const std::vector<double> raw = collection_rerank(d, o);
  EXPECT_DOUBLE_EQ(raw[1], 1.0 / 1.3);
  EXPECT_DOUBLE_EQ(raw[0], 1.15 / 1.3);
  EXPECT_LT(raw[1], raw[0]);
}

TEST(CollectionRerank, DiffusionOnAPathIsTheClosedForm) {
  // query — x — y on a line at unit steps, k = 1: edges q-x and x-y of equal weight e^-1, so
  // S = [[0, a, 0], [a, 0, a], [0, a, 0]], a = 1/√2, and (I − αS) f = e_q gives
  // f_x = b / (1 − 2b²), f_y = b² / (1 − 2b²), b = αa: the distances 0 and 1 − b.
  const CollectionRerankOptions o{.method = CollectionRerank::kDiffusion, .k = 1, .alpha = 0.5};
  const std::vector<double> r = collection_rerank(line_distances({0, 1, 2}), o);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[1], 1 - 0.5 / std::sqrt(2.0), 1e-12);
}

TEST(CollectionRerank, DiffusionRanksAlongTheManifoldBeforeANearerDisconnectedPair) {
  // A chain from the query (1, 2, 3) and a pair at -2.5, -2.6 nearer the query than the chain's
  // end: with k = 1 the pair is its own component, the chain's end is reached.
  const CollectionRerankOptions o{.method = CollectionRerank::kDiffusion, .k = 1, .alpha = 0.9};
  const std::vector<double> r = collection_rerank(line_distances({0, 1, 2, 3, -2.5, -2.6}), o);
  EXPECT_LT(r[0], r[1]);
  EXPECT_LT(r[1], r[2]);
  EXPECT_LT(r[2], 1.0);
  EXPECT_DOUBLE_EQ(r[3], 1.0);  // f = 0: nothing flows to the pair
  EXPECT_DOUBLE_EQ(r[4], 1.0);
}

TEST(CollectionRerank, ContextualDividesByTheNeighbourhoodsScale) {
  // r_i: the mean distance to i's k = 1 nearest. Query 0 (r 1), x at 1 (r 1), y at 3 in a
  // tight pair with z at 3.1 (r 0.1): y's distance 3 / √0.1 is far above x's 1.
  const CollectionRerankOptions o{.method = CollectionRerank::kContextual, .k = 1};
  const std::vector<double> r = collection_rerank(line_distances({0, 1, 3, 3.1}), o);
  EXPECT_DOUBLE_EQ(r[0], 1.0);
  EXPECT_NEAR(r[1], 3 / std::sqrt(0.1), 1e-12);
  EXPECT_NEAR(r[2], 3.1 / std::sqrt(0.1), 1e-12);
}

TEST(CollectionRerank, NoneIsTheQueryRowAndBadInputIsRefused) {
  const Eigen::MatrixXd d = line_distances({0, 2, 1});
  EXPECT_EQ(collection_rerank(d, {}), (std::vector<double>{2, 1}));
  EXPECT_THROW(collection_rerank(Eigen::MatrixXd::Zero(1, 1), {}), Error);
  EXPECT_THROW(collection_rerank(Eigen::MatrixXd::Zero(3, 2), {}), Error);
  EXPECT_THROW(collection_rerank(d, {.method = CollectionRerank::kDiffusion, .alpha = 1}), Error);
  EXPECT_THROW(collection_rerank(d, {.method = CollectionRerank::kKReciprocal, .k = 0}), Error);
  EXPECT_THROW(collection_rerank(d, {.method = CollectionRerank::kKReciprocal, .lambda = 1.5}), Error);
}

TEST(CollectionRerankedDistances, ReranksThePoolAndKeepsTheRestAfterItInRawOrder) {
  // Candidates as 1-D vectors; the query at 0. Raw order: B (1.0), C1, C2, A (1.15) ... with a
  // pool of 6 the k-reciprocal rerank puts A first; E (5) and F (6) are beyond the pool.
  const std::vector<std::vector<float>> v{{1.15f}, {-1.0f}, {-1.1f}, {-1.2f}, {-1.3f}, {6.0f}, {5.0f}};
  std::vector<double> raw;
  std::vector<const std::vector<float>*> p;
  for (const auto& x : v) raw.push_back(std::abs(x[0])), p.push_back(&x);
  const CollectionRerankOptions o{.method = CollectionRerank::kKReciprocal, .pool = 5, .k = 3, .k2 = 1, .lambda = 0};
  const std::vector<double> d = collection_reranked_distances(raw, p, o);
  ASSERT_EQ(d.size(), 7u);
  std::vector<int> order(7);
  for (int i = 0; i < 7; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return d[a] < d[b]; });
  // A first; the tied Jaccard distances of 1 keep the raw order (one ulp apart); 5 before 6.
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4, 6, 5}));
  EXPECT_LT(d[1], d[2]);
  EXPECT_DOUBLE_EQ(d[6], d[4] + 1 + 5.0);
  // kNone: the raw distances; sizes that differ: refused.
  EXPECT_EQ(collection_reranked_distances(raw, p, {}), raw);
  EXPECT_THROW(collection_reranked_distances({1.0}, p, o), Error);
}

}  // namespace
}  // namespace srd
