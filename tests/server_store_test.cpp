// ShapeStore on a temporary directory: records whole in both families, removal of both,
// reopening, a store held by another opener.

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/mesh_check.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/shape_store.hpp"
#include "tests/server_fixtures.hpp"

namespace srd {
namespace {

TEST(ShapeStore, PutGetRemoveAcrossBothFamiliesAndReopen) {
  test::TempDir dir;
  FeatureOptions options;
  options.dense_basis = 12;  // the ZoomOut basis travels with the dense data
  const FeatureParameters parameters = feature_parameters(options);
  const PreparedMesh prepared = prepare_mesh(icosphere(2));
  const ShapeFeatures features = compute_features(prepared, options);
  ASSERT_EQ(features.dense_basis.cols(), 12);
  v1::ShapeRecord record;
  record.mutable_summary()->set_id("s");
  *record.mutable_features() = server::to_proto(features);
  {
    server::ShapeStore store(dir.sub("db"), parameters);
    EXPECT_FALSE(store.previous_parameters().has_value());  // a new store
    EXPECT_FALSE(store.get("s").has_value());
    store.put(record, server::dense_to_proto(features, prepared.mesh));
    EXPECT_TRUE(store.contains("s"));
  }
  server::ShapeStore store(dir.sub("db"), parameters);
  ASSERT_TRUE(store.previous_parameters().has_value());
  EXPECT_TRUE(*store.previous_parameters() == parameters);
  const auto got = store.get("s");
  const auto dense = store.get_dense("s");
  ASSERT_TRUE(got && dense);
  ShapeFeatures back = server::from_proto(got->features());
  server::attach_dense(*dense, back);
  EXPECT_EQ(back.sparse, features.sparse);
  EXPECT_EQ(back.extreme, features.extreme);
  EXPECT_EQ(back.tuple_srds.histograms(), features.tuple_srds.histograms());
  ASSERT_FALSE(features.sparse_gradients.empty());
  EXPECT_EQ(back.sparse_gradients.num_sources, features.sparse_gradients.num_sources);
  EXPECT_EQ(back.sparse_gradients.normals, features.sparse_gradients.normals);
  EXPECT_EQ(back.sparse_gradients.gradients, features.sparse_gradients.gradients);
  EXPECT_EQ((back.embedding - features.embedding).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((back.vertex_sparse_distances - features.vertex_sparse_distances).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ(back.dense_basis, features.dense_basis);
  EXPECT_EQ(back.vertex_mass, features.vertex_mass);
  EXPECT_EQ(back.parameters.dense_basis, 12);
  EXPECT_TRUE(store.remove("s"));
  EXPECT_FALSE(store.remove("s"));
  EXPECT_TRUE(store.feature_ids().empty());
  EXPECT_TRUE(store.mesh_ids().empty());
}

TEST(ShapeStore, SecondOpenOfAHeldStoreIsFailedPrecondition) {
  test::TempDir dir;
  const FeatureParameters parameters = feature_parameters(FeatureOptions{});
  server::ShapeStore first(dir.sub("db"), parameters);
  try {
    server::ShapeStore second(dir.sub("db"), parameters);
    FAIL() << "a held store opened twice";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kFailedPrecondition) << e.what();
  }
}

// A MatchRequest carries every matcher option it maps; unset fields keep MatchOptions' defaults.
TEST(Convert, MatchOptionsRoundTripThroughTheRequest) {
  // Every field the request maps.
  auto expect_same = [](const MatchOptions& got, const MatchOptions& want) {
    EXPECT_EQ(got.method, want.method);
    EXPECT_EQ(got.metric, want.metric);
    EXPECT_EQ(got.chirality, want.chirality);
    EXPECT_EQ(got.dense, want.dense);
    EXPECT_EQ(got.one_to_one_sparse, want.one_to_one_sparse);
    EXPECT_EQ(got.orient_embedding, want.orient_embedding);
    EXPECT_EQ(got.zoomout, want.zoomout);
    EXPECT_EQ(got.orient_zoomout, want.orient_zoomout);
  };
  expect_same(server::match_options_from_proto(v1::MatchRequest{}), MatchOptions{});

  // Every field away from its default, and back.
  MatchOptions o;
  o.method = MatchMethod::kExhaustive;
  o.metric = SrdMetric::kL1;
  o.chirality = Chirality::kAny;
  o.dense = true;
  o.one_to_one_sparse = true;
  o.orient_embedding = false;
  o.zoomout = false;
  o.orient_zoomout = false;
  v1::MatchRequest request;
  server::set_match_options(o, request);
  expect_same(server::match_options_from_proto(request), o);
  for (MatchMethod method : {MatchMethod::kPaper, MatchMethod::kPartial}) {
    o.method = method;
    server::set_match_options(o, request);
    EXPECT_EQ(server::match_options_from_proto(request).method, method);
  }
  for (SrdMetric metric : {SrdMetric::kL2, SrdMetric::kChiSquared}) {
    o.metric = metric;
    server::set_match_options(o, request);
    EXPECT_EQ(server::match_options_from_proto(request).metric, metric);
  }

  // Values this build does not know (a newer client) are refused, not guessed.
  request.set_metric(static_cast<v1::SrdMetric>(17));
  try {
    server::match_options_from_proto(request);
    ADD_FAILURE() << "an unknown metric was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("metric 17"), std::string::npos) << e.what();
  }
  request.set_metric(v1::SRD_METRIC_DEFAULT);
  request.set_chirality(static_cast<v1::Chirality>(9));
  EXPECT_THROW(server::match_options_from_proto(request), Error);
  request.set_chirality(v1::CHIRALITY_SAME);
  request.set_method(static_cast<v1::MatchMethod>(8));
  EXPECT_THROW(server::match_options_from_proto(request), Error);
  // No method given: the paper's sign search.
  EXPECT_EQ(server::match_options_from_proto(v1::MatchRequest{}).method, MatchMethod::kPaper);
}

// FeatureParameters carries every feature-changing option. A store written before fields 11-16
// of the proto message existed has records without them: they read as the options' defaults (what
// those records were computed with), so such a record still matches a default server.
TEST(Convert, FeatureParametersWithoutTheLaterFieldsReadAsTheDefaults) {
  const FeatureParameters defaults = feature_parameters(FeatureOptions{});
  v1::FeatureParameters old;  // what the code before fields 11-16 wrote for the defaults
  old.set_bins(defaults.bins);
  old.set_gradient_threshold(defaults.gradient_threshold);
  old.set_hks_time_factor(defaults.hks_time_factor);
  old.set_num_eigenpairs(defaults.num_eigenpairs);
  old.set_target_sparse_points(defaults.target_sparse_points);
  old.set_max_extreme_points(defaults.max_extreme_points);
  old.set_embedding_dimensions(defaults.embedding_dimensions);
  old.set_soft_bins(defaults.soft_bins);
  old.set_dense_basis(defaults.dense_basis);
  old.set_gradient_weight(defaults.gradient_weight);
  EXPECT_FALSE(old.has_extreme_neighbours());
  EXPECT_TRUE(server::from_proto(old) == defaults);
  // Through bytes, as the store holds it: parameters_match is this comparison (server.cpp).
  v1::FeatureParameters parsed;
  ASSERT_TRUE(parsed.ParseFromString(old.SerializeAsString()));
  EXPECT_TRUE(server::from_proto(parsed) == defaults);

  // Every field round-trips, and each of the options that used to be left out tells two
  // parameter sets apart.
  FeatureOptions other;
  other.sampling.extreme_neighbours = 6;
  other.embedding.sigma = 0.3;
  other.spectrum.shift = -0.1;
  other.spectrum.guard_eigenpairs = 15;
  other.spectrum.ncv = 80;
  other.spectrum.tolerance = 1e-8;
  const FeatureParameters p = feature_parameters(other);
  EXPECT_TRUE(server::from_proto(server::to_proto(p)) == p);
  EXPECT_FALSE(p == defaults);
  for (auto change : std::initializer_list<void (*)(FeatureOptions&)>{
           [](FeatureOptions& o) { o.sampling.extreme_neighbours = 6; },
           [](FeatureOptions& o) { o.embedding.sigma = 0.3; },
           [](FeatureOptions& o) { o.spectrum.shift = -0.1; },
           [](FeatureOptions& o) { o.spectrum.guard_eigenpairs = 15; },
           [](FeatureOptions& o) { o.spectrum.ncv = 80; },
           [](FeatureOptions& o) { o.spectrum.tolerance = 1e-8; }}) {
    FeatureOptions o;
    change(o);
    EXPECT_FALSE(feature_parameters(o) == defaults);
    EXPECT_FALSE(server::from_proto(server::to_proto(feature_parameters(o))) == defaults);
  }
  // Options that do not change the numbers do not: the dense data alone, the iteration limit.
  FeatureOptions same;
  same.spectrum.max_iterations = 5000;
  same.dense_data = false;
  EXPECT_TRUE(feature_parameters(same) == defaults);
}

}  // namespace
}  // namespace srd
