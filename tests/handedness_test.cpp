// core/handedness.hpp: Retrieve's answer order under each chirality.
#include "core/handedness.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "core/error.hpp"

namespace srd {
namespace {

const std::vector<bool> kMirrored = {true, false, true, false, false};
const std::vector<double> kScore = {0.1, 0.4, 0.3, 0.2, 0.2};
// The decisions' margins: 0 (mirrored, 0.9) is surer than 2 (0.05); 1 (0.3) surer than 3, 4 (0.1).
const std::vector<double> kMargin = {0.9, 0.3, 0.05, 0.1, 0.1};

TEST(HandednessOrder, SameRanksTheQuerysHandednessFirstThenTheRestLeastSureFirst) {
  // Not mirrored (1, 3, 4) by score, ties by position (3 before 4); then mirrored by margin: 2
  // (0.05) before 0 (0.9), though 0 is the more similar.
  EXPECT_EQ(handedness_order(kMirrored, kScore, kMargin, Chirality::kSame), (std::vector<int>{3, 4, 1, 2, 0}));
}

TEST(HandednessOrder, MirrorRanksTheOppositeHandednessFirst) {
  // Mirrored (0, 2) by score; then the rest by margin (3, 4 at 0.1 by score and position, 1 at 0.3).
  EXPECT_EQ(handedness_order(kMirrored, kScore, kMargin, Chirality::kMirror), (std::vector<int>{0, 2, 3, 4, 1}));
  // Equal margins leave the rest in score order: the margin decides only between different ones.
  EXPECT_EQ(handedness_order(kMirrored, kScore, std::vector<double>(5, 0.5), Chirality::kMirror),
            (std::vector<int>{0, 2, 3, 4, 1}));
}

TEST(HandednessOrder, AnyRanksBySimilarityAlone) {
  EXPECT_EQ(handedness_order(kMirrored, kScore, kMargin, Chirality::kAny), (std::vector<int>{0, 3, 4, 2, 1}));
}

TEST(HandednessOrder, UndecidedScoresGoLastInTheirGroupUndecidedMarginsFirstInTheRest) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(handedness_order({false, false, false, true}, {nan, inf, 1.0, 0.5}, {nan, nan, 0.2, 0.4}, Chirality::kSame),
            (std::vector<int>{2, 0, 1, 3}));
  // In the rest, a NaN margin (undecided) counts as 0: before a decided one, whatever the scores.
  EXPECT_EQ(handedness_order({true, true, true}, {0.1, 0.2, 0.3}, {0.5, nan, 0.0}, Chirality::kSame),
            (std::vector<int>{1, 2, 0}));
}

TEST(HandednessOrder, RefusesUnequalSizesAndBadChirality) {
  EXPECT_THROW(handedness_order({true}, {0.1, 0.2}, {0.1, 0.2}, Chirality::kSame), Error);
  EXPECT_THROW(handedness_order({true}, {0.1}, {0.1, 0.2}, Chirality::kSame), Error);
  EXPECT_THROW(handedness_order({true}, {0.1}, {0.1}, static_cast<Chirality>(7)), Error);
}

}  // namespace
}  // namespace srd
