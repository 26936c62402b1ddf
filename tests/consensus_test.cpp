#include "core/consensus.hpp"

#include <vector>

#include <gtest/gtest.h>

#include "core/error.hpp"

namespace srd {
namespace {

TEST(Consensus, ComposesThroughTheShapeBetweenAndKeepsTheUnmatched) {
  // s → x: 0→2, 1→0, 2 unmatched, 3→1; x → t: 0→3, 1 unmatched, 2→0.
  EXPECT_EQ(compose_assignments({2, 0, -1, 1}, {3, -1, 0}), (std::vector<int>{0, 3, -1, -1}));
  EXPECT_EQ(assignment_agreement({0, 3, -1, -1}, {0, 1, -1, -1}), 1);  // −1 never agrees
  EXPECT_THROW(compose_assignments({3}, {0, 1, 2}), Error);
}

// Five source points; the truth is the identity and the direct match swapped points 1 and 2.
TEST(Consensus, TheCompositionsOutvoteAFlippedDirectAssignment) {
  const std::vector<int> truth = {0, 1, 2, 3, 4}, swapped = {0, 2, 1, 3, 4};
  // Three compositions right, one flipped like the direct, one partial and right.
  const std::vector<std::vector<int>> compositions = {truth, swapped, truth, truth, {0, 1, 2, -1, -1}};
  const ConsensusResult c = consensus_assignment(swapped, compositions);
  // truth: 3 with the swap (points 0, 3, 4) × 2, 5 × 3, 3 with the partial one = 24; swap: 5 × 2 + 3 × 3 + 1 = 20.
  EXPECT_EQ(c.direct_support, 20);
  EXPECT_EQ(c.support, 24);
  // 24 < 1.35 × 20: the direct assignment stands (support is the best candidate's all the same).
  EXPECT_EQ(c.through, -1);
  EXPECT_EQ(c.assignment, swapped);
  // Without the margin the first composition with the most support wins.
  const ConsensusResult plain = consensus_assignment(swapped, compositions, {.margin = 1.0});
  EXPECT_EQ(plain.through, 0);
  EXPECT_EQ(plain.assignment, truth);
  // With four more right compositions the margin is passed: 44 against 32 (1.375).
  std::vector<std::vector<int>> more = compositions;
  more.insert(more.end(), 4, truth);
  const ConsensusResult clear = consensus_assignment(swapped, more);
  EXPECT_EQ(clear.direct_support, 32);
  EXPECT_EQ(clear.support, 44);
  EXPECT_EQ(clear.through, 0);
  EXPECT_EQ(clear.assignment, truth);
}

// A composition through a shape that lacks some of the points assigns fewer; it votes, but below
// 4 assigned points it cannot be the answer (the SRD needs 4).
TEST(Consensus, CompositionsOfFewerThanFourPointsVoteButDoNotWin) {
  const std::vector<int> direct = {0, 1, 2, 3, 4}, short_one = {1, 0, -1, -1, -1};
  const std::vector<std::vector<int>> four(4, short_one);
  const ConsensusResult c = consensus_assignment(direct, four, {.margin = 1.0});
  EXPECT_EQ(c.through, -1);
  EXPECT_EQ(c.assignment, direct);
  EXPECT_EQ(c.direct_support, 5);
  // Allowed as candidates, they win: 4 × 2 against 5.
  const ConsensusResult allowed = consensus_assignment(direct, four, {.margin = 1.0, .min_assigned = 2});
  EXPECT_EQ(allowed.through, 0);
  EXPECT_EQ(allowed.support, 8);
}

TEST(Consensus, TiesAndNoCompositionsKeepTheDirectAssignment) {
  const std::vector<int> a = {0, 1, 2, 3}, b = {1, 0, 2, 3};
  EXPECT_EQ(consensus_assignment(a, {}).through, -1);
  const ConsensusResult tie = consensus_assignment(a, {b}, {.margin = 1.0});  // both 4 + 2
  EXPECT_EQ(tie.through, -1);
  EXPECT_EQ(tie.assignment, a);
  EXPECT_THROW(consensus_assignment(a, {{0, 1, 2}}), Error);
}

}  // namespace
}  // namespace srd
