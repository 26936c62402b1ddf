// Decoding stored ShapeFeatures (server/convert.hpp): an inconsistent record is refused with
// srd::Error (kInternal: the store holds something compute_features cannot have written), before
// the matcher indexes one array by another's size (issue 19, found by reading the matcher for
// tests/fuzz/features_fuzz.cpp). Before these checks, one eigenvalue for a 2-dimensional embedding
// read past the vector in the matcher's order search (an Eigen assertion with assertions on, a heap
// read past the end in Release); 5 extremes with a table of 4 failed only deep in the match
// ("tuple point 4 out of range").

#include <string>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/matcher.hpp"
#include "server/convert.hpp"
#include "srd/v1/srd.pb.h"

namespace srd {
namespace {

// The smallest consistent record: 5 sparse points (all of the 5 vertices), 4 of them extreme,
// a 2-dimensional embedding, the tuple SRDs of the one 4-subset (3 histograms of 6 × 6 bins).
v1::ShapeFeatures small_record() {
  v1::ShapeFeatures p;
  p.mutable_parameters()->set_bins(6);
  p.mutable_parameters()->set_embedding_dimensions(2);
  p.set_num_input_vertices(5);
  p.set_num_vertices(5);
  p.set_num_faces(6);
  for (int i = 0; i < 3; ++i) p.add_centroid(0);
  p.set_scale(1);
  for (int i = 0; i < 5; ++i) {
    p.add_input_vertex(i);
    p.add_sparse(i);
    p.add_sparse_hks(1.0 - 0.1 * i);
    for (int j = 0; j < 5; ++j) p.add_sparse_distances(i == j ? 0.0 : 1.0);
    p.add_embedding(0.1 * i);
    p.add_embedding(-0.2 * i);
  }
  p.add_embedding_eigenvalues(2);
  p.add_embedding_eigenvalues(1);
  p.set_embedding_dimensions(2);
  for (int i = 0; i < 4; ++i) p.add_extreme(i);
  p.set_tuple_srd_points(4);
  p.set_tuple_srd_bins(6);
  for (int i = 0; i < 3 * 36; ++i) p.add_tuple_srd_histograms(1.0f / 36);
  return p;
}

void expect_refused(const v1::ShapeFeatures& record, const std::string& words) {
  try {
    server::from_proto(record);
    ADD_FAILURE() << "decoded; expected an error with '" << words << "'";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInternal) << e.what();
    EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
  }
}

TEST(ConvertFeatures, ConsistentRecordDecodesAndMatchesItself) {
  const ShapeFeatures f = server::from_proto(small_record());
  EXPECT_EQ(f.num_extreme(), 4);
  EXPECT_EQ(f.tuple_srds.num_points(), 4);
  EXPECT_EQ(f.embedding.cols(), 2);
  const MatchResult r = Matcher().match(f, f);
  EXPECT_TRUE(r.srd_decided);
  EXPECT_EQ(r.extreme.size(), 4u);
  EXPECT_EQ(f.sparse_positions.rows(), 0);  // a record without them (stored before field 26)
}

// The sparse points' positions (field 26): n × 3 read back, a wrong count refused by name.
TEST(ConvertFeatures, SparsePositionsRoundTripOrAreRefused) {
  v1::ShapeFeatures p = small_record();
  for (int i = 0; i < 15; ++i) p.add_sparse_positions(0.5 * i);
  const ShapeFeatures f = server::from_proto(p);
  ASSERT_EQ(f.sparse_positions.rows(), 5);
  EXPECT_EQ(f.sparse_positions(4, 2), 0.5 * 14);
  EXPECT_EQ(server::to_proto(f).sparse_positions_size(), 15);
  p.mutable_sparse_positions()->RemoveLast();
  expect_refused(p, "sparse_positions has 14 values, expected 5 x 3");
}

// Store schema 5's encodings (docs/design.md §6.12): a record in the older ones (input ids plain,
// distances whole in double) re-encoded as floats and deltas reads as the same features; the
// distances of any encoding at float precision; inconsistent encodings refused by name.
TEST(ConvertFeatures, CompactEncodingsReadAsTheOlderOnes) {
  v1::ShapeFeatures old = small_record();
  old.set_num_input_vertices(9);
  for (int i = 0; i < 5; ++i) old.set_input_vertex(i, 8 - 2 * i);  // 8 6 4 2 0: negative deltas
  old.set_sparse_distances(1, 1.0 + 1e-12);  // d(0, 1) and d(1, 0) off the float grid, as an older
  old.set_sparse_distances(5, 1.0 + 1e-12);  // store's double geodesics were
  const ShapeFeatures f = server::from_proto(old);
  EXPECT_EQ(f.input_vertex, (std::vector<int>{8, 6, 4, 2, 0}));
  EXPECT_EQ(f.sparse_distances(0, 1), 1.0);  // read at float precision
  const v1::ShapeFeatures recoded = server::to_proto(f);
  EXPECT_EQ(recoded.input_vertex_size(), 0);
  EXPECT_EQ(std::vector<int>(recoded.input_vertex_delta().begin(), recoded.input_vertex_delta().end()),
            (std::vector<int>{8, -2, -2, -2, -2}));
  EXPECT_EQ(recoded.sparse_distances_size(), 0);
  EXPECT_EQ(recoded.sparse_distances_upper_float_size(), 10);
  const ShapeFeatures back = server::from_proto(recoded);
  EXPECT_EQ(back.input_vertex, f.input_vertex);
  EXPECT_TRUE(back.sparse_distances == f.sparse_distances);
  v1::ShapeFeatures again = old;
  EXPECT_TRUE(server::recode_features(again));
  EXPECT_FALSE(server::recode_features(again));  // already schema 5's

  v1::ShapeFeatures r = recoded;
  r.add_input_vertex(0);
  expect_refused(r, "both input_vertex and input_vertex_delta");
  r = recoded;
  r.set_input_vertex_delta(1, -9);  // 8 - 9 < 0
  expect_refused(r, "input_vertex_delta leaves the ids' range");
  r = recoded;
  r.add_sparse_distances_upper(1.0);
  expect_refused(r, "more than one of sparse_distances, sparse_distances_upper, sparse_distances_upper_float");
  r = recoded;
  r.mutable_sparse_distances_upper_float()->RemoveLast();
  expect_refused(r, "sparse_distances_upper_float of 9 values for 5 sparse points");
}

TEST(ConvertFeatures, InconsistentRecordsAreRefusedByName) {
  v1::ShapeFeatures r = small_record();
  r.set_tuple_srd_points(5);  // more tuple points than extreme points
  r.clear_tuple_srd_histograms();
  for (int i = 0; i < 5 * 3 * 36; ++i) r.add_tuple_srd_histograms(0);
  expect_refused(r, "tuple SRDs of 5 points with 6 bins for 4 extreme points");

  r = small_record();
  r.set_tuple_srd_bins(4);  // other bins than the parameters'
  r.clear_tuple_srd_histograms();
  for (int i = 0; i < 3 * 16; ++i) r.add_tuple_srd_histograms(0);
  expect_refused(r, "with 4 bins for 4 extreme points");

  r = small_record();
  r.add_extreme(4);  // 5 extremes, tuple SRDs of 4
  expect_refused(r, "tuple SRDs of 4 points with 6 bins for 5 extreme points");

  r = small_record();
  r.mutable_extreme()->RemoveLast();  // 3 extremes (SRD cannot decide), yet a table of 4
  expect_refused(r, "tuple SRDs of 4 points with 6 bins for 3 extreme points");

  r = small_record();
  r.set_extreme(3, 1);  // a point twice
  expect_refused(r, "extreme point 1 twice");

  r = small_record();
  r.set_embedding_dimensions(40);  // 2^40 sign candidates; the parameters say 2
  expect_refused(r, "embedding_dimensions 40, the parameters say 2");

  r = small_record();
  r.mutable_parameters()->set_embedding_dimensions(31);
  r.set_embedding_dimensions(31);  // 1 << 31 overflows the sign loop
  expect_refused(r, "embedding_dimensions 31, the parameters say 31 (at most 16)");

  r = small_record();
  r.add_embedding_eigenvalues(0.5);  // 3 eigenvalues for 2 dimensions
  expect_refused(r, "3 embedding eigenvalues for 2 dimensions");

  r = small_record();
  r.mutable_embedding_eigenvalues()->RemoveLast();  // 1 for 2: the order search read past it
  expect_refused(r, "1 embedding eigenvalues for 2 dimensions");

  r = small_record();
  r.set_num_faces(-1);
  expect_refused(r, "negative vertex or face count");
}

// The collection re-rank a NEIGHBOURS reply states (docs/design.md §6.10): the chosen options
// come back as they were; kNone carries the method alone; an unknown method is refused.
TEST(ConvertCollectionRerank, RoundTripsAndRefusesAnUnknownMethod) {
  const CollectionRerankOptions back = server::from_proto(server::to_proto(kChosenCollectionRerank));
  EXPECT_EQ(back.method, kChosenCollectionRerank.method);
  EXPECT_EQ(back.pool, kChosenCollectionRerank.pool);
  EXPECT_EQ(back.k, kChosenCollectionRerank.k);
  EXPECT_EQ(back.k2, kChosenCollectionRerank.k2);
  EXPECT_EQ(back.lambda, kChosenCollectionRerank.lambda);
  EXPECT_EQ(back.alpha, kChosenCollectionRerank.alpha);
  const v1::CollectionRerank none = server::to_proto(CollectionRerankOptions{});
  EXPECT_EQ(none.method(), 0);
  EXPECT_EQ(none.pool(), 0);
  v1::CollectionRerank unknown;
  unknown.set_method(4);
  try {
    server::from_proto(unknown);
    ADD_FAILURE() << "an unknown method was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("unknown collection re-rank 4"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srd
