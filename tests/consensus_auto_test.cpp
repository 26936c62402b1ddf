// core/consensus_auto.hpp: Retrieve's query-expanded order over a collection and consensus auto's
// selection (the first k hits without the target), on hand-made retrieval vectors whose L1
// distances are worked out below. srd-server's Retrieve order against the same functions:
// tests/server_test.cpp, Retrieval.AnyOrderIsTheCoreRetrievalOrder.

#include <algorithm>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/consensus_auto.hpp"
#include "core/error.hpp"
#include "core/retrieval.hpp"

namespace srd {
namespace {

// One-dimensional vectors: the L1 distance is |a − b|.
std::vector<const std::vector<float>*> pointers(const std::vector<std::vector<float>>& vectors) {
  std::vector<const std::vector<float>*> out;
  for (const auto& v : vectors) out.push_back(&v);
  return out;
}

TEST(ConsensusAuto, ExpansionAveragesTheNearestNeighboursDistances) {
  // Query at 0; candidates at 1, 4, 10, 3.
  const std::vector<std::vector<float>> v = {{1}, {4}, {10}, {3}};
  const std::vector<double> d = {1, 4, 10, 3};
  // One neighbour: the nearest, candidate 0 at 1. Expanded: (d + |1 − x|) / 2.
  EXPECT_EQ(query_expanded_distances(d, pointers(v), 1), (std::vector<double>{0.5, 3.5, 9.5, 2.5}));
  // Two: candidates 0 and 3 (at 1 and 3). (d + |1 − x| + |3 − x|) / 3.
  const std::vector<double> two = query_expanded_distances(d, pointers(v), 2);
  const std::vector<double> want = {(1 + 0 + 2) / 3.0, (4 + 3 + 1) / 3.0, (10 + 9 + 7) / 3.0, (3 + 2 + 0) / 3.0};
  ASSERT_EQ(two.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) EXPECT_DOUBLE_EQ(two[i], want[i]) << i;
  // None, and more than the collection (all four vote).
  EXPECT_EQ(query_expanded_distances(d, pointers(v), 0), d);
  const std::vector<double> all = query_expanded_distances(d, pointers(v), 9);
  EXPECT_DOUBLE_EQ(all[0], (1 + 0 + 3 + 9 + 2) / 5.0);
  EXPECT_TRUE(query_expanded_distances({}, {}, 3).empty());
}

TEST(ConsensusAuto, ExpansionTiesGoToTheLowerPosition) {
  // Candidates 0 and 1 both at distance 2 from the query (at −2 and 2); one neighbour: candidate 0.
  const std::vector<std::vector<float>> v = {{-2}, {2}, {3}};
  const std::vector<double> expanded = query_expanded_distances({2, 2, 3}, pointers(v), 1);
  EXPECT_EQ(expanded, (std::vector<double>{1, 3, 4}));
}

TEST(ConsensusAuto, OrderIsByExpandedDistance) {
  // Query at 0. Plain distances rank 2, 0, 1 (2 < 2.5 < 3); expanded by the nearest (candidate 2,
  // at −2): 0 → (2.5 + 4.5) / 2 = 3.5, 1 → (3 + 1) / 2 = 2, 2 → 1. The neighbourhood pulls
  // candidate 1 ahead of candidate 0.
  const std::vector<std::vector<float>> v = {{2.5f}, {-3}, {-2}};
  EXPECT_EQ(retrieval_order({0}, pointers(v), 0), (std::vector<int>{2, 0, 1}));
  EXPECT_EQ(retrieval_order({0}, pointers(v), 1), (std::vector<int>{2, 1, 0}));
  // Equal expanded distances keep the lower position first.
  const std::vector<std::vector<float>> tied = {{1}, {-1}};
  EXPECT_EQ(retrieval_order({0}, pointers(tied), 0), (std::vector<int>{0, 1}));
  EXPECT_TRUE(retrieval_order({0}, {}, 3).empty());
}

// With RetrievalOptions the order is Retrieve's default, the k-reciprocal re-rank (core
// collection_reranked_distances of the raw distances), and with no re-rank the expansion's order.
TEST(ConsensusAuto, OrderWithRetrievalOptionsIsTheCollectionRerankOrElseTheExpansion) {
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0, 1);
  std::vector<std::vector<float>> v;  // three clusters of 15 on a line, the query near the first
  for (float centre : {0.f, 6.f, 9.f})
    for (int i = 0; i < 15; ++i) v.push_back({centre + noise(rng), noise(rng)});
  const std::vector<float> query = {1.5f, 0.f};
  const RetrievalOptions defaults;
  ASSERT_EQ(defaults.collection.method, CollectionRerank::kKReciprocal);
  std::vector<double> raw;
  for (const auto& x : v) raw.push_back(retrieval_distance(query, x));
  const std::vector<double> reranked = collection_reranked_distances(raw, pointers(v), defaults.collection);
  std::vector<int> want(v.size());
  std::iota(want.begin(), want.end(), 0);
  std::stable_sort(want.begin(), want.end(), [&](int a, int b) { return reranked[a] < reranked[b]; });
  const std::vector<int> order = retrieval_order(query, pointers(v), defaults);
  EXPECT_EQ(order, want);
  RetrievalOptions expansion = defaults;
  expansion.collection = {};
  const std::vector<int> expanded = retrieval_order(query, pointers(v), expansion);
  EXPECT_EQ(expanded, retrieval_order(query, pointers(v), expansion.query_expansion));
  EXPECT_NE(order, expanded);  // the two orders differ here, so the dispatch is seen
}

TEST(ConsensusAuto, SizesMustAgree) {
  const std::vector<std::vector<float>> v = {{1}};
  try {
    query_expanded_distances({1, 2}, pointers(v), 1);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("2 distances for 1 vectors"), std::string::npos) << e.what();
  }
  const std::vector<std::vector<float>> longer = {{1, 2}};
  EXPECT_THROW(retrieval_order({0}, pointers(longer), 0), Error);  // retrieval_distance: unequal sizes
}

TEST(ConsensusAuto, CollectionIsTheFirstKWithoutTheTarget) {
  const std::vector<int> ranked = {7, 3, 9, 1, 4};
  EXPECT_EQ(consensus_auto_collection(ranked, 9, 3), (std::vector<int>{7, 3, 1}));   // the target skipped
  EXPECT_EQ(consensus_auto_collection(ranked, 4, 3), (std::vector<int>{7, 3, 9}));   // beyond the first k
  EXPECT_EQ(consensus_auto_collection(ranked, 9, 8), (std::vector<int>{7, 3, 1, 4})); // fewer than k there
  EXPECT_EQ(consensus_auto_collection(ranked, 5, 5), ranked);                         // target not ranked
  const std::vector<std::string> ids = {"a", "target", "b"};
  EXPECT_EQ(consensus_auto_collection(ids, "target", 2), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(kConsensusAutoK, 8);
  try {
    consensus_auto_collection(ranked, 9, 0);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("at least 1, got 0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srd
