// srd-server in process: the service on 127.0.0.1:0 over a temporary RocksDB (issue 5, tests).

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <thread>

#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include "core/consensus_auto.hpp"
#include "core/mesh_io.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/server.hpp"
#include "server/shape_store.hpp"
#include "tests/server_fixtures.hpp"
#include "grpc/health/v1/health.grpc.pb.h"

namespace srd {
namespace {

using test::context;
using test::stored_vectors;
using test::mesh_message;

server::ServerOptions options_for(const std::string& db) {
  server::ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.ingest_workers = 2;
  o.max_in_flight = 16;
  o.log_requests = false;
  return o;
}

grpc::Status ingest(v1::Srd::Stub& stub, const std::string& id, const Mesh& mesh, v1::IngestResponse* out = nullptr) {
  v1::IngestRequest request;
  request.set_id(id);
  *request.mutable_mesh() = mesh_message(mesh);
  v1::IngestResponse response;
  const grpc::Status status = stub.Ingest(context().get(), request, &response);
  if (out) *out = response;
  return status;
}

// A Match of stored ids, with `set` filling in the request's options.
template <class Set>
v1::MatchResponse match_with(v1::Srd::Stub& stub, const std::string& a, const std::string& b, Set set,
                             grpc::Status* status_out = nullptr) {
  v1::MatchRequest request;
  request.mutable_source()->set_id(a);
  request.mutable_target()->set_id(b);
  set(request);
  v1::MatchResponse response;
  const grpc::Status status = stub.Match(context().get(), request, &response);
  if (status_out) *status_out = status;
  else EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

v1::MatchResponse match(v1::Srd::Stub& stub, const std::string& a, const std::string& b, bool dense = false,
                        grpc::Status* status_out = nullptr) {
  return match_with(stub, a, b, [dense](v1::MatchRequest& r) { r.set_dense(dense); }, status_out);
}

v1::RetrieveResponse retrieve(v1::Srd::Stub& stub, const std::string& id, int k, v1::Chirality chirality,
                              grpc::Status* status_out = nullptr,
                              std::optional<double> rerank_distortion_weight = std::nullopt) {
  v1::RetrieveRequest request;
  request.mutable_query()->set_id(id);
  request.set_k(k);
  request.set_chirality(chirality);
  if (rerank_distortion_weight) request.set_rerank_distortion_weight(*rerank_distortion_weight);
  v1::RetrieveResponse response;
  const grpc::Status status = stub.Retrieve(context().get(), request, &response);
  if (status_out) *status_out = status;
  else EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

std::vector<std::string> list_all(v1::Srd::Stub& stub, int page_size, int* pages = nullptr) {
  std::vector<std::string> ids;
  std::string token;
  int count = 0;
  do {
    v1::ListRequest request;
    request.set_page_size(page_size);
    request.set_page_token(token);
    v1::ListResponse response;
    EXPECT_TRUE(stub.List(context().get(), request, &response).ok());
    for (const auto& s : response.shapes()) ids.push_back(s.id());
    token = response.next_page_token();
    ++count;
  } while (!token.empty() && count < 1000);
  if (pages) *pages = count;
  return ids;
}

TEST(Service, IngestGetListMatchRetrieveDelete) {
  test::TempDir dir;
  server::Server server(options_for(dir.sub("db")));
  ASSERT_GT(server.port(), 0);
  auto stub = test::stub_for(server.address());

  const Humanoid rest = humanoid({.subdivisions = 2, .pose = {}});
  const Humanoid posed = humanoid({.subdivisions = 2, .pose = test::test_poses()[1]});
  const std::vector<std::pair<std::string, Mesh>> shapes = {
      {"rest", rest.mesh}, {"posed", posed.mesh}, {"mirror", mirrored(rest).mesh},
      {"sphere", icosphere(3)}, {"torus", torus(48, 16)}};
  for (const auto& [id, mesh] : shapes) {
    v1::IngestResponse r;
    const grpc::Status s = ingest(*stub, id, mesh, &r);
    ASSERT_TRUE(s.ok()) << id << ": " << s.error_message();
    EXPECT_EQ(r.summary().num_input_vertices(), mesh.num_vertices());
    EXPECT_FALSE(r.skipped());
  }
  // A second ingest of the same id is refused unless skip_existing (then skipped) or replace.
  EXPECT_EQ(ingest(*stub, "rest", rest.mesh).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  {
    v1::IngestRequest request;
    request.set_id("rest");
    request.set_skip_existing(true);
    *request.mutable_mesh() = mesh_message(rest.mesh);
    v1::IngestResponse response;
    ASSERT_TRUE(stub->Ingest(context().get(), request, &response).ok());
    EXPECT_TRUE(response.skipped());
  }

  v1::GetRequest get;
  get.set_id("rest");
  get.set_include_features(true);
  v1::GetResponse got;
  ASSERT_TRUE(stub->Get(context().get(), get, &got).ok());
  EXPECT_EQ(got.record().summary().num_vertices(), rest.mesh.num_vertices());  // a clean mesh keeps all
  EXPECT_TRUE(got.record().summary().parameters_match());
  EXPECT_TRUE(got.record().summary().has_dense_data());
  EXPECT_EQ(got.record().features().extreme_size(), got.record().summary().num_extreme());
  EXPECT_GE(got.record().summary().num_extreme(), 4);

  int pages = 0;
  const std::vector<std::string> ids = list_all(*stub, 2, &pages);
  EXPECT_EQ(pages, 3);
  EXPECT_EQ(ids, (std::vector<std::string>{"mirror", "posed", "rest", "sphere", "torus"}));

  // rest → posed: the sparse map is near the identity (same connectivity).
  const v1::MatchResponse m = match(*stub, "rest", "posed", /*dense=*/true);
  EXPECT_TRUE(m.srd_decided());
  EXPECT_GE(m.extreme_size(), 4);
  EXPECT_EQ(m.dense_size(), rest.mesh.num_vertices());
  const double error = test::median_sparse_error(m, posed.mesh);
  std::printf("rest -> posed: cost %.4f, median sparse error %.4f of the height, %.2f ms\n", m.cost(), error, m.match_ms());
  EXPECT_LT(error, 0.1);
  int dense_exact = 0;
  for (int v = 0; v < m.dense_size(); ++v)
    dense_exact += (posed.mesh.vertices.row(m.dense(v)) - posed.mesh.vertices.row(v)).norm() < 0.1;
  std::printf("dense: %d of %d vertices within 0.1 (height ~1.8) of their own id\n", dense_exact, m.dense_size());
  EXPECT_GT(dense_exact, m.dense_size() / 2);

  const v1::RetrieveResponse r = retrieve(*stub, "rest", 4, v1::CHIRALITY_ANY);
  ASSERT_EQ(r.hits_size(), 4);
  EXPECT_EQ(r.considered(), 4);  // the query is not its own answer
  std::set<std::string> top2 = {r.hits(0).id(), r.hits(1).id()};
  EXPECT_EQ(top2, (std::set<std::string>{"posed", "mirror"}));

  v1::DeleteRequest del;
  del.set_id("posed");
  v1::DeleteResponse deleted;
  ASSERT_TRUE(stub->Delete(context().get(), del, &deleted).ok());
  EXPECT_TRUE(deleted.deleted());
  get.set_id("posed");
  EXPECT_EQ(stub->Get(context().get(), get, &got).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(stub->Delete(context().get(), del, &deleted).error_code(), grpc::StatusCode::NOT_FOUND);
  grpc::Status status;
  match(*stub, "rest", "posed", false, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(list_all(*stub, 100).size(), 4u);

  // Stats counted every request above, with a histogram that adds up.
  v1::StatsResponse stats;
  ASSERT_TRUE(stub->Stats(context().get(), {}, &stats).ok());
  EXPECT_EQ(stats.stored_shapes(), 4);
  std::map<std::string, int64_t> counts;
  for (const auto& s : stats.methods()) {
    counts[s.method()] = s.count();
    int64_t in_buckets = 0;
    for (auto c : s.bucket_count()) in_buckets += c;
    EXPECT_EQ(in_buckets, s.count()) << s.method();
  }
  EXPECT_EQ(counts["Ingest"], 7);
  EXPECT_EQ(counts["Match"], 2);
  EXPECT_EQ(counts["List"], 4);

  // Health: the default service answers SERVING.
  auto health = grpc::health::v1::Health::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  grpc::health::v1::HealthCheckResponse h;
  ASSERT_TRUE(health->Check(context().get(), {}, &h).ok());
  EXPECT_EQ(h.status(), grpc::health::v1::HealthCheckResponse::SERVING);
}

// The Match RPC honours the matcher options a request carries: the SRD metric, ZoomOut and its
// start rule (the server's features carry a dense basis here), and refuses values it does not know.
TEST(Service, MatchRequestCarriesTheMatcherOptions) {
  test::TempDir dir;
  server::ServerOptions o = options_for(dir.sub("db"));
  o.features.dense_basis = 16;
  server::Server server(o);
  auto stub = test::stub_for(server.address());
  // A chiral body (the left arm longer) and a pose of the plain one: a pair where the start that
  // carries the angle fields best is not the smallest (measured: 8 of 16).
  const Humanoid rest = humanoid({.subdivisions = 2, .pose = {}, .left_arm_scale = test::kChiralLeftArm});
  const Humanoid posed = humanoid({.subdivisions = 2, .pose = test::test_poses()[1]});
  ASSERT_TRUE(ingest(*stub, "rest", rest.mesh).ok());
  ASSERT_TRUE(ingest(*stub, "posed", posed.mesh).ok());

  auto ask = [&](auto set, grpc::Status* status = nullptr) { return match_with(*stub, "rest", "posed", set, status); };
  // Dense with the defaults: refined by ZoomOut, from the start that carries the angle fields.
  const v1::MatchResponse refined = ask([](v1::MatchRequest& r) { r.set_dense(true); });
  EXPECT_EQ(refined.zoomout_start(), 8);
  EXPECT_EQ(refined.dense_size(), rest.mesh.num_vertices());
  const v1::MatchResponse from4 = ask([](v1::MatchRequest& r) { r.set_dense(true); r.set_orient_zoomout(false); });
  EXPECT_EQ(from4.zoomout_start(), 4);
  const v1::MatchResponse unrefined = ask([](v1::MatchRequest& r) { r.set_dense(true); r.set_zoomout(false); });
  EXPECT_EQ(unrefined.zoomout_start(), 0);
  EXPECT_EQ(unrefined.dense_size(), rest.mesh.num_vertices());
  std::printf("rest -> posed: zoomout_start %d; dense maps differ at %d of %d vertices without ZoomOut\n",
              refined.zoomout_start(),
              [&] { int n = 0; for (int v = 0; v < refined.dense_size(); ++v) n += refined.dense(v) != unrefined.dense(v); return n; }(),
              refined.dense_size());

  // The metric: chi-squared is the default; L1 scores the same assignment on another scale.
  const v1::MatchResponse chi2 = ask([](v1::MatchRequest& r) { r.set_metric(v1::SRD_METRIC_CHI_SQUARED); });
  const v1::MatchResponse plain = ask([](v1::MatchRequest&) {});
  const v1::MatchResponse l1 = ask([](v1::MatchRequest& r) { r.set_metric(v1::SRD_METRIC_L1); });
  std::printf("cost: chi2 %.5f, default %.5f, L1 %.5f\n", chi2.cost(), plain.cost(), l1.cost());
  EXPECT_DOUBLE_EQ(chi2.cost(), plain.cost());
  EXPECT_GT(std::abs(l1.cost() - chi2.cost()), 1e-3);

  // The partial extreme search: the humanoids' five tips on both sides, all matched; the same
  // assignment as the paper's sign search here, scored on its own scale.
  const v1::MatchResponse partial = ask([](v1::MatchRequest& r) { r.set_method(v1::MATCH_METHOD_PARTIAL); });
  test::expect_same_extremes(partial, plain);
  EXPECT_NE(partial.cost(), plain.cost());

  // The limbs' frame (docs/design.md §4.7): read on these two 5-extreme bodies by default, where it
  // keeps the SRD's assignment; off, or gated to another extreme count, it is not read.
  ASSERT_TRUE(plain.has_limb_frame());
  EXPECT_GT(plain.limb_frame(), 0.5);
  EXPECT_FALSE(plain.limb_frame_replaced());
  const v1::MatchResponse frame_off = ask([](v1::MatchRequest& r) { r.set_limb_frame_side(0); });
  EXPECT_FALSE(frame_off.has_limb_frame());
  test::expect_same_extremes(frame_off, plain);
  const v1::MatchResponse other_count = ask([](v1::MatchRequest& r) { r.set_limb_frame_extremes(6); });
  EXPECT_FALSE(other_count.has_limb_frame());

  grpc::Status status;
  ask([](v1::MatchRequest& r) { r.set_limb_frame_extremes(-1); }, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("limb_frame_extremes"), std::string::npos) << status.error_message();
  ask([](v1::MatchRequest& r) { r.set_method(static_cast<v1::MatchMethod>(8)); }, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("match method 8"), std::string::npos) << status.error_message();
  ask([](v1::MatchRequest& r) { r.set_metric(static_cast<v1::SrdMetric>(17)); }, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("metric"), std::string::npos) << status.error_message();
}

// Match with consensus_ids: the extreme assignment checked through stored shapes on the server.
// The humanoids' pairwise assignments agree, so the direct one stands, with the support of the
// direct candidate and both compositions on all five tips; bad lists are refused.
TEST(Service, MatchConsensusThroughStoredShapes) {
  test::TempDir dir;
  server::ServerOptions o = options_for(dir.sub("db"));
  o.max_consensus_ids = 2;
  server::Server server(o);
  auto stub = test::stub_for(server.address());
  for (int i = 0; i < 4; ++i)
    ASSERT_TRUE(ingest(*stub, "pose" + std::to_string(i),
                       humanoid({.subdivisions = 2, .pose = test::test_poses()[i]}).mesh).ok());
  auto with_consensus = [](std::vector<std::string> ids) {
    return [ids](v1::MatchRequest& r) {
      r.set_method(v1::MATCH_METHOD_PARTIAL);
      for (const auto& id : ids) r.add_consensus_ids(id);
    };
  };
  const v1::MatchResponse direct = match_with(*stub, "pose0", "pose1", with_consensus({}));
  const v1::MatchResponse checked = match_with(*stub, "pose0", "pose1", with_consensus({"pose2", "pose3"}));
  EXPECT_EQ(checked.consensus_through(), "");
  EXPECT_EQ(checked.direct_support(), 15);
  EXPECT_EQ(checked.consensus_support(), 15);
  EXPECT_EQ(direct.direct_support(), 0);  // no consensus asked
  test::expect_same_extremes(checked, direct);
  EXPECT_DOUBLE_EQ(checked.cost(), direct.cost());

  auto refused = [&](std::vector<std::string> ids) {
    grpc::Status status;
    match_with(*stub, "pose0", "pose1", with_consensus(ids), &status);
    return status.error_code();
  };
  EXPECT_EQ(refused({"pose0"}), grpc::StatusCode::INVALID_ARGUMENT);           // the source
  EXPECT_EQ(refused({"pose2", "pose2"}), grpc::StatusCode::INVALID_ARGUMENT);  // twice
  EXPECT_EQ(refused({"pose2", "pose3", "pose1"}), grpc::StatusCode::INVALID_ARGUMENT);  // beyond the limit
  EXPECT_EQ(refused({"nobody"}), grpc::StatusCode::NOT_FOUND);

  // consensus_auto: the collection is the source's own Retrieve hits (here pose2 and pose3, the
  // target left out), so the answer is the one through that list.
  const v1::MatchResponse automatic = match_with(*stub, "pose0", "pose1", [](v1::MatchRequest& r) {
    r.set_method(v1::MATCH_METHOD_PARTIAL);
    r.set_consensus_auto(true);
    r.set_consensus_auto_k(2);
  });
  EXPECT_EQ(automatic.consensus_support(), checked.consensus_support());
  EXPECT_EQ(automatic.direct_support(), checked.direct_support());
  test::expect_same_extremes(automatic, checked);
  auto refused_auto = [&](auto edit) {
    grpc::Status status;
    match_with(*stub, "pose0", "pose1", edit, &status);
    return status.error_code();
  };
  EXPECT_EQ(refused_auto([](v1::MatchRequest& r) { r.set_consensus_auto(true), r.add_consensus_ids("pose2"); }),
            grpc::StatusCode::INVALID_ARGUMENT);  // both
  EXPECT_EQ(refused_auto([](v1::MatchRequest& r) { r.set_consensus_auto_k(2); }),
            grpc::StatusCode::INVALID_ARGUMENT);  // k without auto
  EXPECT_EQ(refused_auto([](v1::MatchRequest& r) { r.set_consensus_auto(true), r.set_consensus_auto_k(3); }),
            grpc::StatusCode::INVALID_ARGUMENT);  // beyond max_consensus_ids
}

TEST(Service, RestartRecoversEverything) {
  test::TempDir dir;
  std::map<std::string, v1::ShapeFeatures> features;
  double cost = 0;
  const Humanoid rest = humanoid({.subdivisions = 2, .pose = {}});
  {
    server::Server server(options_for(dir.sub("db")));
    auto stub = test::stub_for(server.address());
    ASSERT_TRUE(ingest(*stub, "rest", rest.mesh).ok());
    ASSERT_TRUE(ingest(*stub, "posed", humanoid({.subdivisions = 2, .pose = test::test_poses()[2]}).mesh).ok());
    ASSERT_TRUE(ingest(*stub, "sphere", icosphere(3)).ok());
    for (const std::string id : {"rest", "posed", "sphere"}) {
      v1::GetRequest get;
      get.set_id(id);
      get.set_include_features(true);
      v1::GetResponse got;
      ASSERT_TRUE(stub->Get(context().get(), get, &got).ok());
      features[id] = got.record().features();
    }
    cost = match(*stub, "rest", "posed").cost();
  }
  server::Server server(options_for(dir.sub("db")));
  auto stub = test::stub_for(server.address());
  EXPECT_EQ(list_all(*stub, 100), (std::vector<std::string>{"posed", "rest", "sphere"}));
  for (const auto& [id, before] : features) {
    v1::GetRequest get;
    get.set_id(id);
    get.set_include_features(true);
    v1::GetResponse got;
    ASSERT_TRUE(stub->Get(context().get(), get, &got).ok());
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(got.record().features(), before)) << id;
  }
  EXPECT_EQ(match(*stub, "rest", "posed").cost(), cost);
  EXPECT_EQ(match(*stub, "rest", "posed", true).dense_size(), rest.mesh.num_vertices());
}

TEST(Service, MalformedMeshIsInvalidArgumentAndStoresNothing) {
  test::TempDir dir;
  {
    server::ServerOptions o = options_for(dir.sub("db"));
    o.max_vertices = 2000;
    o.max_k = 10;
    server::Server server(o);
    auto stub = test::stub_for(server.address());

    Mesh bad = icosphere(2);
    bad.faces(7, 1) = bad.num_vertices() + 3;  // index out of range
    grpc::Status s = ingest(*stub, "bad-index", bad);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("face 7"), std::string::npos) << s.error_message();

    Mesh nan = icosphere(2);
    nan.vertices(3, 0) = std::nan("");
    EXPECT_EQ(ingest(*stub, "nan", nan).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

    Mesh non_manifold = icosphere(2);  // a third face on an edge
    non_manifold.faces.conservativeResize(non_manifold.num_faces() + 1, 3);
    non_manifold.faces.row(non_manifold.num_faces() - 1) << non_manifold.faces(0, 0), non_manifold.faces(0, 1), 40;
    EXPECT_EQ(ingest(*stub, "non-manifold", non_manifold).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

    v1::IngestRequest file;
    file.set_id("truncated-off");
    file.mutable_mesh()->mutable_file()->set_data("OFF\n4 2 0\n0 0 0\n1 0 0\n");
    file.mutable_mesh()->mutable_file()->set_format(v1::MESH_FORMAT_OFF);
    v1::IngestResponse response;
    EXPECT_EQ(stub->Ingest(context().get(), file, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    file.mutable_mesh()->mutable_file()->set_format(v1::MESH_FORMAT_UNSPECIFIED);
    EXPECT_EQ(stub->Ingest(context().get(), file, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

    EXPECT_EQ(ingest(*stub, "", icosphere(1)).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(ingest(*stub, "too-big", icosphere(4)).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);  // 2,562 > 2,000
    EXPECT_TRUE(list_all(*stub, 10).empty());

    ASSERT_TRUE(ingest(*stub, "good", icosphere(3)).ok());
    grpc::Status status;
    retrieve(*stub, "good", 0, v1::CHIRALITY_SAME, &status);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    retrieve(*stub, "good", 11, v1::CHIRALITY_SAME, &status);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    retrieve(*stub, "missing", 1, v1::CHIRALITY_SAME, &status);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  }
  // Only the good shape is in the store, whole.
  server::ShapeStore store(dir.sub("db"), feature_parameters(FeatureOptions{}));
  EXPECT_EQ(store.feature_ids(), std::vector<std::string>{"good"});
  EXPECT_EQ(store.mesh_ids(), std::vector<std::string>{"good"});
}

TEST(Service, OtherFeatureParametersAreReportedNotMixed) {
  test::TempDir dir;
  {
    server::Server server(options_for(dir.sub("db")));
    auto stub = test::stub_for(server.address());
    ASSERT_TRUE(ingest(*stub, "a", humanoid({.subdivisions = 2, .pose = {}}).mesh).ok());
  }
  server::ServerOptions o = options_for(dir.sub("db"));
  o.features.srd.bins = 8;
  server::Server server(o);
  auto stub = test::stub_for(server.address());
  ASSERT_TRUE(ingest(*stub, "b", humanoid({.subdivisions = 2, .pose = test::test_poses()[1]}).mesh).ok());
  grpc::Status status;
  match(*stub, "a", "b", false, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  const v1::RetrieveResponse r = retrieve(*stub, "b", 5, v1::CHIRALITY_ANY);
  EXPECT_EQ(r.hits_size(), 0);
  EXPECT_EQ(r.incompatible(), 1);
  v1::GetRequest get;
  get.set_id("a");
  v1::GetResponse got;
  ASSERT_TRUE(stub->Get(context().get(), get, &got).ok());
  EXPECT_FALSE(got.record().summary().parameters_match());
  v1::IngestRequest again;
  again.set_id("a");
  again.set_skip_existing(true);
  *again.mutable_mesh() = mesh_message(icosphere(1));
  v1::IngestResponse response;
  EXPECT_EQ(stub->Ingest(context().get(), again, &response).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST(Service, IngestStreamAnswersEveryItemWithItsOwnStatus) {
  test::TempDir dir;
  server::Server server(options_for(dir.sub("db")));
  auto stub = test::stub_for(server.address());
  std::vector<v1::IngestRequest> items;
  for (int i = 0; i < 6; ++i) {
    v1::IngestRequest r;
    r.set_id("s" + std::to_string(i));
    Mesh m = i % 2 ? torus(32 + 4 * i, 12) : icosphere(2, 1.0 + 0.1 * i);
    if (i == 3) m.faces(0, 0) = -1;  // the bad one
    *r.mutable_mesh() = mesh_message(m);
    r.set_skip_existing(true);
    items.push_back(r);
  }
  for (int pass = 0; pass < 2; ++pass) {
    auto ctx = context();
    auto stream = stub->IngestStream(ctx.get());
    for (const auto& r : items) ASSERT_TRUE(stream->Write(r));
    stream->WritesDone();
    v1::IngestStreamResponse answer;
    std::map<uint64_t, v1::IngestStreamResponse> answers;
    while (stream->Read(&answer)) answers[answer.sequence()] = answer;
    ASSERT_TRUE(stream->Finish().ok());
    ASSERT_EQ(answers.size(), items.size());
    for (uint64_t i = 0; i < items.size(); ++i) {
      EXPECT_EQ(answers[i].id(), items[i].id());
      if (i == 3) {
        EXPECT_EQ(answers[i].code(), grpc::StatusCode::INVALID_ARGUMENT);
        EXPECT_FALSE(answers[i].message().empty());
      } else {
        EXPECT_EQ(answers[i].code(), 0) << answers[i].message();
        EXPECT_EQ(answers[i].result().skipped(), pass == 1);
      }
    }
  }
  EXPECT_EQ(list_all(*stub, 100).size(), 5u);
}

TEST(Service, EightConcurrentClientsIngestAndQuery) {
  test::TempDir dir;
  server::Server server(options_for(dir.sub("db")));
  const std::string address = server.address();
  std::atomic<int> failures{0}, ok_calls{0};
  std::vector<std::thread> clients;
  for (int c = 0; c < 8; ++c)
    clients.emplace_back([&, c] {
      auto stub = test::stub_for(address);  // one channel per client
      for (int i = 0; i < 2; ++i) {
        const std::string id = "c" + std::to_string(c) + "-" + std::to_string(i);
        const Mesh mesh = (c + i) % 2 ? torus(24 + 2 * c, 10 + i) : icosphere(2, 1.0 + 0.05 * c + 0.5 * i);
        grpc::Status s = ingest(*stub, id, mesh);
        (s.ok() ? ok_calls : failures)++;
        if (!s.ok()) std::fprintf(stderr, "%s: %s\n", id.c_str(), s.error_message().c_str());
      }
      const std::string mine = "c" + std::to_string(c) + "-0", other = "c" + std::to_string((c + 1) % 8) + "-0";
      v1::MatchRequest mr;
      mr.mutable_source()->set_id(mine);
      mr.mutable_target()->set_id(mine);
      v1::MatchResponse m;
      (stub->Match(context().get(), mr, &m).ok() ? ok_calls : failures)++;
      v1::ListRequest lr;
      v1::ListResponse l;
      (stub->List(context().get(), lr, &l).ok() ? ok_calls : failures)++;
      v1::RetrieveRequest rr;
      rr.mutable_query()->set_id(mine);
      rr.set_k(3);
      v1::RetrieveResponse r;
      (stub->Retrieve(context().get(), rr, &r).ok() ? ok_calls : failures)++;
      (void)other;
    });
  for (auto& t : clients) t.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(ok_calls.load(), 8 * 5);
  auto stub = test::stub_for(address);
  EXPECT_EQ(list_all(*stub, 5).size(), 16u);
}

TEST(Service, IngestBeyondTheInFlightLimitIsResourceExhausted) {
  test::TempDir dir;
  server::ServerOptions o = options_for(dir.sub("db"));
  o.ingest_workers = 1;
  o.max_in_flight = 1;  // one shape computed or queued at a time
  server::Server server(o);
  const Mesh mesh = humanoid({.subdivisions = 2, .pose = {}}).mesh;  // ~0.1 s of features
  std::atomic<int> ready{0}, ok{0}, exhausted{0}, other{0};
  std::vector<std::thread> clients;
  for (int c = 0; c < 6; ++c)
    clients.emplace_back([&, c] {
      auto stub = test::stub_for(server.address());
      ++ready;
      while (ready.load() < 6) std::this_thread::yield();  // all six at once
      const grpc::Status s = ingest(*stub, "h" + std::to_string(c), mesh);
      (s.ok() ? ok : s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED ? exhausted : other)++;
    });
  for (auto& t : clients) t.join();
  std::printf("6 simultaneous ingests with max_in_flight 1: %d stored, %d RESOURCE_EXHAUSTED\n", ok.load(), exhausted.load());
  EXPECT_EQ(other.load(), 0);
  EXPECT_GE(ok.load(), 1);
  EXPECT_GE(exhausted.load(), 1);
  auto stub = test::stub_for(server.address());
  EXPECT_EQ(static_cast<int>(list_all(*stub, 10).size()), ok.load());  // the refused stored nothing
}

// The generated set (4 humanoid poses, their mirrors, 2 spheres, 2 tori), ingested once per
// process for the retrieval tests.
class Retrieval : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    server_ = new server::Server(options_for(dir_->sub("db")));
    auto stub = test::stub_for(server_->address());
    auto ctx = context(600);
    auto stream = stub->IngestStream(ctx.get());
    for (const auto& s : test::generated_set(4)) {
      v1::IngestRequest r;
      r.set_id(s.id);
      *r.mutable_mesh() = mesh_message(s.mesh);
      ASSERT_TRUE(stream->Write(r));
      class_[s.id] = s.shape_class;
    }
    stream->WritesDone();
    v1::IngestStreamResponse a;
    while (stream->Read(&a)) stored_ += a.code() == 0;
    ASSERT_TRUE(stream->Finish().ok());
  }
  static void TearDownTestSuite() {
    delete server_;
    delete dir_;
  }
  static bool is_human(const std::string& id) { return class_[id] == "humanoid" || class_[id] == "mirror"; }

  static test::TempDir* dir_;
  static server::Server* server_;
  static std::map<std::string, std::string> class_;
  static int stored_;
};
test::TempDir* Retrieval::dir_ = nullptr;
server::Server* Retrieval::server_ = nullptr;
std::map<std::string, std::string> Retrieval::class_;
int Retrieval::stored_ = 0;

TEST_F(Retrieval, SameClassShapesFirst) {
  ASSERT_EQ(stored_, 12);
  auto stub = test::stub_for(server_->address());
  for (const v1::Chirality chirality : {v1::CHIRALITY_ANY, v1::CHIRALITY_SAME}) {
    int humans_first = 0, queries = 0;
    for (const auto& [id, cls] : class_) {
      if (!is_human(id)) continue;
      ++queries;
      const v1::RetrieveResponse r = retrieve(*stub, id, 11, chirality);
      ASSERT_EQ(r.hits_size(), 11);
      EXPECT_EQ(r.reranked(), 11);
      int leading = 0;
      if (chirality == v1::CHIRALITY_ANY) {  // similarity alone: the 7 other humanoids (poses and mirrors) lead
        while (leading < r.hits_size() && is_human(r.hits(leading).id())) ++leading;
        humans_first += leading == 7;
      } else {  // SAME: the query's handedness first (core/handedness.hpp), so its 3 other poses lead
        while (leading < r.hits_size() && class_[r.hits(leading).id()] == cls) ++leading;
        humans_first += leading == 3;
      }
    }
    std::printf("chirality %d: %d of %d humanoid queries rank the other humanoids they should first\n",
                static_cast<int>(chirality), humans_first, queries);
    EXPECT_EQ(humans_first, queries);
  }
}

// consensus auto's order (core/consensus_auto.hpp, which `srd eval correspondence +auto` ranks
// by) is Retrieve's: for every stored query, Retrieve ANY's hits over the other 11 are
// retrieval_order over their stored features' retrieval vectors with the server's default
// options (the k-reciprocal re-rank; rerank weight 0: the matches decide handedness only, which
// ANY does not use).
// A Retrieve answer's hit ids, in its order.
std::vector<std::string> hit_ids(const v1::RetrieveResponse& r) {
  std::vector<std::string> ids;
  for (const v1::RetrieveHit& hit : r.hits()) ids.push_back(hit.id());
  return ids;
}

// Every stored id but `query`, and their vectors, in id order: the collection `query` retrieves from.
std::pair<std::vector<std::string>, std::vector<const std::vector<float>*>> others_of(
    const std::map<std::string, std::vector<float>>& vectors, const std::string& query) {
  std::pair<std::vector<std::string>, std::vector<const std::vector<float>*>> out;
  for (const auto& [id, x] : vectors)
    if (id != query) out.first.push_back(id), out.second.push_back(&x);
  return out;
}

TEST_F(Retrieval, AnyOrderIsTheCoreRetrievalOrder) {
  auto stub = test::stub_for(server_->address());
  const RetrievalOptions retrieval;  // ServerOptions' defaults
  std::vector<std::string> ids;
  for (const auto& [id, cls] : class_) ids.push_back(id);
  const std::map<std::string, std::vector<float>> vectors = stored_vectors(*stub, ids);
  int agreeing = 0, expansion_differs = 0;
  for (const auto& [query, v] : vectors) {
    const auto [others, collection] = others_of(vectors, query);
    std::vector<std::string> want;
    for (int p : retrieval_order(v, collection, retrieval)) want.push_back(others[p]);
    const std::vector<std::string> got = hit_ids(retrieve(*stub, query, 11, v1::CHIRALITY_ANY));
    EXPECT_EQ(got, want) << query;
    agreeing += got == want;
    std::vector<std::string> expanded;  // the order of --retrieval-collection-rerank none
    for (int p : retrieval_order(v, collection, retrieval.query_expansion)) expanded.push_back(others[p]);
    expansion_differs += expanded != want;
  }
  EXPECT_EQ(agreeing, 12);
  std::printf("the query expansion's order differs in %d of 12 queries\n", expansion_differs);
  EXPECT_GT(expansion_differs, 0);  // so the comparison would see a server ranking by the expansion
}

// 160 tori t1000 … t1159 of slowly growing tube radius ingested into `server`; their ids.
std::vector<std::string> ingest_tori(const server::Server& server) {
  std::vector<std::string> ids;
  std::vector<test::NamedMesh> tori;
  for (int i = 0; i < 160; ++i) {
    ids.push_back("t" + std::to_string(1000 + i));
    tori.push_back({ids.back(), "torus", torus(24, 8, 1.0, 0.15 + 0.002 * i)});
  }
  EXPECT_NO_FATAL_FAILURE(test::ingest_all(server.address(), tori));
  return ids;
}

// Retrieve expands only the candidates that can reach its answer (core expanded_prefix, docs/
// design.md §6.1; the bound itself is tested in tests/retrieval_test.cpp): over 160 tori, with the
// rerank limited to 8 so that the first 9 by expanded distance are all it needs, its hits are
// still retrieval_order's over every stored vector, on queries where the bound leaves most of the
// candidates unexpanded.
TEST(Service, RetrieveExpandsOnlyTheCandidatesItNeedsAndAnswersAsTheWholeExpansion) {
  test::TempDir dir;
  server::ServerOptions o = options_for(dir.sub("db"));
  o.max_rerank = 8;
  o.retrieval.collection = {};  // the query expansion (srd-server --retrieval-collection-rerank none)
  server::Server server(o);
  auto stub = test::stub_for(server.address());
  const std::map<std::string, std::vector<float>> vectors = stored_vectors(*stub, ingest_tori(server));
  const int e = o.retrieval.query_expansion;
  int pruned = 0;
  for (const std::string query : {"t1000", "t1040", "t1081", "t1159"}) {
    const auto [others, collection] = others_of(vectors, query);
    const std::vector<int> order = retrieval_order(vectors.at(query), collection, e);
    std::vector<std::string> want;
    for (int i = 0; i < 8; ++i) want.push_back(others[order[i]]);
    EXPECT_EQ(hit_ids(retrieve(*stub, query, 8, v1::CHIRALITY_ANY)), want) << query;
    // What the bound expands of these 159, in raw order (the server's input to expanded_prefix).
    std::vector<double> raw;
    std::vector<const std::vector<float>*> by_raw;
    for (int i : retrieval_order(vectors.at(query), collection, 0))
      raw.push_back(retrieval_distance(vectors.at(query), *collection[i])), by_raw.push_back(collection[i]);
    const std::vector<const std::vector<float>*> neighbours(by_raw.begin(), by_raw.begin() + e);
    std::vector<double> neighbour_raw(raw.begin(), raw.begin() + e);
    const size_t expanded = expanded_prefix(raw, by_raw, neighbours, neighbour_raw, 9).size();
    std::printf("%s: %zu of 159 candidates expanded\n", query.c_str(), expanded);
    pruned += expanded < 159;
  }
  EXPECT_GE(pruned, 3);  // so the comparison sees answers that left candidates out
}

// The collection re-rank (the default) ranks only the first max(pool, max_rerank + 1) candidates
// by raw distance (design.md §6.10): over the 160 tori with a pool of 16 and the rerank limited to
// 24, the 20 hits — the pool's 16 re-ranked, then 4 beyond it in raw order — are retrieval_order's
// over every stored vector.
TEST(Service, RetrieveReranksThePoolAndAnswersAsTheWholeCollectionRerank) {
  test::TempDir dir;
  server::ServerOptions o = options_for(dir.sub("db"));
  o.max_rerank = 24;
  o.retrieval.collection.pool = 16;
  ASSERT_EQ(o.retrieval.collection.method, CollectionRerank::kKReciprocal);
  server::Server server(o);
  auto stub = test::stub_for(server.address());
  const std::map<std::string, std::vector<float>> vectors = stored_vectors(*stub, ingest_tori(server));
  int reordered = 0;
  for (const std::string query : {"t1000", "t1040", "t1081", "t1159"}) {
    const auto [others, collection] = others_of(vectors, query);
    const std::vector<int> order = retrieval_order(vectors.at(query), collection, o.retrieval);
    std::vector<std::string> want;
    for (int i = 0; i < 20; ++i) want.push_back(others[order[i]]);
    EXPECT_EQ(hit_ids(retrieve(*stub, query, 20, v1::CHIRALITY_ANY)), want) << query;
    std::vector<std::string> plain;  // the raw order
    for (int i : retrieval_order(vectors.at(query), collection, 0)) plain.push_back(others[i]);
    plain.resize(20);
    reordered += plain != want;
  }
  EXPECT_GE(reordered, 1);  // so the comparison sees the re-rank
}

// docs/design.md §1: a bilaterally symmetric body is congruent to its mirror through the left/right
// swap, so no descriptor can rank a mirror below the poses; the generated humanoid is chiral
// (left arm 1.3× the right, test::kChiralLeftArm). With the SRD cost alone the mirrors still
// scored like poses (42 of 96 pairs, chance: the swap maps the long arm to the short one
// orientation-preservingly and the SRD hardly sees limb length). The rerank's handedness is now
// the matcher's kAny decision (its decision score's distortion and HKS terms see the limbs,
// docs/design.md §4.1, §6.6): measured 96 of 96 for SAME and MIRROR, as the former two-match
// decision by the whole score. With MIRROR the roles swap: the mirrors lead; ANY is the control.
TEST_F(Retrieval, MirrorRanksBelowSameHandedPosesWithChiralitySame) {
  auto stub = test::stub_for(server_->address());
  // Of the (same-handed pose, mirror) pairs of each humanoid query, how many the wanted side
  // wins: the same-handed pose for SAME, the mirror for MIRROR.
  auto wanted_first = [&](v1::Chirality chirality, std::optional<double> weight) {
    int wins = 0, pairs = 0;
    for (const auto& [q, qc] : class_) {
      if (!is_human(q)) continue;
      const v1::RetrieveResponse r = retrieve(*stub, q, 11, chirality, nullptr, weight);
      std::map<std::string, int> rank;
      for (int i = 0; i < r.hits_size(); ++i) rank[r.hits(i).id()] = i;
      for (const auto& [a, ac] : class_)
        for (const auto& [b, bc] : class_) {
          if (a == q || b == q || !is_human(a) || !is_human(b) || ac != qc || bc == qc) continue;
          ++pairs;  // a same-handed as the query, b opposite
          wins += chirality == v1::CHIRALITY_MIRROR ? rank.at(b) < rank.at(a) : rank.at(a) < rank.at(b);
        }
    }
    std::printf("chirality %d, distortion weight %s: %d of %d pairs rank the wanted side first\n",
                static_cast<int>(chirality), weight ? std::to_string(*weight).c_str() : "default", wins, pairs);
    EXPECT_EQ(pairs, 96);
    return wins;
  };
  EXPECT_GE(wanted_first(v1::CHIRALITY_SAME, std::nullopt), 86);    // measured 96 of 96
  EXPECT_GE(wanted_first(v1::CHIRALITY_MIRROR, std::nullopt), 86);  // measured 96
  // The control: with ANY similarity alone orders them, and the retrieval vector cannot see a
  // reflection (core/retrieval.hpp), so the handedness of the kAny matches is what SAME and
  // MIRROR add.
  EXPECT_LE(wanted_first(v1::CHIRALITY_ANY, std::nullopt), 72);  // measured 40
}

// A Retrieve hit's handedness is the rerank's one kAny match (core/retrieval.hpp rerank): the
// same `mirrored`, chirality_margin and chirality_frame (present or absent alike) as a Match RPC
// of the query and the hit with chirality ANY, whatever chirality the Retrieve asked; its
// distortion is that match's too.
void expect_hits_decide_as_match_rpcs(v1::Srd::Stub& stub, const std::string& query, const v1::RetrieveResponse& r,
                                      int* frames = nullptr) {
  for (const v1::RetrieveHit& hit : r.hits()) {
    const v1::MatchResponse m =
        match_with(stub, query, hit.id(), [](v1::MatchRequest& q) { q.set_chirality(v1::CHIRALITY_ANY); });
    EXPECT_EQ(hit.mirrored(), m.mirrored()) << query << " " << hit.id();
    EXPECT_EQ(hit.has_chirality_margin(), m.has_chirality_margin()) << query << " " << hit.id();
    EXPECT_EQ(hit.chirality_margin(), m.chirality_margin()) << query << " " << hit.id();
    EXPECT_EQ(hit.has_chirality_frame(), m.has_chirality_frame()) << query << " " << hit.id();
    EXPECT_EQ(hit.chirality_frame(), m.chirality_frame()) << query << " " << hit.id();
    EXPECT_EQ(hit.distortion(), m.distortion()) << query << " " << hit.id();
    EXPECT_EQ(hit.has_chirality_margin(), m.srd_decided()) << query << " " << hit.id();  // decided: ≥ 4 extremes a side
    if (frames) *frames += hit.has_chirality_frame();
  }
}

TEST_F(Retrieval, EveryHitDecidesHandednessAsTheMatchRpc) {
  auto stub = test::stub_for(server_->address());
  int hits = 0, mirrored = 0, decided = 0;
  for (const auto& [id, cls] : class_)
    for (const v1::Chirality chirality : {v1::CHIRALITY_ANY, v1::CHIRALITY_SAME, v1::CHIRALITY_MIRROR}) {
      const v1::RetrieveResponse r = retrieve(*stub, id, 11, chirality);
      ASSERT_EQ(r.hits_size(), 11);
      expect_hits_decide_as_match_rpcs(*stub, id, r);
      hits += r.hits_size();
      for (const v1::RetrieveHit& h : r.hits()) mirrored += h.mirrored(), decided += h.has_chirality_margin();
    }
  std::printf("%d hits, %d with a margin (both shapes with ≥ 4 extremes), %d decided mirrored, each as its Match RPC\n",
              hits, decided, mirrored);
  EXPECT_EQ(hits, 12 * 3 * 11);
  EXPECT_GT(decided, hits / 2);  // measured 330 of 396: a sphere has fewer than 4 extremes
}

// The same on SHREC'07 hands, where the protrusion frame decides (docs/chirality.md): 185 and
// 189 and 189's exact mirror, in process (skipped without the data).
TEST(RetrievalShrec, HandHitsDecideAsTheMatchRpc) {
  const std::string meshes = std::string(SRD_DATA_DIR) + "/shrec07/meshes";
  if (!std::filesystem::exists(meshes + "/185.off")) GTEST_SKIP() << "no SHREC'07 data at " << meshes;
  test::TempDir dir;
  server::Server server(options_for(dir.sub("db")));
  auto stub = test::stub_for(server.address());
  const Mesh h185 = read_mesh(meshes + "/185.off"), h189 = read_mesh(meshes + "/189.off");
  ASSERT_TRUE(ingest(*stub, "185", h185).ok());
  ASSERT_TRUE(ingest(*stub, "189", h189).ok());
  ASSERT_TRUE(ingest(*stub, "189m", mirrored(h189)).ok());
  int frames = 0;
  for (const v1::Chirality chirality : {v1::CHIRALITY_ANY, v1::CHIRALITY_SAME}) {
    const v1::RetrieveResponse r = retrieve(*stub, "185", 2, chirality);
    ASSERT_EQ(r.hits_size(), 2);
    expect_hits_decide_as_match_rpcs(*stub, "185", r, &frames);
    std::map<std::string, bool> decided;
    for (const v1::RetrieveHit& h : r.hits()) {
      decided[h.id()] = h.mirrored();
      std::printf("185 -> %s: mirrored %d, margin %.4f, frame %s\n", h.id().c_str(), h.mirrored(), h.chirality_margin(),
                  h.has_chirality_frame() ? std::to_string(h.chirality_frame()).c_str() : "absent");
    }
    EXPECT_NE(decided.at("189"), decided.at("189m"));  // an exact mirror pair is decided apart
    EXPECT_TRUE(decided.at("189"));  // and rightly: 185 and 189 differ in handedness (the junction frame)
  }
  EXPECT_GT(frames, 0);  // the frame decided at least one hit (185 -> 189: margin 0.012, docs/chirality.md)
}

}  // namespace
}  // namespace srd
