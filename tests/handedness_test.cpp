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

TEST(HandednessOrder, SameRanksTheQuerysHandednessFirstThenTheRest) {
  // Not mirrored (1, 3, 4) by score, ties by position (3 before 4), then mirrored (0, 2).
  EXPECT_EQ(handedness_order(kMirrored, kScore, Chirality::kSame), (std::vector<int>{3, 4, 1, 0, 2}));
}

TEST(HandednessOrder, MirrorRanksTheOppositeHandednessFirst) {
  EXPECT_EQ(handedness_order(kMirrored, kScore, Chirality::kMirror), (std::vector<int>{0, 2, 3, 4, 1}));
}

TEST(HandednessOrder, AnyRanksBySimilarityAlone) {
  EXPECT_EQ(handedness_order(kMirrored, kScore, Chirality::kAny), (std::vector<int>{0, 3, 4, 2, 1}));
}

TEST(HandednessOrder, UndecidedScoresGoLastInTheirGroup) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(handedness_order({false, false, false, true}, {nan, inf, 1.0, 0.5}, Chirality::kSame),
            (std::vector<int>{2, 0, 1, 3}));
}

TEST(HandednessOrder, RefusesUnequalSizesAndBadChirality) {
  EXPECT_THROW(handedness_order({true}, {0.1, 0.2}, Chirality::kSame), Error);
  EXPECT_THROW(handedness_order({true}, {0.1}, static_cast<Chirality>(7)), Error);
}

}  // namespace
}  // namespace srd
