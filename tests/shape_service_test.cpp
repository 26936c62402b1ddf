// ShapeService without sockets: constructed over a ShapeStore and called directly on the
// generated shape set of the gRPC tests (tests/server_fixtures.hpp). Beside it an in-process
// Server over its own store ingests the same shapes; every direct answer equals the gRPC
// path's, field for field, but for the timings (ingested_unix_ms, features_ms, timings_ms,
// match_ms). The request validation functions and the error kinds are tested on their own.

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <string>

#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/request_validation.hpp"
#include "server/shape_service.hpp"
#include "server/shape_store.hpp"
#include "server/status.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"

namespace srd {
namespace {

using test::context;

void clear_times(v1::ShapeSummary& s) {
  s.clear_ingested_unix_ms();
  s.clear_features_ms();
}
void clear_times(v1::IngestResponse& r) { clear_times(*r.mutable_summary()); }
void clear_times(v1::GetResponse& r) {
  clear_times(*r.mutable_record()->mutable_summary());
  r.mutable_record()->mutable_features()->clear_timings_ms();
}
void clear_times(v1::ListResponse& r) {
  for (auto& s : *r.mutable_shapes()) clear_times(s);
}
void clear_times(v1::MatchResponse& r) { r.clear_match_ms(); }
void clear_times(google::protobuf::Message&) {}

// a == b but for the timings, with the differences in the message when not.
template <class Message>
::testing::AssertionResult same_answer(Message a, Message b) {
  clear_times(a);
  clear_times(b);
  std::string differences;
  google::protobuf::util::MessageDifferencer differencer;
  differencer.ReportDifferencesToString(&differences);
  if (differencer.Compare(a, b)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << differences;
}

// The kind of srd::Error that `call` throws (kInternal with a failure when it throws none).
template <class Call>
ErrorKind kind_thrown(Call&& call, std::string* message = nullptr) {
  try {
    call();
  } catch (const Error& e) {
    if (message) *message = e.what();
    return e.kind();
  }
  ADD_FAILURE() << "no srd::Error thrown";
  return ErrorKind::kInternal;
}

// The generated set ingested once per process: directly into a ShapeService over a ShapeStore,
// and over gRPC into a Server with the same options.
class ShapeServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    options_ = new server::ServerOptions(test::quiet_options(dir_->sub("direct")));
    store_ = new server::ShapeStore(options_->db_path, feature_parameters(options_->features));
    service_ = new server::ShapeService(*store_, *options_);
    server_ = new server::Server(test::quiet_options(dir_->sub("rpc")));
    auto stub = test::stub_for(server_->address());
    for (const auto& s : test::generated_set(4)) {
      v1::IngestRequest request;
      request.set_id(s.id);
      *request.mutable_mesh() = test::mesh_message(s.mesh);
      service_->ingest(request, direct_ingest_[s.id]);
      const grpc::Status status = stub->Ingest(context().get(), request, &rpc_ingest_[s.id]);
      ASSERT_TRUE(status.ok()) << s.id << ": " << status.error_message();
      meshes_[s.id] = s.mesh;
      class_[s.id] = s.shape_class;
    }
  }
  static void TearDownTestSuite() {
    delete server_;
    delete service_;
    delete store_;
    delete options_;
    delete dir_;
  }
  static bool is_human(const std::string& id) { return class_[id] == "humanoid" || class_[id] == "mirror"; }

  template <class Request, class Response, class Rpc>
  static Response rpc(Rpc method, const Request& request) {
    auto stub = test::stub_for(server_->address());
    Response response;
    const grpc::Status status = ((*stub).*method)(context().get(), request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response;
  }

  static test::TempDir* dir_;
  static server::ServerOptions* options_;
  static server::ShapeStore* store_;
  static server::ShapeService* service_;
  static server::Server* server_;
  static std::map<std::string, v1::IngestResponse> direct_ingest_, rpc_ingest_;
  static std::map<std::string, Mesh> meshes_;
  static std::map<std::string, std::string> class_;
};
test::TempDir* ShapeServiceTest::dir_ = nullptr;
server::ServerOptions* ShapeServiceTest::options_ = nullptr;
server::ShapeStore* ShapeServiceTest::store_ = nullptr;
server::ShapeService* ShapeServiceTest::service_ = nullptr;
server::Server* ShapeServiceTest::server_ = nullptr;
std::map<std::string, v1::IngestResponse> ShapeServiceTest::direct_ingest_, ShapeServiceTest::rpc_ingest_;
std::map<std::string, Mesh> ShapeServiceTest::meshes_;
std::map<std::string, std::string> ShapeServiceTest::class_;

TEST_F(ShapeServiceTest, IngestAnswersLikeTheRpc) {
  ASSERT_EQ(direct_ingest_.size(), 12u);
  for (const auto& [id, direct] : direct_ingest_) {
    EXPECT_TRUE(same_answer(direct, rpc_ingest_.at(id))) << id;
    EXPECT_EQ(direct.summary().id(), id);
    EXPECT_EQ(direct.summary().num_input_vertices(), meshes_.at(id).num_vertices());
    EXPECT_TRUE(direct.summary().parameters_match());
    EXPECT_FALSE(direct.skipped());
    std::printf("%s: %d extreme points\n", id.c_str(), direct.summary().num_extreme());
    if (is_human(id)) {
      EXPECT_GE(direct.summary().num_extreme(), 4) << id;
    }
  }
  // Again: skipped with skip_existing (the stored summary), refused without.
  v1::IngestRequest again;
  again.set_id("humanoid-0");
  *again.mutable_mesh() = test::mesh_message(meshes_.at("humanoid-0"));
  again.set_skip_existing(true);
  v1::IngestResponse skipped;
  service_->ingest(again, skipped);
  EXPECT_TRUE(skipped.skipped());
  EXPECT_TRUE(same_answer(skipped.summary(), direct_ingest_.at("humanoid-0").summary()));
  again.set_skip_existing(false);
  v1::IngestResponse refused;
  EXPECT_EQ(kind_thrown([&] { service_->ingest(again, refused); }), ErrorKind::kFailedPrecondition);
  EXPECT_EQ(server::mapped_status([&] { service_->ingest(again, refused); }).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(ShapeServiceTest, GetAndListAnswerLikeTheRpc) {
  for (const auto& [id, cls] : class_) {
    v1::GetRequest request;
    request.set_id(id);
    request.set_include_features(true);
    v1::GetResponse direct;
    service_->get(request, direct);
    EXPECT_TRUE(same_answer(direct, rpc<v1::GetRequest, v1::GetResponse>(&v1::Srd::Stub::Get, request))) << id;
    EXPECT_EQ(direct.record().features().extreme_size(), direct.record().summary().num_extreme());
  }
  v1::ListRequest request;
  request.set_page_size(5);
  std::vector<std::string> ids;
  int pages = 0;
  do {
    v1::ListResponse direct;
    service_->list(request, direct);
    EXPECT_TRUE(same_answer(direct, rpc<v1::ListRequest, v1::ListResponse>(&v1::Srd::Stub::List, request)));
    EXPECT_EQ(direct.total(), 12);
    for (const auto& s : direct.shapes()) ids.push_back(s.id());
    request.set_page_token(direct.next_page_token());
    ++pages;
  } while (!request.page_token().empty() && pages < 10);
  EXPECT_EQ(pages, 3);
  std::vector<std::string> all;
  for (const auto& [id, cls] : class_) all.push_back(id);
  EXPECT_EQ(ids, all);  // id order
}

// Pose to pose, to a mirror with either chirality rule, dense, the partial search, consensus
// through two other poses, and shapes with fewer than 4 extreme points.
TEST_F(ShapeServiceTest, MatchAnswersLikeTheRpc) {
  auto request_for = [](const std::string& a, const std::string& b) {
    v1::MatchRequest r;
    r.mutable_source()->set_id(a);
    r.mutable_target()->set_id(b);
    return r;
  };
  std::vector<v1::MatchRequest> requests;
  requests.push_back(request_for("humanoid-0", "humanoid-1"));
  requests.push_back(request_for("humanoid-0", "humanoid-1"));
  requests.back().set_dense(true);
  requests.push_back(request_for("humanoid-0", "mirror-0"));
  requests.push_back(request_for("humanoid-0", "mirror-0"));
  requests.back().set_chirality(v1::CHIRALITY_ANY);
  requests.push_back(request_for("humanoid-2", "humanoid-3"));
  requests.back().set_method(v1::MATCH_METHOD_PARTIAL);
  requests.push_back(request_for("humanoid-0", "humanoid-1"));
  requests.back().set_method(v1::MATCH_METHOD_PARTIAL);
  requests.back().add_consensus_ids("humanoid-2");
  requests.back().add_consensus_ids("humanoid-3");
  requests.push_back(request_for("sphere-1", "torus-0"));  // 2 and 6 extreme points
  std::vector<v1::MatchResponse> direct(requests.size());
  for (size_t i = 0; i < requests.size(); ++i) {
    service_->match(requests[i], direct[i]);
    EXPECT_TRUE(same_answer(direct[i], rpc<v1::MatchRequest, v1::MatchResponse>(&v1::Srd::Stub::Match, requests[i])))
        << requests[i].ShortDebugString();
  }
  // Pose to pose: the sparse map near the identity (same connectivity), every vertex mapped.
  const double error = test::median_sparse_error(direct[0], meshes_.at("humanoid-1"));
  std::printf("humanoid-0 -> humanoid-1: cost %.4f, median sparse error %.4f of the height\n", direct[0].cost(), error);
  EXPECT_TRUE(direct[0].srd_decided());
  EXPECT_LT(error, 0.1);
  EXPECT_EQ(direct[1].dense_size(), meshes_.at("humanoid-0").num_vertices());
  EXPECT_TRUE(direct[3].mirrored());  // ANY finds the mirror's comparison the smaller
  EXPECT_EQ(direct[5].direct_support(), 15);  // the poses agree: the direct assignment stands
  EXPECT_EQ(direct[5].consensus_through(), "");
  EXPECT_FALSE(direct[6].srd_decided());
}

TEST_F(ShapeServiceTest, RetrieveAnswersLikeTheRpc) {
  for (const v1::Chirality chirality : {v1::CHIRALITY_ANY, v1::CHIRALITY_SAME, v1::CHIRALITY_MIRROR}) {
    int humans_first = 0, queries = 0;
    for (const auto& [id, cls] : class_) {
      if (!is_human(id)) continue;
      v1::RetrieveRequest request;
      request.mutable_query()->set_id(id);
      request.set_k(11);
      request.set_chirality(chirality);
      v1::RetrieveResponse direct;
      service_->retrieve(request, direct);
      EXPECT_TRUE(same_answer(direct, rpc<v1::RetrieveRequest, v1::RetrieveResponse>(&v1::Srd::Stub::Retrieve, request)))
          << id << " chirality " << chirality;
      ASSERT_EQ(direct.hits_size(), 11);
      int leading = 0;
      while (leading < direct.hits_size() && is_human(direct.hits(leading).id())) ++leading;
      humans_first += leading == 7;
      ++queries;
    }
    // As the gRPC Retrieval test: with ANY the 7 other humanoids lead for every query (with SAME
    // and MIRROR the handedness groups come first, core/handedness.hpp).
    if (chirality == v1::CHIRALITY_ANY) {
      EXPECT_EQ(humans_first, queries) << "chirality " << chirality;
    }
  }
  // The request's weight, 0: the SRD alone in the rerank, the same answer both ways; the scores
  // are the retrieval distances (the match has no weight in them by default).
  v1::RetrieveRequest request;
  request.mutable_query()->set_id("humanoid-0");
  request.set_k(5);
  request.set_rerank_distortion_weight(0);
  v1::RetrieveResponse direct;
  service_->retrieve(request, direct);
  EXPECT_TRUE(same_answer(direct, rpc<v1::RetrieveRequest, v1::RetrieveResponse>(&v1::Srd::Stub::Retrieve, request)));
  for (const auto& hit : direct.hits()) EXPECT_EQ(hit.score(), hit.prefilter_distance()) << hit.id();
}

// Retrieve by a stored id takes the query's vector from its index record, read with its features
// from one snapshot (ShapeStore::get_with_index), instead of computing it: that vector is the one
// the features give, float for float, and the answer is the one an inline query of the same
// features gets (exclude_id the same id).
TEST_F(ShapeServiceTest, StoredQueryReadsItsIndexRecordsVector) {
  for (const auto& [id, cls] : class_) {
    const std::optional<server::ShapeStore::Stored> stored = store_->get_with_index(id);
    ASSERT_TRUE(stored.has_value()) << id;
    EXPECT_EQ(stored->index.summary().id(), id);
    const std::vector<float> computed = retrieval_vector(server::from_proto(stored->record.features()));
    const std::vector<float> kept(stored->index.retrieval_vector().begin(), stored->index.retrieval_vector().end());
    EXPECT_EQ(kept, computed) << id;

    v1::RetrieveRequest by_id, inline_features;
    by_id.mutable_query()->set_id(id);
    by_id.set_k(6);
    inline_features = by_id;
    *inline_features.mutable_query()->mutable_features() = stored->record.features();
    inline_features.set_exclude_id(id);
    v1::RetrieveResponse a, b;
    service_->retrieve(by_id, a);
    service_->retrieve(inline_features, b);
    EXPECT_TRUE(same_answer(a, b)) << id;
  }
  EXPECT_FALSE(store_->get_with_index("no-such-shape").has_value());
}

// ServerOptions::warmup_queries (and heap_reserve_mb): a service opened on the same store with a warm-up runs it in its
// constructor (warmup_ms > 0) and answers exactly as the one without; the warm-up's ids are spread
// over the store's id order, distinct, at most as many as asked, all of them when asked for more.
TEST_F(ShapeServiceTest, WarmUpAtStartChangesNoAnswer) {
  const std::vector<std::string> five = service_->index().spread_ids(5);
  ASSERT_EQ(five.size(), 5u);
  EXPECT_TRUE(std::is_sorted(five.begin(), five.end()));
  EXPECT_EQ(std::adjacent_find(five.begin(), five.end()), five.end());
  EXPECT_EQ(five.front(), class_.begin()->first);  // the first id, then every 12/5-th
  EXPECT_EQ(service_->index().spread_ids(100).size(), class_.size());
  EXPECT_TRUE(service_->index().spread_ids(0).empty());
  EXPECT_EQ(service_->warmup_ms(), 0);

  server::ServerOptions options = *options_;
  options.warmup_queries = 5;
  options.heap_reserve_mb = 8;  // and the heap reserve (HeapReserve.* below)
  const server::ShapeService warmed(*store_, options);
  EXPECT_GT(warmed.warmup_ms(), 0);
  EXPECT_GT(warmed.heap_reserve_ms(), 0);
  EXPECT_EQ(service_->heap_reserve_ms(), 0);
  for (const auto& [id, cls] : class_) {
    v1::RetrieveRequest request;
    request.mutable_query()->set_id(id);
    request.set_k(5);
    v1::RetrieveResponse a, b;
    service_->retrieve(request, a);
    warmed.retrieve(request, b);
    EXPECT_TRUE(same_answer(a, b)) << id;
  }
}

// ServerOptions::heap_reserve_mb = auto (srd-server --heap-reserve-mb auto): the block cache's MB
// and the serving heap's once the stored features are at least as large as the cache, none below
// (this fixture's dozen shapes); a number as given; 0 by default.
TEST_F(ShapeServiceTest, HeapReserveAutoIsTheBlockCacheAndTheServingHeapOnceTheFeaturesFillIt) {
  constexpr int64_t kMb = int64_t{1} << 20;
  constexpr int kHeap = server::kServingHeapMb;
  EXPECT_EQ(server::heap_reserve_for(server::kHeapReserveAuto, 500 * kMb, 128 * kMb), 128 + kHeap);
  EXPECT_EQ(server::heap_reserve_for(server::kHeapReserveAuto, 128 * kMb, 128 * kMb), 128 + kHeap);
  EXPECT_EQ(server::heap_reserve_for(server::kHeapReserveAuto, 128 * kMb - 1, 128 * kMb), 0);
  EXPECT_EQ(server::heap_reserve_for(server::kHeapReserveAuto, 10 * kMb, kMb / 2), 1 + kHeap);  // rounded up
  EXPECT_EQ(server::heap_reserve_for(server::kHeapReserveAuto, 10 * kMb, 0), 0);               // no cache
  EXPECT_EQ(server::heap_reserve_for(0, 500 * kMb, 128 * kMb), 0);
  EXPECT_EQ(server::heap_reserve_for(192, kMb, 128 * kMb), 192);

  EXPECT_EQ(server::ServerOptions{}.heap_reserve_mb, 0);
  EXPECT_EQ(service_->heap_reserve_mb(), 0);
  store_->compact();  // the features in SST files, as a restarted server finds them
  const int64_t features = store_->family_bytes("features");
  ASSERT_GT(features, 0);
  server::ServerOptions options = *options_;
  options.heap_reserve_mb = server::kHeapReserveAuto;
  ASSERT_LT(features, options.store.block_cache_bytes);
  EXPECT_EQ(server::ShapeService(*store_, options).heap_reserve_mb(), 0);  // auto on this small store: none
  options.store.block_cache_bytes = features;  // as if the features filled the cache
  const server::ShapeService reserved(*store_, options);
  EXPECT_EQ(reserved.heap_reserve_mb(), (features + kMb - 1) / kMb + kHeap);
  EXPECT_GT(reserved.heap_reserve_ms(), 0);
}

// ServerOptions::heap_reserve_mb's mechanism: 64 MB touched and freed stay resident (the allocator
// keeps the pages), and the ingest's release hands them back. Only with tcmalloc (the sanitizer
// trees run glibc's or the sanitizer's allocator, which keep nothing of the kind).
TEST(HeapReserve, TouchedPagesStayWithTheAllocatorUntilReleased) {
  if (!server::tcmalloc_linked()) GTEST_SKIP() << "tcmalloc is not linked (SRD_USE_TCMALLOC=OFF)";
  server::release_free_memory();
  const double before = test::rss_mb(getpid());
  EXPECT_GT(server::reserve_heap(64), 0);
  const double reserved = test::rss_mb(getpid());
  std::printf("RSS %.1f MB, after reserving 64 MB %.1f MB\n", before, reserved);
  EXPECT_GT(reserved - before, 48);
  server::release_free_memory();
  const double released = test::rss_mb(getpid());
  std::printf("after the release %.1f MB\n", released);
  EXPECT_LT(released, reserved - 48);
  EXPECT_EQ(server::reserve_heap(0), 0);
}

// srd-router's stages (docs/design.md §6.2) recompose one server's Retrieve: NEIGHBOURS gives the
// query's query_expansion nearest with their vectors; FULL given those as expansion_vectors
// answers exactly as without; CANDIDATES lists the candidates in that answer's distance order;
// RERANK of the answer's ids gives the very same hits; an id not stored is left out.
TEST_F(ShapeServiceTest, RouterStagesRecomposeTheWholeRetrieve) {
  // The query expansion's stages (srd-server --retrieval-collection-rerank none); the collection
  // re-rank's are tests/server_router_test.cpp's RouterCollectionCluster.
  server::ServerOptions options = *options_;
  options.retrieval.collection = {};
  const server::ShapeService service(*store_, options);
  const int expansion = options.retrieval.query_expansion;
  ASSERT_GT(expansion, 0);
  for (const char* id : {"humanoid-0", "sphere-1"})
    for (const v1::Chirality chirality : {v1::CHIRALITY_ANY, v1::CHIRALITY_SAME, v1::CHIRALITY_MIRROR}) {
      const std::string what = std::string(id) + " " + v1::Chirality_Name(chirality);
      v1::RetrieveRequest request;
      request.mutable_query()->set_id(id);
      request.set_k(5);
      request.set_chirality(chirality);
      v1::RetrieveResponse whole;
      service.retrieve(request, whole);
      ASSERT_EQ(whole.hits_size(), 5) << what;

      v1::RetrieveRequest staged = request;
      staged.set_stage(v1::RETRIEVE_STAGE_NEIGHBOURS);
      v1::RetrieveResponse neighbours;
      service.retrieve(staged, neighbours);
      EXPECT_EQ(neighbours.query_expansion(), expansion);
      EXPECT_EQ(neighbours.max_rerank(), server::ServerOptions{}.max_rerank);
      EXPECT_EQ(neighbours.considered(), whole.considered());
      ASSERT_EQ(neighbours.hits_size(), expansion) << what;
      for (int m = 0; m < expansion; ++m) {
        const v1::RetrieveHit& h = neighbours.hits(m);
        EXPECT_NE(h.id(), id);
        EXPECT_EQ(h.retrieval_vector_size(), retrieval_vector_size(feature_parameters(options.features)));
        EXPECT_EQ(h.prefilter_distance(), h.retrieval_distance());
        if (m > 0) {
          EXPECT_LE(neighbours.hits(m - 1).retrieval_distance(), h.retrieval_distance()) << what;
        }
        v1::RetrievalVector* v = staged.add_expansion_vectors();
        v->mutable_values()->CopyFrom(h.retrieval_vector());
      }

      staged.set_stage(v1::RETRIEVE_STAGE_FULL);
      v1::RetrieveResponse given;
      service.retrieve(staged, given);
      EXPECT_TRUE(same_answer(given, whole)) << what;

      staged.set_stage(v1::RETRIEVE_STAGE_CANDIDATES);
      staged.set_k(whole.reranked());
      v1::RetrieveResponse candidates;
      service.retrieve(staged, candidates);
      ASSERT_EQ(candidates.hits_size(), whole.reranked()) << what;
      std::set<std::string> reranked_ids;
      for (const v1::RetrieveHit& h : candidates.hits()) reranked_ids.insert(h.id());
      for (const v1::RetrieveHit& h : whole.hits()) {
        EXPECT_TRUE(reranked_ids.count(h.id())) << what << ": " << h.id();
        for (const v1::RetrieveHit& c : candidates.hits())
          if (c.id() == h.id()) {
            EXPECT_EQ(c.prefilter_distance(), h.prefilter_distance()) << what;
            EXPECT_EQ(c.retrieval_distance(), h.retrieval_distance()) << what;
          }
      }
      for (int i = 1; i < candidates.hits_size(); ++i)
        EXPECT_LE(candidates.hits(i - 1).prefilter_distance(), candidates.hits(i).prefilter_distance()) << what;

      staged.set_stage(v1::RETRIEVE_STAGE_RERANK);
      for (const v1::RetrieveHit& h : whole.hits()) staged.add_rerank_ids(h.id());
      staged.add_rerank_ids("not-stored");
      v1::RetrieveResponse reranked;
      service.retrieve(staged, reranked);
      ASSERT_EQ(reranked.hits_size(), whole.hits_size()) << what;  // "not-stored" left out
      for (int i = 0; i < whole.hits_size(); ++i) EXPECT_TRUE(same_answer(reranked.hits(i), whole.hits(i))) << what << " " << i;
    }
}

TEST_F(ShapeServiceTest, DeleteAnswersLikeTheRpc) {
  v1::IngestRequest extra;
  extra.set_id("extra");
  *extra.mutable_mesh() = test::mesh_message(icosphere(2));
  v1::IngestResponse ingested;
  service_->ingest(extra, ingested);
  rpc<v1::IngestRequest, v1::IngestResponse>(&v1::Srd::Stub::Ingest, extra);
  v1::DeleteRequest request;
  request.set_id("extra");
  v1::DeleteResponse direct;
  service_->remove(request, direct);
  EXPECT_TRUE(same_answer(direct, rpc<v1::DeleteRequest, v1::DeleteResponse>(&v1::Srd::Stub::Delete, request)));
  EXPECT_TRUE(direct.deleted());
  EXPECT_EQ(kind_thrown([&] { service_->remove(request, direct); }), ErrorKind::kNotFound);
  v1::GetRequest get;
  get.set_id("extra");
  v1::GetResponse got;
  EXPECT_EQ(kind_thrown([&] { service_->get(get, got); }), ErrorKind::kNotFound);
  v1::ListResponse list;
  service_->list({}, list);
  EXPECT_EQ(list.total(), 12);
  EXPECT_FALSE(store_->contains("extra"));
}

TEST_F(ShapeServiceTest, StatsCountTheStoredShapes) {
  v1::StatsResponse stats;
  service_->stats(stats);
  EXPECT_EQ(stats.stored_shapes(), 12);
  EXPECT_TRUE(same_answer(stats.parameters(), server::to_proto(feature_parameters(options_->features))));
}

// Every check of request_validation.hpp, alone: the kind and the field named.
// Each validate_* refuses a bad request with kInvalidArgument and a message naming the field.
template <typename Call>
std::string refused(Call&& call) {
  std::string message;
  EXPECT_EQ(kind_thrown(call, &message), ErrorKind::kInvalidArgument);
  return message;
}

// A Retrieve request every check below starts from: valid at the default limits.
v1::RetrieveRequest valid_retrieve() {
  v1::RetrieveRequest retrieve;
  retrieve.mutable_query()->set_id("a");
  retrieve.set_k(3);
  return retrieve;
}

TEST(RequestValidation, IdsIngestAndListNameTheField) {
  const server::ServiceLimits limits;  // ServerOptions' defaults
  EXPECT_EQ(limits.max_k, server::ServerOptions{}.max_k);
  EXPECT_EQ(limits.max_vertices, server::ServerOptions{}.max_vertices);
  EXPECT_EQ(limits.max_consensus_ids, server::ServerOptions{}.max_consensus_ids);
  server::validate_id(std::string(200, 'a'));
  EXPECT_NE(refused([] { server::validate_id(""); }).find("1 to 200 bytes"), std::string::npos);
  EXPECT_NE(refused([] { server::validate_id(std::string(201, 'a')); }).find("1 to 200 bytes"), std::string::npos);
  EXPECT_NE(refused([] { server::validate_id("a\nb"); }).find("control character"), std::string::npos);

  v1::IngestRequest ingest;
  ingest.set_id("shape");
  EXPECT_NE(refused([&] { server::validate_ingest(ingest); }).find("no mesh given"), std::string::npos);
  *ingest.mutable_mesh() = test::mesh_message(icosphere(1));
  server::validate_ingest(ingest);
  v1::ListRequest list;
  list.set_page_size(-1);
  EXPECT_NE(refused([&] { server::validate_list(list); }).find("page_size"), std::string::npos);
}

TEST(RequestValidation, MatchNamesTheField) {
  const server::ServiceLimits limits;
  v1::MatchRequest match;
  match.mutable_source()->set_id("a");
  EXPECT_NE(refused([&] { server::validate_match(match, limits); }).find("no target given"), std::string::npos);
  match.mutable_target()->set_id("b");
  EXPECT_EQ(server::validate_match(match, limits).method, MatchMethod::kPaper);
  match.set_method(v1::MATCH_METHOD_PARTIAL);
  EXPECT_EQ(server::validate_match(match, limits).method, MatchMethod::kPartial);
  match.set_metric(static_cast<v1::SrdMetric>(17));
  EXPECT_NE(refused([&] { server::validate_match(match, limits); }).find("metric 17"), std::string::npos);
  match.set_metric(v1::SRD_METRIC_DEFAULT);
  match.add_consensus_ids("b");
  EXPECT_NE(refused([&] { server::validate_match(match, limits); }).find("source or the target"), std::string::npos);
  match.set_consensus_ids(0, "c");
  match.add_consensus_ids("c");
  EXPECT_NE(refused([&] { server::validate_match(match, limits); }).find("'c' twice"), std::string::npos);
  server::ServiceLimits one = limits;
  one.max_consensus_ids = 1;
  EXPECT_NE(refused([&] { server::validate_match(match, one); }).find("at most 1 consensus_ids"), std::string::npos);
}

TEST(RequestValidation, RetrieveNamesTheField) {
  const server::ServiceLimits limits;
  v1::RetrieveRequest retrieve;
  retrieve.mutable_query()->set_id("a");
  retrieve.set_k(limits.max_k);
  server::validate_retrieve(retrieve, limits);
  for (int k : {0, limits.max_k + 1}) {
    retrieve.set_k(k);
    EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("k must be in"), std::string::npos);
  }
  retrieve.set_k(3);
  retrieve.set_rerank(-1);
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("rerank"), std::string::npos);
  retrieve.set_rerank(0);
  for (double w : {-1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    retrieve.set_rerank_distortion_weight(w);
    EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("rerank_distortion_weight"),
              std::string::npos);
  }
  retrieve.set_rerank_distortion_weight(0);
  retrieve.set_chirality(static_cast<v1::Chirality>(9));
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("chirality"), std::string::npos);
  retrieve.set_chirality(v1::CHIRALITY_SAME);
}

// srd-router's stages (docs/design.md §6.2): the stage, k per stage, expansion_vectors, rerank_ids.
TEST(RequestValidation, RetrieveStagesNameTheField) {
  const server::ServiceLimits limits;
  v1::RetrieveRequest retrieve = valid_retrieve();
  EXPECT_EQ(limits.max_rerank, server::ServerOptions{}.max_rerank);
  EXPECT_EQ(limits.retrieval_vector_size, retrieval_vector_size(feature_parameters(server::ServerOptions{}.features)));
  retrieve.set_stage(static_cast<v1::RetrieveStage>(7));
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("unknown Retrieve stage 7"), std::string::npos);
  retrieve.set_stage(v1::RETRIEVE_STAGE_CANDIDATES);
  retrieve.set_k(limits.max_rerank);  // beyond max_k, within max_rerank: the candidates stage's bound
  ASSERT_GT(limits.max_rerank, limits.max_k);
  server::validate_retrieve(retrieve, limits);
  retrieve.set_k(limits.max_rerank + 1);
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("(max_rerank) with RETRIEVE_STAGE_CANDIDATES"),
            std::string::npos);
  retrieve.set_k(0);
  retrieve.set_stage(v1::RETRIEVE_STAGE_NEIGHBOURS);  // k not read
  server::validate_retrieve(retrieve, limits);
  retrieve.set_k(3);
  v1::RetrievalVector* vector = retrieve.add_expansion_vectors();
  for (int i = 0; i < limits.retrieval_vector_size; ++i) vector->add_values(0.5f);
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("not read with RETRIEVE_STAGE_NEIGHBOURS"),
            std::string::npos);
  retrieve.set_stage(v1::RETRIEVE_STAGE_CANDIDATES);
  server::validate_retrieve(retrieve, limits);
  retrieve.set_stage(v1::RETRIEVE_STAGE_FULL);
  server::validate_retrieve(retrieve, limits);
  vector->add_values(1);
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); })
                .find("expansion_vectors[0] has " + std::to_string(limits.retrieval_vector_size + 1) +
                      " values, the server's retrieval vectors " + std::to_string(limits.retrieval_vector_size)),
            std::string::npos);
  vector->mutable_values()->RemoveLast();
  vector->set_values(2, std::numeric_limits<float>::quiet_NaN());
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("expansion_vectors[0] has a value that is not finite"),
            std::string::npos);
  vector->set_values(2, 0.5f);
  for (int i = 0; i < server::kMaxExpansionVectors; ++i) *retrieve.add_expansion_vectors() = *vector;
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("at most 64 expansion_vectors, got 65"),
            std::string::npos);
  retrieve.mutable_expansion_vectors()->DeleteSubrange(1, server::kMaxExpansionVectors);
  retrieve.add_rerank_ids("b");
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("only with RETRIEVE_STAGE_RERANK, not RETRIEVE_STAGE_FULL"),
            std::string::npos);
  retrieve.set_stage(v1::RETRIEVE_STAGE_RERANK);
  retrieve.set_k(0);  // k not read
  server::validate_retrieve(retrieve, limits);
  // rerank_distances (srd-router's collection re-rank, docs/design.md §6.10): one finite
  // distance per rerank_ids, with RERANK only.
  retrieve.add_rerank_distances(0.25);
  server::validate_retrieve(retrieve, limits);
  retrieve.add_rerank_distances(0.5);
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("one distance per rerank_ids, got 2 for 1"),
            std::string::npos);
  retrieve.mutable_rerank_distances()->RemoveLast();
  retrieve.set_rerank_distances(0, std::numeric_limits<double>::infinity());
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("rerank_distances has a value that is not finite"),
            std::string::npos);
  retrieve.set_rerank_distances(0, 0.25);
  retrieve.set_stage(v1::RETRIEVE_STAGE_FULL);
  retrieve.set_k(3);
  retrieve.clear_rerank_ids();
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); })
                .find("rerank_distances are read only with RETRIEVE_STAGE_RERANK, not RETRIEVE_STAGE_FULL"),
            std::string::npos);
  retrieve.clear_rerank_distances();
  retrieve.add_rerank_ids("b");
  retrieve.set_stage(v1::RETRIEVE_STAGE_RERANK);
  retrieve.set_k(0);
  retrieve.add_rerank_ids("b");
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("rerank_ids names 'b' twice"), std::string::npos);
  retrieve.set_rerank_ids(1, "");
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("1 to 200 bytes"), std::string::npos);
  retrieve.clear_rerank_ids();
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("needs 1 to 256 rerank_ids (max_rerank), got 0"),
            std::string::npos);
  for (int i = 0; i <= limits.max_rerank; ++i) retrieve.add_rerank_ids("s" + std::to_string(i));
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("got 257"), std::string::npos);
}

TEST(RequestValidation, RetrieveExcludeIdAndQueryNameTheField) {
  const server::ServiceLimits limits;
  v1::RetrieveRequest retrieve = valid_retrieve();
  // exclude_id: only beside a query given as features, and a valid id.
  retrieve.set_exclude_id("a");
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("exclude_id is read only with a query given as features"),
            std::string::npos);
  retrieve.mutable_query()->mutable_features();
  server::validate_retrieve(retrieve, limits);
  retrieve.set_exclude_id(std::string(201, 'x'));
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("1 to 200 bytes"), std::string::npos);
  retrieve.clear_exclude_id();
  retrieve.clear_query();
  EXPECT_NE(refused([&] { server::validate_retrieve(retrieve, limits); }).find("no query given"), std::string::npos);
}

// Shapes stored with other feature parameters are kFailedPrecondition, FAILED_PRECONDITION
// through the one mapping; a store opened with parameters other than the service's is refused.
TEST(ShapeServiceErrors, OtherFeatureParametersAreFailedPrecondition) {
  test::TempDir dir;
  const server::ServerOptions defaults = test::quiet_options(dir.sub("db"));
  v1::IngestRequest ingest;
  ingest.set_id("old");
  *ingest.mutable_mesh() = test::mesh_message(humanoid({.subdivisions = 1, .pose = {}}).mesh);
  {
    server::ShapeStore store(defaults.db_path, feature_parameters(defaults.features));
    server::ShapeService service(store, defaults);
    v1::IngestResponse response;
    service.ingest(ingest, response);
  }
  server::ServerOptions other = defaults;
  other.features.srd.bins = 8;
  server::ShapeStore store(other.db_path, feature_parameters(other.features));
  EXPECT_EQ(kind_thrown([&] { server::ShapeService refused(store, defaults); }), ErrorKind::kInvalidArgument);
  server::ShapeService service(store, other);
  ingest.set_id("new");
  v1::IngestResponse response;
  service.ingest(ingest, response);

  v1::MatchRequest match;
  match.mutable_source()->set_id("new");
  match.mutable_target()->set_id("old");
  v1::MatchResponse matched;
  std::string message;
  EXPECT_EQ(kind_thrown([&] { service.match(match, matched); }, &message), ErrorKind::kFailedPrecondition);
  EXPECT_NE(message.find("other feature parameters"), std::string::npos) << message;
  const grpc::Status status = server::mapped_status([&] { service.match(match, matched); });
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(server::grpc_code(ErrorKind::kFailedPrecondition), grpc::StatusCode::FAILED_PRECONDITION);

  v1::RetrieveRequest retrieve;
  retrieve.mutable_query()->set_id("new");
  retrieve.set_k(1);
  v1::RetrieveResponse retrieved;
  service.retrieve(retrieve, retrieved);
  EXPECT_EQ(retrieved.incompatible(), 1);
  EXPECT_EQ(retrieved.hits_size(), 0);
  v1::IngestRequest again = ingest;
  again.set_id("old");
  again.set_skip_existing(true);
  EXPECT_EQ(kind_thrown([&] { service.ingest(again, response); }), ErrorKind::kFailedPrecondition);
}

}  // namespace
}  // namespace srd
