// The handedness decision of a chirality kAny match (MatchResult: chosen_candidate().mirrored and
// chirality_margin; docs/design.md §4.1, docs/chirality.md): exact mirrors, the generated chiral
// humanoid in poses and mirrors, and SHREC'07 hands (skipped without the data).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/handedness.hpp"
#include "core/matcher.hpp"
#include "core/mesh_io.hpp"
#include "core/protrusion_frame.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"

namespace srd {
namespace {

MatchOptions any(double distortion_weight = MatchOptions{}.chirality_distortion_weight,
                 double hks_weight = MatchOptions{}.chirality_hks_weight) {
  MatchOptions o;
  o.chirality = Chirality::kAny;
  o.chirality_distortion_weight = distortion_weight;
  o.chirality_hks_weight = hks_weight;
  return o;
}

// The chiral humanoid (left arm 1.3× the right, subdivision 2) in pose n, or its mirror:
// chirality_pose of client/eval/chirality.cpp.
ShapeFeatures chiral_humanoid(int n, bool mirror) {
  HumanoidPose pose;
  if (n > 0) {
    auto bend = [&](int joint) { return 0.6 * std::sin(1.7 * n + 0.9 * joint + 0.3); };
    pose = {bend(0), bend(1), bend(2), bend(3), bend(4), bend(5), bend(6), bend(7), 0.2 * bend(8)};
  }
  Humanoid h = humanoid({.subdivisions = 2, .pose = pose, .left_arm_scale = 1.3});
  if (mirror) h = mirrored(h);
  return compute_features(prepare_mesh(h.mesh));
}

// Every ordered pair of four poses and their mirrors: decided by handedness, the margin in [0, 1].
// With the SRD alone (both weights 0) this set is decided at chance (docs/chirality.md: 0.495 over
// 380 pairs of ten poses): a mirror is as near to a pose with left and right exchanged.
TEST(Chirality, GeneratedHumanoidsAreDecidedByHandedness) {
  std::vector<ShapeFeatures> shapes;
  std::vector<bool> mirror;
  for (int n = 0; n < 4; ++n)
    for (bool m : {false, true}) shapes.push_back(chiral_humanoid(n, m)), mirror.push_back(m);
  const Matcher matcher(any()), srd_alone(any(0, 0));
  int right = 0, right_srd_alone = 0, pairs = 0;
  double min_margin = 1;
  for (size_t a = 0; a < shapes.size(); ++a)
    for (size_t b = 0; b < shapes.size(); ++b) {
      if (a == b) continue;
      const MatchResult r = matcher.match(shapes[a], shapes[b]);
      ++pairs;
      const bool truth = mirror[a] != mirror[b];
      EXPECT_EQ(r.chosen_candidate().mirrored, truth) << a << " -> " << b;
      right += r.chosen_candidate().mirrored == truth;
      ASSERT_TRUE(std::isfinite(r.chirality_margin));
      EXPECT_GE(r.chirality_margin, 0.0);
      EXPECT_LE(r.chirality_margin, 1.0);
      min_margin = std::min(min_margin, r.chirality_margin);
      right_srd_alone += srd_alone.match(shapes[a], shapes[b]).chosen_candidate().mirrored == truth;
    }
  std::printf("%d of %d pairs decided right (SRD alone: %d), smallest margin %.3f\n", right, pairs, right_srd_alone,
              min_margin);
  EXPECT_LT(right_srd_alone, pairs);  // what the weights fix
}

// An exact mirror (x → −x, faces reversed) is always decided mirrored, with a margin near 1: the
// identity assignment's mirrored comparison is exact. Other chiralities leave the margin NaN.
TEST(Chirality, ExactMirrorIsDecidedMirrored) {
  for (int n : {0, 2}) {
    const ShapeFeatures a = chiral_humanoid(n, false), b = chiral_humanoid(n, true);
    for (const auto& [s, t] : {std::pair{&a, &b}, std::pair{&b, &a}}) {
      const MatchResult r = Matcher(any()).match(*s, *t);
      EXPECT_TRUE(r.chosen_candidate().mirrored);
      EXPECT_GT(r.chirality_margin, 0.9);
    }
    EXPECT_TRUE(std::isnan(Matcher().match(a, b).chirality_margin));
    const MatchResult copy = Matcher(any()).match(a, a);
    EXPECT_FALSE(copy.chosen_candidate().mirrored);
    EXPECT_GT(copy.chirality_margin, 0.9);
  }
}

std::string hand_path(int mesh) { return std::string(SRD_DATA_DIR) + "/shrec07/meshes/" + std::to_string(mesh) + ".off"; }

ShapeFeatures hand(int mesh, bool mirror) {
  Mesh m = read_mesh(hand_path(mesh));
  if (mirror) m = mirrored(m);
  return compute_features(prepare_mesh(m));
}

TEST(Chirality, ShrecHandAgainstItsExactMirror) {
  if (!std::filesystem::exists(hand_path(181))) GTEST_SKIP() << "no SHREC'07 data at " << hand_path(181);
  const ShapeFeatures h = hand(181, false), m = hand(181, true);
  const MatchResult r = Matcher(any()).match(h, m);
  EXPECT_TRUE(r.chosen_candidate().mirrored);
  std::printf("181 -> its mirror: margin %.3f\n", r.chirality_margin);
  EXPECT_GT(r.chirality_margin, 0.5);
}

// Hands 182 and 188 have the same handedness (their junction frames, client/eval/evaluation.hpp's
// hand_handedness: −0.78 and −0.90). The SRD alone decided them mirrored: the thumb/little-finger
// exchange under the mirrored comparison costs about as little as the truth. The distortion and
// HKS terms decide them right (measured margin 0.118; srd eval chirality, in-sample).
TEST(Chirality, ShrecHandPairTheSrdAloneGotWrong) {
  if (!std::filesystem::exists(hand_path(182))) GTEST_SKIP() << "no SHREC'07 data at " << hand_path(182);
  const ShapeFeatures a = hand(182, false), b = hand(188, false);
  const MatchResult before = Matcher(any(0, 0)).match(a, b);
  const MatchResult now = Matcher(any()).match(a, b);
  std::printf("182 -> 188: SRD alone mirrored=%d margin %.3f; now mirrored=%d margin %.3f\n",
              before.chosen_candidate().mirrored, before.chirality_margin, now.chosen_candidate().mirrored,
              now.chirality_margin);
  EXPECT_TRUE(before.chosen_candidate().mirrored);
  EXPECT_FALSE(now.chosen_candidate().mirrored);
  EXPECT_GT(now.chirality_margin, 0.05);
  // And the mirror of 188 is decided mirrored.
  EXPECT_TRUE(Matcher(any()).match(a, hand(188, true)).chosen_candidate().mirrored);
}

// Hands 185 and 189 have opposite handedness (junction frames +0.96 and −0.90, in-sample). The
// SRD score decides them same-handed with a margin of 0.012: with the true assignment of the tips
// the same and the mirrored comparisons cost alike, the palm-back near-symmetry of a thin hand.
// The protrusion frame (core/protrusion_frame.hpp) decides them mirrored, ρ = −1.
TEST(Chirality, ShrecHandPairTheProtrusionFrameDecides) {
  if (!std::filesystem::exists(hand_path(185))) GTEST_SKIP() << "no SHREC'07 data at " << hand_path(185);
  const ShapeFeatures a = hand(185, false), b = hand(189, false);
  MatchOptions srd_score = any();
  srd_score.chirality_frame_margin = 0;
  const MatchResult before = Matcher(srd_score).match(a, b);
  const MatchResult now = Matcher(any()).match(a, b);
  std::printf("185 -> 189: SRD score mirrored=%d margin %.3f; now mirrored=%d, frame %.3f\n",
              before.chosen_candidate().mirrored, before.chirality_margin, now.chosen_candidate().mirrored,
              now.chirality_frame);
  EXPECT_FALSE(before.chosen_candidate().mirrored);
  EXPECT_TRUE(std::isnan(before.chirality_frame));
  EXPECT_LT(before.chirality_margin, MatchOptions{}.chirality_frame_margin);
  EXPECT_TRUE(now.chosen_candidate().mirrored);
  EXPECT_LT(now.chirality_frame, -0.5);
  EXPECT_DOUBLE_EQ(now.chirality_margin, before.chirality_margin);  // the margin stays the SRD score's
  // And 189's own mirror, which has 185's handedness, is decided same-handed.
  EXPECT_FALSE(Matcher(any()).match(a, hand(189, true)).chosen_candidate().mirrored);
}

// Hands 183 and 184 have the same handedness (junction frames +0.82 and +0.81, in-sample). 183 has
// a seventh extreme (a second wrist point). The SRD score's margin is 0.001, so the protrusion
// frame decides; on the match's own assignment, which puts two of the tips on the wrong fingers,
// ρ = −0.97 (mirrored: wrong). Read on the best assignment that keeps or reverses the extremes'
// cyclic order around the palm (docs/design.md §4.6) ρ = +0.99: same-handed, right. The match's
// assignment, margin and maps do not change; only the decision does.
TEST(Chirality, ShrecHandPairTheCyclicOrderDecides) {
  if (!std::filesystem::exists(hand_path(183))) GTEST_SKIP() << "no SHREC'07 data at " << hand_path(183);
  const ShapeFeatures a = hand(183, false), b = hand(184, false), b_mirror = hand(184, true);
  ASSERT_EQ(a.num_extreme(), 7);
  ASSERT_EQ(b.num_extreme(), 6);
  MatchOptions own = any();
  own.chirality_frame_cyclic = false;
  const MatchResult before = Matcher(own).match(a, b);
  const MatchResult now = Matcher(any()).match(a, b);
  std::printf("183 -> 184: frame on the match's assignment %.3f (mirrored=%d), on the cyclic-order one %.3f "
              "(mirrored=%d), margin %.4f\n",
              before.chirality_frame, before.chosen_candidate().mirrored, now.chirality_frame,
              now.chosen_candidate().mirrored, now.chirality_margin);
  EXPECT_LT(now.chirality_margin, MatchOptions{}.chirality_frame_margin);
  EXPECT_TRUE(before.chosen_candidate().mirrored);
  EXPECT_LT(before.chirality_frame, -0.5);
  EXPECT_FALSE(now.chosen_candidate().mirrored);
  EXPECT_GT(now.chirality_frame, 0.5);
  EXPECT_EQ(before.chirality_frame_assignment, before.extreme_assignment);
  EXPECT_NE(now.chirality_frame_assignment, now.extreme_assignment);
  // Everything but the decision is the match's: bit for bit.
  EXPECT_EQ(now.extreme_assignment, before.extreme_assignment);
  EXPECT_EQ(now.sparse, before.sparse);
  EXPECT_EQ(now.cost, before.cost);
  EXPECT_EQ(now.chirality_margin, before.chirality_margin);
  EXPECT_EQ(now.chosen, before.chosen);
  // 184's mirror has the other handedness: decided mirrored, by the same frame reversed.
  const MatchResult mirror = Matcher(any()).match(a, b_mirror);
  EXPECT_TRUE(mirror.chosen_candidate().mirrored);
  EXPECT_LT(mirror.chirality_frame, -0.5);
  // Matcher::decide, what Retrieve runs, decides the same.
  const MatchDecision d = Matcher(any()).decide(a, b);
  EXPECT_EQ(d.mirrored, now.chosen_candidate().mirrored);
  EXPECT_EQ(d.chirality_frame, now.chirality_frame);
}

// Retrieve with `same` (core/handedness.hpp): hand 186m has 188's handedness (junction frames
// −0.86 and −0.90, both in-sample; 186m is 186's exact mirror) but the rerank decides it mirrored,
// by a margin of 0.026 (one of the two in-sample pairs still wrong, docs/chirality.md); 188's exact
// mirror is decided mirrored by a margin of 1. Ordered by similarity, the rest would put the
// mirror (similarity 0) above 186m, so 188's own mirror would rank above a same-handed hand; least
// surely decided first, 186m comes before it. (Until the cyclic-order frame, docs/design.md §4.6,
// this test used 183 and 184, which are now decided right.)
TEST(Chirality, ShrecHandsOwnMirrorRanksBelowASameHandedHandDecidedWrong) {
  if (!std::filesystem::exists(hand_path(188))) GTEST_SKIP() << "no SHREC'07 data at " << hand_path(188);
  const ShapeFeatures query = hand(188, false), own_mirror = hand(188, true), same_handed = hand(186, true);
  const std::vector<RerankScore> s = rerank(query, {&own_mirror, &same_handed}, MatchOptions{}.chirality_distortion_weight);
  std::printf("188 -> 188m: mirrored=%d margin %.4f score %.4f; 188 -> 186m: mirrored=%d margin %.4f score %.4f\n",
              s[0].mirrored, s[0].chirality_margin, s[0].score, s[1].mirrored, s[1].chirality_margin, s[1].score);
  ASSERT_TRUE(s[0].mirrored);
  ASSERT_TRUE(s[1].mirrored);  // the wrong decision this test is about
  EXPECT_GT(s[0].chirality_margin, 0.99);
  EXPECT_LT(s[1].chirality_margin, 0.05);
  EXPECT_LT(s[0].score, s[1].score);  // the mirror is the more similar
  const std::vector<bool> mirrored = {s[0].mirrored, s[1].mirrored};
  const std::vector<double> score = {s[0].score, s[1].score};
  EXPECT_EQ(handedness_order(mirrored, score, {s[0].chirality_margin, s[1].chirality_margin}, Chirality::kSame),
            (std::vector<int>{1, 0}));
  // The rule before (the rest by similarity, as equal margins give): the own mirror first.
  EXPECT_EQ(handedness_order(mirrored, score, {0.5, 0.5}, Chirality::kSame), (std::vector<int>{0, 1}));
}

// The cyclic order of a shape's extremes around its frame: an exact mirror reverses it. Matched
// with itself, the identity is one of the m rotations (keeps the order); with its exact mirror,
// one of the m reflections. Without sparse positions there is no order.
TEST(Chirality, CyclicOrderOfAnExactMirrorIsReversed) {
  for (int n : {0, 3}) {
    const ShapeFeatures a = chiral_humanoid(n, false), b = chiral_humanoid(n, true);
    const int m = a.num_extreme();
    ASSERT_EQ(b.num_extreme(), m);
    std::vector<int> cycle = protrusion_cycle(a, 0.375);
    ASSERT_EQ(static_cast<int>(cycle.size()), m);
    std::vector<int> sorted = cycle;
    std::sort(sorted.begin(), sorted.end());
    for (int i = 0; i < m; ++i) EXPECT_EQ(sorted[i], i);  // every extreme once
    std::vector<int> identity(m);
    for (int i = 0; i < m; ++i) identity[i] = i;
    for (const auto& [target, reverses] : {std::pair{&a, false}, std::pair{&b, true}}) {
      const std::vector<CyclicAssignment> all = cyclic_order_assignments(a, *target, identity, 0.375);
      ASSERT_EQ(static_cast<int>(all.size()), 2 * m);
      int found = 0;
      for (const CyclicAssignment& c : all) {
        if (c.assignment != identity) continue;
        ++found;
        EXPECT_EQ(c.reverses, reverses) << n;
        // The frame on it says the same: ρ < 0 against the mirror, > 0 against itself.
        EXPECT_EQ(protrusion_frame_agreement(a, *target, c.assignment, 0.375) < 0, reverses) << n;
      }
      EXPECT_EQ(found, 1) << n;
    }
    ShapeFeatures old = b;
    old.sparse_positions.resize(0, 3);
    EXPECT_TRUE(protrusion_cycle(old, 0.375).empty());
    EXPECT_TRUE(cyclic_order_assignments(a, old, identity, 0.375).empty());
    std::vector<int> two(m, -1);
    two[0] = 0, two[1] = 1;
    EXPECT_TRUE(cyclic_order_assignments(a, b, two, 0.375).empty());  // 2 paired: no order
    std::vector<int> four = identity;
    four[0] = -1;  // the pairs of the others only: 2 (m − 1)
    EXPECT_EQ(static_cast<int>(cyclic_order_assignments(a, b, four, 0.375).size()), 2 * (m - 1));
  }
}

// The frame of a shape against its exact mirror reverses every turn (ρ = −1) and against itself
// keeps every one (+1), whatever the pose; without sparse positions (features stored before them)
// there is no test.
TEST(Chirality, ProtrusionFrameOfAnExactMirrorIsReversed) {
  for (int n : {0, 3}) {
    const ShapeFeatures a = chiral_humanoid(n, false), b = chiral_humanoid(n, true);
    ASSERT_EQ(a.sparse_positions.rows(), static_cast<Eigen::Index>(a.sparse.size()));
    ASSERT_EQ(a.num_extreme(), b.num_extreme());
    std::vector<int> identity(a.num_extreme());
    for (int i = 0; i < a.num_extreme(); ++i) identity[i] = i;
    EXPECT_NEAR(protrusion_frame_agreement(a, a, identity, 0.375), 1.0, 1e-12);
    EXPECT_NEAR(protrusion_frame_agreement(a, b, identity, 0.375), -1.0, 1e-9);
    ShapeFeatures old = b;
    old.sparse_positions.resize(0, 3);
    EXPECT_TRUE(std::isnan(protrusion_frame_agreement(a, old, identity, 0.375)));
    std::vector<int> two(a.num_extreme(), -1);
    two[0] = 0, two[1] = 1;
    EXPECT_TRUE(std::isnan(protrusion_frame_agreement(a, b, two, 0.375)));  // 2 assigned
  }
}

TEST(Chirality, OptionsRefuseABadChiralityWeight) {
  MatchOptions frame_margin = any(), frame_base = any();
  frame_margin.chirality_frame_margin = 1.5, frame_base.chirality_frame_base = 0;
  for (const auto& [options, field] : {std::pair{frame_margin, "chirality_frame_margin"},
                                       std::pair{frame_base, "chirality_frame_base"}}) {
    try {
      Matcher{options};
      ADD_FAILURE() << field << " was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
  for (const auto& [distortion, hks, field] : {std::tuple{-0.1, 0.5, "chirality_distortion_weight"},
                                               std::tuple{0.2, std::nan(""), "chirality_hks_weight"}}) {
    try {
      Matcher(any(distortion, hks));
      ADD_FAILURE() << field << " was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
}

// Not a speed assertion (speed is measured in benchmarks): the latency of a chirality kAny match
// beside a kSame one, whose code path the decision does not touch, printed for docs/chirality.md.
TEST(Chirality, PrintsTheLatencyOfAnAnyMatchBesideASameMatch) {
  const ShapeFeatures a = chiral_humanoid(0, false), b = chiral_humanoid(3, true);
  auto mean_ms = [&](const MatchOptions& o) {
    const Matcher m(o);
    double total = 0;
    for (int i = 0; i < 40; ++i) total += m.match(a, b).timings_ms.at("total");
    return total / 40;
  };
  const double same = mean_ms(MatchOptions{}), any_srd_alone = mean_ms(any(0, 0)), any_now = mean_ms(any());
  std::printf("mean match ms (humanoid, 5 extremes): same %.3f, any SRD alone %.3f, any %.3f\n", same, any_srd_alone,
              any_now);
  EXPECT_GT(same, 0.0);
  // On a hand pair whose margin is small, the protrusion frame runs (185 -> 189, margin 0.012).
  if (!std::filesystem::exists(hand_path(185))) return;
  const ShapeFeatures h = hand(185, false), g = hand(189, false);
  auto hand_ms = [&](const MatchOptions& o) {
    const Matcher m(o);
    double total = 0;
    for (int i = 0; i < 40; ++i) total += m.match(h, g).timings_ms.at("total");
    return total / 40;
  };
  MatchOptions frame_off = any(), frame_own = any();
  frame_off.chirality_frame_margin = 0;
  frame_own.chirality_frame_cyclic = false;
  const double off = hand_ms(frame_off), own = hand_ms(frame_own), on = hand_ms(any()), off_again = hand_ms(frame_off);
  std::printf("mean match ms (hands 185 -> 189): any without the frame %.3f, the frame on the match's assignment %.3f, "
              "on the cyclic-order one (now) %.3f, without again %.3f\n",
              off, own, on, off_again);
  // 183 (7 extremes) -> 184 (6): 84 cyclic-order assignments to score.
  const ShapeFeatures h7 = hand(183, false), h6 = hand(184, false);
  auto pair_ms = [&](const MatchOptions& o) {
    const Matcher m(o);
    double total = 0;
    for (int i = 0; i < 40; ++i) total += m.match(h7, h6).timings_ms.at("total");
    return total / 40;
  };
  const double own7 = pair_ms(frame_own), on7 = pair_ms(any()), own7_again = pair_ms(frame_own);
  std::printf("mean match ms (hands 183 -> 184): the frame on the match's assignment %.3f, on the cyclic-order one "
              "(now) %.3f, on the match's again %.3f\n",
              own7, on7, own7_again);
  // Matcher::decide, what Retrieve's rerank runs per candidate: the same stages up to the decision.
  auto decide_ms = [&](const MatchOptions& o, const ShapeFeatures& s, const ShapeFeatures& t) {
    const Matcher m(o);
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < 40; ++i) m.decide(s, t);
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() / 40;
  };
  std::printf("mean decide ms: 185 -> 189 on the match's assignment %.3f, cyclic %.3f, match's again %.3f; "
              "183 -> 184 %.3f, %.3f, %.3f\n",
              decide_ms(frame_own, h, g), decide_ms(any(), h, g), decide_ms(frame_own, h, g),
              decide_ms(frame_own, h7, h6), decide_ms(any(), h7, h6), decide_ms(frame_own, h7, h6));
}
}  // namespace
}  // namespace srd
