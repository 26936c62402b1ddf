#include "client/eval/klf11.hpp"

#include <vector>

#include <gtest/gtest.h>

#include "core/error.hpp"

namespace srd::eval {
namespace {

// A target of 4 vertices with 3 labels; label 0 and 1 are each other's symmetric partner.
struct Fixture {
  Eigen::MatrixXd distances{{0.00, 0.30, 0.50},   // target vertex 0: label 0 sits here
                            {0.30, 0.00, 0.40},   // vertex 1: label 1
                            {0.50, 0.40, 0.00},   // vertex 2: label 2
                            {0.05, 0.25, 0.45}};  // vertex 3: near label 0
  std::vector<int> symmetric = {1, 0, 2};
  std::vector<int> source_labels = {10, 11, 12};  // source vertices of labels 0, 1, 2
};

TEST(Klf11, PairErrorsAndTheFlipVerdict) {
  const Fixture f;
  std::vector<int> dense(13, 0);
  dense[10] = 3, dense[11] = 1, dense[12] = 2;  // label 0 lands near itself, 1 and 2 exactly
  const PairErrors right = pair_errors(dense, f.source_labels, f.distances, f.symmetric);
  EXPECT_EQ(right.errors, (std::vector<double>{0.05, 0.0, 0.0}));
  EXPECT_NEAR(right.mean_error, 0.05 / 3, 1e-15);
  EXPECT_NEAR(right.mean_symmetric_error, (0.25 + 0.30 + 0.0) / 3, 1e-15);
  EXPECT_FALSE(right.flipped);
  // Left and right swapped: each image lies on the other label.
  dense[10] = 1, dense[11] = 0;
  const PairErrors swapped = pair_errors(dense, f.source_labels, f.distances, f.symmetric);
  EXPECT_EQ(swapped.errors, (std::vector<double>{0.30, 0.30, 0.0}));
  EXPECT_EQ(swapped.mean_symmetric_error, 0.0);
  EXPECT_TRUE(swapped.flipped);
  // Labels counted up to the fewer: a source with 2 labels.
  EXPECT_EQ(pair_errors(dense, {10, 11}, f.distances, f.symmetric).errors.size(), 2u);
  EXPECT_THROW(pair_errors(dense, f.source_labels, f.distances, {1, 0}), Error);
  EXPECT_THROW(pair_errors(std::vector<int>(5, 0), f.source_labels, f.distances, f.symmetric), Error);
  dense[12] = 4;  // beyond the target
  EXPECT_THROW(pair_errors(dense, f.source_labels, f.distances, f.symmetric), Error);
}

TEST(Klf11, SummaryFractionsMeanCurveAndMedian) {
  const std::vector<double> errors = {0.0, 0.05, 0.10, 0.2, 0.25, 0.3, 0.9, 0.02};
  const Klf11Summary s = klf11_summary(errors, 2, 1, {3.0, 1.0, 2.0, 10.0});
  EXPECT_EQ(s.pairs, 2);
  EXPECT_EQ(s.points, 8);
  EXPECT_EQ(s.within_010, 4.0 / 8);  // ≤ 0.10 counts 0.10 itself
  EXPECT_EQ(s.within_025, 6.0 / 8);
  EXPECT_NEAR(s.mean_error, 1.82 / 8, 1e-15);
  EXPECT_EQ(s.flipped_pairs, 1);
  EXPECT_EQ(s.median_seconds_per_pair, 2.5);  // even count: mean of the middle two
  ASSERT_EQ(s.curve.x.size(), 51u);            // 0, 0.005, …, 0.25
  EXPECT_EQ(s.curve.x.front(), 0.0);
  EXPECT_NEAR(s.curve.x.back(), 0.25, 1e-15);
  EXPECT_EQ(s.curve.fraction.front(), 1.0 / 8);  // only the exact 0
  EXPECT_EQ(s.curve.fraction[4], 2.0 / 8);       // x = 0.02: 0 and 0.02
  EXPECT_EQ(s.curve.fraction[20], 4.0 / 8);      // x = 0.10, which counts itself
  EXPECT_EQ(s.curve.fraction.back(), 6.0 / 8);
  for (size_t i = 1; i < s.curve.fraction.size(); ++i) EXPECT_GE(s.curve.fraction[i], s.curve.fraction[i - 1]);
  EXPECT_EQ(median_of({4.0, 1.0, 3.0}), 3.0);
  const Klf11Summary empty = klf11_summary({}, 0, 0, {});
  EXPECT_EQ(empty.within_025, 0.0);
  EXPECT_EQ(empty.mean_error, 0.0);
  EXPECT_EQ(empty.median_seconds_per_pair, 0.0);
  EXPECT_EQ(empty.curve.fraction.back(), 0.0);
}

}  // namespace
}  // namespace srd::eval
