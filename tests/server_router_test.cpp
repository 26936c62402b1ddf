// srd-router over real srd-server shards on 127.0.0.1 port 0 (build/server/srd-router): the
// placement, every Retrieve equal to one server holding all the shapes (ids, order, scores to
// the last bit), List and Stats merged, Match across shards, a stopped or frozen shard giving
// flagged partial answers and UNAVAILABLE writes, kill -9 of a shard mid-ingest losing no
// acknowledged shape and the router's health following it; TLS and tokens on the router's
// listening side and on its channels to the shards. Every call has a deadline, every child is
// reaped.

#include <algorithm>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "grpc/health/v1/health.grpc.pb.h"
#include "core/error.hpp"
#include "core/retrieval.hpp"
#include "server/convert.hpp"
#include "server/router.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"
#include "tests/test_certificates.hpp"

namespace srd {
namespace {

using test::context;
using test::ingest_all;
using test::ServerProcess;

constexpr int kShards = 3;
constexpr int kShapes = 40;

// The router's per-shard read deadline in the cluster suite: 3 s, or SRD_TEST_SHARD_DEADLINE_MS
// (.ci/sanitize sets 30000: under ASan a shard's Retrieve of its 32 best candidates, reranked by
// matching, takes more than 3 s on 2 cores, and the answer came back partial).
int shard_deadline_ms() {
  const char* value = std::getenv("SRD_TEST_SHARD_DEADLINE_MS");
  return value && std::atoi(value) > 0 ? std::atoi(value) : 3000;
}

ServerProcess start_router(const std::vector<std::string>& shards, const std::vector<std::string>& extra = {}) {
  std::string list;
  for (const auto& s : shards) list += (list.empty() ? "" : ",") + s;
  std::vector<std::string> args = {"--shards", list, "--listen", "127.0.0.1:0", "--quiet"};
  args.insert(args.end(), extra.begin(), extra.end());
  return test::start_process("srd-router", args);
}

// Kills (SIGKILL) and reaps the processes still running when it goes out of scope, so that a
// failed assertion leaves no child behind.
struct Reaper {
  std::vector<ServerProcess*> processes;
  ~Reaper() {
    for (ServerProcess* p : processes) test::reap(*p);
  }
};

// SIGTERM, and the exit code within 30 s.
int stop(ServerProcess& p) {
  kill(p.pid, SIGTERM);
  const int code = test::wait_exit(p.pid, 30);
  p.pid = -1;
  return code;
}

bool serving(const std::string& address) {
  auto stub = grpc::health::v1::Health::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  grpc::health::v1::HealthCheckResponse r;
  return stub->Check(context(2).get(), {}, &r).ok() && r.status() == grpc::health::v1::HealthCheckResponse::SERVING;
}

// Polls the health of `address` until it is (or is not) SERVING, 20 s at most.
bool await_serving(const std::string& address, bool wanted) {
  for (int i = 0; i < 200; ++i) {
    if (serving(address) == wanted) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

v1::RetrieveResponse retrieve(const std::string& address, const v1::RetrieveRequest& request, grpc::Status* status = nullptr) {
  v1::RetrieveResponse response;
  const grpc::Status s = test::stub_for(address)->Retrieve(context().get(), request, &response);
  if (status) *status = s;
  else EXPECT_TRUE(s.ok()) << s.error_message();
  return response;
}

std::vector<std::string> list_ids(const std::string& address, int page_size, int64_t* total = nullptr) {
  auto stub = test::stub_for(address);
  std::vector<std::string> ids;
  v1::ListRequest request;
  request.set_page_size(page_size);
  for (int pages = 0; pages < 1000; ++pages) {
    v1::ListResponse page;
    const grpc::Status s = stub->List(context().get(), request, &page);
    EXPECT_TRUE(s.ok()) << s.error_message();
    if (!s.ok()) break;
    if (total) *total = page.total();
    for (const auto& shape : page.shapes()) ids.push_back(shape.id());
    if (page.next_page_token().empty()) break;
    request.set_page_token(page.next_page_token());
  }
  return ids;
}

// kShards shards and a router beside one server holding every shape (the reference), the
// servers all started with `flags`; `count` shapes of test::mixed_set ingested into the one
// server and through the router. Tag: the fixture, so that each keeps its own processes.
template <typename Tag>
class ClusterBesideOneServer : public testing::Test {
 protected:
  static void start(int count, const std::vector<std::string>& flags) {
    dir_ = new test::TempDir;
    single_ = test::start_server(dir_->sub("single"), "127.0.0.1:0", flags);
    for (int i = 0; i < kShards; ++i) {
      shards_.push_back(test::start_server(dir_->sub("shard" + std::to_string(i)), "127.0.0.1:0", flags));
      names_.push_back(shards_.back().address);
    }
    router_ = start_router(names_, {"--shard-deadline-ms", std::to_string(shard_deadline_ms())});
    shapes_ = test::mixed_set(count);
    std::thread single([&] { ingest_all(single_.address, shapes_); });
    ingest_all(router_.address, shapes_);
    single.join();
  }
  static void TearDownTestSuite() {
    test::reap(router_);
    for (auto& s : shards_) test::reap(s);
    test::reap(single_);
    shards_.clear();
    names_.clear();
    delete dir_;
  }

  static inline test::TempDir* dir_ = nullptr;
  static inline ServerProcess single_, router_;
  static inline std::vector<ServerProcess> shards_;
  static inline std::vector<std::string> names_;
  static inline std::vector<test::NamedMesh> shapes_;
};

// srd-server's default flags (the router's stages need no larger --max-k), the 40 shapes.
class RouterCluster : public ClusterBesideOneServer<RouterCluster> {
 protected:
  static void SetUpTestSuite() {
    const auto begin = std::chrono::steady_clock::now();
    start(kShapes, {});
    std::printf("started the cluster and ingested %d shapes into one server and through the router in %.1f s\n",
                kShapes,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count());
  }

  static int owner(const std::string& id) { return server::owner_of(names_, id); }

  // ZStoppedShardGivesFlaggedPartialAnswers's expectations (defined beside it).
  using Ranking = std::vector<std::pair<double, std::string>>;  // (Retrieve's distance, id), nearest first
  static void expected_partial_answer(const std::string& query, int down, Ranking* expected);
  static void check_partial(const v1::RetrieveResponse& r, const char* how, int down, const Ranking& expected);
};

// Every shape is on its owner and only there; rendezvous hashing spreads 40 ids over 3 shards.
TEST_F(RouterCluster, PlacesEveryIdOnItsRendezvousOwner) {
  int sum = 0;
  for (int i = 0; i < kShards; ++i) {
    const std::vector<std::string> ids = list_ids(names_[i], 1000);
    std::printf("shard %d holds %zu shapes\n", i, ids.size());
    EXPECT_GE(ids.size(), 6u);  // 13.3 expected; the hash is fixed, so this is a fixed outcome
    for (const auto& id : ids) EXPECT_EQ(owner(id), i) << id;
    sum += static_cast<int>(ids.size());
  }
  EXPECT_EQ(sum, kShapes);
  ASSERT_TRUE(serving(router_.address));
}

// The placement hash is pinned: changing it would move every stored shape.
TEST(Placement, HashIsStableAndOwnersMoveOnlyToANewShard) {
  EXPECT_EQ(server::placement_hash("a:1", "x"), server::placement_hash("a:1", "x"));
  EXPECT_NE(server::placement_hash("a:1", "x"), server::placement_hash("a:1", "y"));
  EXPECT_NE(server::placement_hash("a:1", "x"), server::placement_hash("a:2", "x"));
  const std::vector<std::string> three = {"s0:1", "s1:1", "s2:1"};
  std::vector<std::string> four = three;
  four.push_back("s3:1");
  int moved = 0, wrong = 0;
  std::vector<int> counts(4, 0);
  for (int i = 0; i < 4000; ++i) {
    const std::string id = "shape-" + std::to_string(i);
    const int before = server::owner_of(three, id), after = server::owner_of(four, id);
    ++counts[after];
    if (before != after) ++moved;
    if (before != after && after != 3) ++wrong;  // a move goes to the new shard only
  }
  std::printf("4000 ids over 4 shards: %d %d %d %d; %d moved to the 4th\n", counts[0], counts[1], counts[2], counts[3], moved);
  EXPECT_EQ(wrong, 0);
  EXPECT_NEAR(moved, 1000, 120);  // binomial(4000, 1/4): sd 27
  for (int c : counts) EXPECT_NEAR(c, 1000, 120);
  EXPECT_EQ(server::expand_shard_template("srd-shard-{i}.srd-shard:50051", 2),
            (std::vector<std::string>{"srd-shard-0.srd-shard:50051", "srd-shard-1.srd-shard:50051"}));
  EXPECT_THROW(server::expand_shard_template("srd-shard:50051", 2), Error);
}

void expect_same_answer(const v1::RetrieveResponse& one, const v1::RetrieveResponse& routed, const std::string& what) {
  EXPECT_FALSE(routed.partial()) << what;
  EXPECT_EQ(routed.missing_shards_size(), 0) << what;
  EXPECT_EQ(routed.considered(), one.considered()) << what;
  EXPECT_EQ(routed.reranked(), one.reranked()) << what;
  EXPECT_EQ(routed.incompatible(), one.incompatible()) << what;
  ASSERT_EQ(routed.hits_size(), one.hits_size()) << what;
  for (int i = 0; i < one.hits_size(); ++i) {
    const v1::RetrieveHit &a = one.hits(i), &b = routed.hits(i);
    EXPECT_EQ(b.id(), a.id()) << what << " rank " << i;
    EXPECT_EQ(b.score(), a.score()) << what << " rank " << i;  // exactly: the same pair, the same computation
    EXPECT_EQ(b.prefilter_distance(), a.prefilter_distance()) << what << " rank " << i;
    EXPECT_EQ(b.srd_cost(), a.srd_cost()) << what << " rank " << i;
    EXPECT_EQ(b.distortion(), a.distortion()) << what << " rank " << i;
    EXPECT_EQ(b.mirrored(), a.mirrored()) << what << " rank " << i;
  }
}

// Stored queries of every class (owned by every shard), several k (the adaptive rerank stops
// after 8 or 16 of the 39 candidates for ANY, later for SAME and MIRROR), an explicit small
// rerank, every chirality, and an inline mesh query: the router's three-phase answer (query
// expansion by the collection's nearest, the global rerank loop; docs/design.md §6.2) is one
// server's answer, bit for bit, with the same count reranked.
TEST_F(RouterCluster, EveryRetrieveEqualsOneServersAnswer) {
  std::vector<v1::ShapeRef> queries;
  std::set<int> owners;
  for (const char* id : {"humanoid-0", "humanoid-3", "mirror-1", "mirror-6", "sphere-2", "sphere-9", "torus-4", "torus-8"}) {
    v1::ShapeRef ref;
    ref.set_id(id);
    queries.push_back(ref);
    owners.insert(owner(id));
  }
  // The shards' ports, and so the placement, change from run to run: add a query of each shard
  // the list missed, so that the queries' owners cover every shard.
  for (const auto& s : shapes_)
    if (owners.insert(owner(s.id)).second) {
      v1::ShapeRef ref;
      ref.set_id(s.id);
      queries.push_back(ref);
    }
  EXPECT_EQ(owners.size(), static_cast<size_t>(kShards));
  {
    v1::ShapeRef inline_mesh;
    const HumanoidPose pose{0.3, -0.2, 0.5, 0.1, 0.2, -0.1, 0.4, 0.3, 0.1};
    *inline_mesh.mutable_mesh() = test::mesh_message(
        humanoid({.subdivisions = 2, .pose = pose, .left_arm_scale = test::kChiralLeftArm}).mesh);
    queries.push_back(inline_mesh);
  }
  int compared = 0, cut = 0;
  for (const v1::ShapeRef& query : queries)
    for (const v1::Chirality chirality : {v1::CHIRALITY_SAME, v1::CHIRALITY_MIRROR, v1::CHIRALITY_ANY})
      for (const auto& [k, rerank] : std::vector<std::pair<int, int>>{{1, 0}, {5, 0}, {10, 0}, {3, 6}}) {
        v1::RetrieveRequest request;
        *request.mutable_query() = query;
        request.set_k(k);
        request.set_rerank(rerank);
        request.set_chirality(chirality);
        const std::string what = (query.has_id() ? query.id() : "<mesh>") + " k=" + std::to_string(k) +
                                 " rerank=" + std::to_string(rerank) + " chirality=" + v1::Chirality_Name(chirality);
        const v1::RetrieveResponse one = retrieve(single_.address, request);
        const v1::RetrieveResponse routed = retrieve(router_.address, request);
        ASSERT_EQ(one.hits_size(), k) << what;
        expect_same_answer(one, routed, what);
        if (one.reranked() < one.considered()) ++cut;
        ++compared;
      }
  std::printf("%d Retrieve answers compared (%d with the prefilter cutting)\n", compared, cut);
  EXPECT_EQ(compared, static_cast<int>(queries.size()) * 3 * 4);
  EXPECT_GE(compared, 9 * 3 * 4);
  EXPECT_GT(cut, 0);
}

// The collection re-rank (docs/design.md §6.10) on one server and on three shards behind the
// router, all started with --retrieval-collection-rerank k-reciprocal and a pool of 8 (smaller
// than the 15 others of each query, so candidates beyond the pool are ranked too): one server
// ranks exactly as core collection_reranked_distances over the stored retrieval vectors, and the
// router's answer is one server's, bit for bit, for every chirality, k and an explicit rerank.
class RouterCollectionCluster : public ClusterBesideOneServer<RouterCollectionCluster> {
 protected:
  static constexpr int kCollectionShapes = 16, kPool = 8;
  static void SetUpTestSuite() {
    start(kCollectionShapes, {"--retrieval-collection-rerank", "k-reciprocal", "--retrieval-collection-pool",
                              std::to_string(kPool)});
  }
};

TEST_F(RouterCollectionCluster, OneServerRanksByTheCoreCollectionRerank) {
  auto stub = test::stub_for(single_.address);
  std::map<std::string, std::vector<float>> vectors;  // by id: the server's tie order
  for (const auto& s : shapes_) {
    v1::GetRequest get;
    get.set_id(s.id);
    get.set_include_features(true);
    v1::GetResponse got;
    ASSERT_TRUE(stub->Get(context().get(), get, &got).ok()) << s.id;
    vectors[s.id] = retrieval_vector(server::from_proto(got.record().features()));
  }
  CollectionRerankOptions options = kChosenCollectionRerank;
  options.pool = kPool;
  int reordered = 0;
  for (const auto& [query, q] : vectors) {
    std::vector<std::string> ids;
    std::vector<double> raw;
    std::vector<const std::vector<float>*> others;
    for (const auto& [id, v] : vectors)
      if (id != query) ids.push_back(id), raw.push_back(retrieval_distance(q, v)), others.push_back(&v);
    const std::vector<double> d = collection_reranked_distances(raw, others, options);
    std::vector<int> order(ids.size()), plain(ids.size());
    for (size_t i = 0; i < ids.size(); ++i) order[i] = plain[i] = static_cast<int>(i);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return d[a] < d[b]; });
    std::stable_sort(plain.begin(), plain.end(), [&](int a, int b) { return raw[a] < raw[b]; });
    reordered += order != plain;
    v1::RetrieveRequest request;
    request.mutable_query()->set_id(query);
    request.set_k(static_cast<int>(ids.size()));
    request.set_chirality(v1::CHIRALITY_ANY);
    const v1::RetrieveResponse r = retrieve(single_.address, request);
    ASSERT_EQ(r.hits_size(), static_cast<int>(ids.size())) << query;
    for (int i = 0; i < r.hits_size(); ++i) {
      EXPECT_EQ(r.hits(i).id(), ids[order[i]]) << query << " rank " << i;
      EXPECT_EQ(r.hits(i).prefilter_distance(), d[order[i]]) << query << " rank " << i;
      EXPECT_EQ(r.hits(i).retrieval_distance(), raw[order[i]]) << query << " rank " << i;
    }
  }
  std::printf("the collection re-rank changes the raw order of %d of %d queries\n", reordered, kCollectionShapes);
  EXPECT_GT(reordered, 0);  // so the comparison would see the raw order
}

TEST_F(RouterCollectionCluster, EveryRetrieveEqualsOneServersAnswer) {
  int compared = 0;
  for (const auto& s : shapes_)
    for (const v1::Chirality chirality : {v1::CHIRALITY_SAME, v1::CHIRALITY_MIRROR, v1::CHIRALITY_ANY})
      for (const auto& [k, rerank] : std::vector<std::pair<int, int>>{{1, 0}, {5, 0}, {12, 0}, {3, 6}}) {
        v1::RetrieveRequest request;
        request.mutable_query()->set_id(s.id);
        request.set_k(k);
        request.set_rerank(rerank);
        request.set_chirality(chirality);
        const std::string what = s.id + " k=" + std::to_string(k) + " rerank=" + std::to_string(rerank) +
                                 " chirality=" + v1::Chirality_Name(chirality);
        const v1::RetrieveResponse one = retrieve(single_.address, request);
        const v1::RetrieveResponse routed = retrieve(router_.address, request);
        ASSERT_EQ(one.hits_size(), k) << what;
        expect_same_answer(one, routed, what);
        ++compared;
      }
  EXPECT_EQ(compared, kCollectionShapes * 3 * 4);
}

// The shards' stages are for the router to ask: a client's is refused, naming the fields.
TEST_F(RouterCluster, RefusesShardStagesFromClients) {
  v1::RetrieveRequest request;
  request.mutable_query()->set_id("humanoid-0");
  request.set_k(3);
  request.set_stage(v1::RETRIEVE_STAGE_NEIGHBOURS);
  grpc::Status status;
  retrieve(router_.address, request, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("stage, expansion_vectors, rerank_ids and rerank_distances are for its shards"),
            std::string::npos)
      << status.error_message();
  request.set_stage(v1::RETRIEVE_STAGE_FULL);
  request.add_rerank_ids("humanoid-1");
  retrieve(router_.address, request, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  request.clear_rerank_ids();
  request.add_rerank_distances(0.5);
  retrieve(router_.address, request, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  request.clear_rerank_distances();
  request.set_chirality(static_cast<v1::Chirality>(5));
  retrieve(router_.address, request, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("unknown chirality 5"), std::string::npos) << status.error_message();
}

// `srd retrieve --json` against the router prints exactly what it prints against one server
// (partial false, no missing shards).
TEST_F(RouterCluster, CliRetrieveJsonEqualsOneServer) {
  for (const char* chirality : {"same", "any"}) {
    const std::string args = std::string("retrieve humanoid-2 -k 5 --json --chirality ") + chirality + " --server ";
    const test::CliRun one = test::srd_cli(args + single_.address);
    const test::CliRun routed = test::srd_cli(args + router_.address);
    ASSERT_EQ(one.exit_code, 0) << one.out;
    ASSERT_EQ(routed.exit_code, 0) << routed.out;
    EXPECT_EQ(routed.out, one.out);
    const auto j = nlohmann::json::parse(routed.out);
    EXPECT_EQ(j["partial"], false);
    EXPECT_EQ(j["hits"].size(), 5u);
  }
}

TEST_F(RouterCluster, ListMergesPagesInIdOrderAndStatsSum) {
  int64_t total_one = 0, total_routed = 0;
  const std::vector<std::string> one = list_ids(single_.address, 1000, &total_one);
  for (int page_size : {7, 13, 100}) {
    const std::vector<std::string> routed = list_ids(router_.address, page_size, &total_routed);
    EXPECT_EQ(routed, one) << "page size " << page_size;
    EXPECT_EQ(total_routed, total_one);
  }
  EXPECT_EQ(total_one, kShapes);
  v1::ListRequest bad;
  bad.set_page_size(-1);
  v1::ListResponse ignored;
  EXPECT_EQ(test::stub_for(router_.address)->List(context().get(), bad, &ignored).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);

  v1::StatsResponse stats;
  ASSERT_TRUE(test::stub_for(router_.address)->Stats(context().get(), {}, &stats).ok());
  EXPECT_EQ(stats.stored_shapes(), kShapes);
  EXPECT_EQ(stats.ingest_workers(), 2 * kShards);
  std::map<std::string, int64_t> counts;
  for (const auto& m : stats.methods()) {
    int64_t in_buckets = 0;
    for (int64_t c : m.bucket_count()) in_buckets += c;
    EXPECT_EQ(in_buckets, m.count()) << m.method();
    counts[m.method()] = m.count();
  }
  EXPECT_EQ(counts["IngestStream"], 0);  // the router sends unary Ingests
  EXPECT_GE(counts["Ingest"], kShapes);
}

TEST_F(RouterCluster, GetAndDeleteGoToTheOwner) {
  auto router = test::stub_for(router_.address);
  v1::GetRequest get;
  get.set_id("torus-5");
  v1::GetResponse got;
  ASSERT_TRUE(router->Get(context().get(), get, &got).ok());
  EXPECT_EQ(got.record().summary().id(), "torus-5");
  get.set_id("no-such-shape");
  EXPECT_EQ(router->Get(context().get(), get, &got).error_code(), grpc::StatusCode::NOT_FOUND);

  v1::IngestRequest extra;
  extra.set_id("extra-sphere");
  *extra.mutable_mesh() = test::mesh_message(icosphere(2));
  v1::IngestResponse ingested;
  ASSERT_TRUE(router->Ingest(context().get(), extra, &ingested).ok());
  v1::GetResponse direct;
  get.set_id("extra-sphere");
  EXPECT_TRUE(test::stub_for(names_[owner("extra-sphere")])->Get(context().get(), get, &direct).ok());
  v1::DeleteRequest del;
  del.set_id("extra-sphere");
  v1::DeleteResponse deleted;
  ASSERT_TRUE(router->Delete(context().get(), del, &deleted).ok());
  EXPECT_TRUE(deleted.deleted());
  EXPECT_EQ(router->Get(context().get(), get, &got).error_code(), grpc::StatusCode::NOT_FOUND);
}

// A Match whose sides live on different shards runs on the source's owner with the target's
// features inline: the same answer as one server's. Dense across shards is refused by name.
TEST_F(RouterCluster, MatchAcrossShardsEqualsOneServer) {
  std::string source = "humanoid-1", target;
  for (const auto& s : shapes_)
    if (s.shape_class == "humanoid" && owner(s.id) != owner(source)) target = s.id;
  ASSERT_FALSE(target.empty());
  for (const v1::Chirality chirality : {v1::CHIRALITY_SAME, v1::CHIRALITY_ANY}) {
    v1::MatchRequest m;
    m.mutable_source()->set_id(source);
    m.mutable_target()->set_id(target);
    m.set_chirality(chirality);
    v1::MatchResponse one, routed;
    ASSERT_TRUE(test::stub_for(single_.address)->Match(context().get(), m, &one).ok());
    const grpc::Status s = test::stub_for(router_.address)->Match(context().get(), m, &routed);
    ASSERT_TRUE(s.ok()) << s.error_message();
    test::expect_same_extremes(one, routed);
    EXPECT_EQ(routed.cost(), one.cost());
    EXPECT_EQ(routed.distortion(), one.distortion());
    EXPECT_EQ(routed.mirrored(), one.mirrored());
    ASSERT_EQ(routed.sparse_size(), one.sparse_size());
    for (int i = 0; i < one.sparse_size(); ++i) EXPECT_EQ(routed.sparse(i).target(), one.sparse(i).target());
  }
  v1::MatchRequest dense;
  dense.mutable_source()->set_id(source);
  dense.mutable_target()->set_id(target);
  dense.set_dense(true);
  v1::MatchResponse ignored;
  const grpc::Status s = test::stub_for(router_.address)->Match(context().get(), dense, &ignored);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(s.error_message().find("one shard"), std::string::npos) << s.error_message();
  std::string same;  // a dense Match on one shard works through the router
  for (const auto& x : shapes_)
    if (x.id != source && x.shape_class == "humanoid" && owner(x.id) == owner(source)) same = x.id;
  if (!same.empty()) {
    dense.mutable_target()->set_id(same);
    v1::MatchResponse one, routed;
    ASSERT_TRUE(test::stub_for(single_.address)->Match(context().get(), dense, &one).ok());
    ASSERT_TRUE(test::stub_for(router_.address)->Match(context().get(), dense, &routed).ok());
    EXPECT_EQ(routed.dense_size(), one.dense_size());
    test::expect_same_extremes(one, routed);
  }
}

// A shard's features sent inline with other parameters are refused by the shard itself.
TEST_F(RouterCluster, ShardRefusesInlineFeaturesOfOtherParameters) {
  v1::GetRequest get;
  get.set_id("sphere-1");
  get.set_include_features(true);
  v1::GetResponse got;
  ASSERT_TRUE(test::stub_for(single_.address)->Get(context().get(), get, &got).ok());
  v1::RetrieveRequest request;
  *request.mutable_query()->mutable_features() = got.record().features();
  request.mutable_query()->mutable_features()->mutable_parameters()->set_bins(
      got.record().features().parameters().bins() + 1);
  request.set_k(3);
  grpc::Status s;
  retrieve(names_[0], request, &s);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(s.error_message().find("other feature parameters"), std::string::npos) << s.error_message();
}

// Whether process `pid` is stopped ('T' in /proc/PID/stat) within `seconds`.
bool await_stopped(pid_t pid, int seconds = 10) {
  for (int i = 0; i < seconds * 100; ++i) {
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    std::string line;
    std::getline(stat, line);
    const size_t paren = line.rfind(')');  // "PID (comm) STATE ...": comm may hold spaces
    if (paren != std::string::npos && paren + 2 < line.size() && line[paren + 2] == 'T') return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// The partial answer with shard `down` stopped is one server's over the live shards' shapes: with
// chirality ANY and the default fused score (the collection re-rank's distance), the live shapes
// other than `query` by core collection_reranked_distances over their retrieval distances in
// (distance, id) order (docs/design.md §6.10), computed here from every shape's stored features
// (read through the router while all shards are up). (Not the whole answer less the stopped
// shard's hits: a neighbour on the stopped shard changes the reciprocal sets.) At least 10 of them.
void RouterCluster::expected_partial_answer(const std::string& query, int down, Ranking* expected) {
  auto stub = test::stub_for(router_.address);
  std::vector<std::string> ids;
  for (const auto& s : shapes_) ids.push_back(s.id);
  const std::map<std::string, std::vector<float>> vectors = test::stored_vectors(*stub, ids);
  std::map<std::string, std::vector<float>> live;
  for (const auto& [id, v] : vectors)
    if (id != query && owner(id) != down) live[id] = v;
  ASSERT_GE(live.size(), 10u);
  *expected = test::reranked_distances(vectors.at(query), live);
}

// `r` (`how` the shard was down) is flagged partial, names shard `down` as the one missing,
// considered every live shape but the query, and its 10 hits are `expected`'s first 10.
void RouterCluster::check_partial(const v1::RetrieveResponse& r, const char* how, int down, const Ranking& expected) {
  int on_down = 0;
  for (const auto& s : shapes_) on_down += owner(s.id) == down;
  EXPECT_TRUE(r.partial()) << how;
  ASSERT_EQ(r.missing_shards_size(), 1) << how;
  EXPECT_EQ(r.missing_shards(0), names_[down]) << how;
  EXPECT_EQ(r.considered(), kShapes - 1 - on_down) << how;
  ASSERT_EQ(r.hits_size(), 10) << how;
  for (int i = 0; i < 10; ++i) {
    EXPECT_NE(owner(r.hits(i).id()), down) << how << ": " << r.hits(i).id();
    EXPECT_EQ(r.hits(i).id(), expected[i].second) << how << " rank " << i;
    EXPECT_NEAR(r.hits(i).prefilter_distance(), expected[i].first, 1e-12) << how << " rank " << i;
  }
}

// Last in the suite (it stops a shard and starts it again): a frozen shard (SIGSTOP) misses the
// router's per-shard deadline (3 s), a stopped one (SIGTERM) refuses connections; both give
// partial answers that name it, over the live shards only; writes to it are UNAVAILABLE; the
// router is NOT_SERVING until the shard is back, then answers whole again.
TEST_F(RouterCluster, ZStoppedShardGivesFlaggedPartialAnswers) {
  // A query owned by a live shard, and the shard to stop.
  const std::string query = "humanoid-4";
  const int down = (owner(query) + 1) % kShards;
  v1::RetrieveRequest request;
  request.mutable_query()->set_id(query);
  request.set_k(10);
  request.set_chirality(v1::CHIRALITY_ANY);
  Ranking expected;
  ASSERT_NO_FATAL_FAILURE(expected_partial_answer(query, down, &expected));

  ASSERT_EQ(kill(shards_[down].pid, SIGSTOP), 0);
  // kill() returns before every thread of the shard has stopped: once in a dozen runs under load
  // the shard still answered the first two phases (considered 39, its shapes among the query's
  // nearest) and only missed the rerank. The query goes once /proc says the process is stopped.
  ASSERT_TRUE(await_stopped(shards_[down].pid)) << "shard " << names_[down] << " did not stop";
  const auto start = std::chrono::steady_clock::now();
  check_partial(retrieve(router_.address, request), "frozen", down, expected);
  const double frozen_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("partial answer with a frozen shard in %.2f s (per-shard deadline %.0f s)\n", frozen_s,
              shard_deadline_ms() / 1000.0);
  EXPECT_LT(frozen_s, shard_deadline_ms() / 1000.0 + 7.0);
  kill(shards_[down].pid, SIGCONT);

  EXPECT_EQ(stop(shards_[down]), 0);
  check_partial(retrieve(router_.address, request), "stopped", down, expected);
  EXPECT_TRUE(await_serving(router_.address, false)) << "the router follows its shards' health";

  // The CLI prints the flag and the missing shard.
  const test::CliRun cli = test::srd_cli("retrieve " + query + " -k 10 --chirality any --json --server " + router_.address);
  ASSERT_EQ(cli.exit_code, 0) << cli.out;
  const auto j = nlohmann::json::parse(cli.out);
  EXPECT_EQ(j["partial"], true);
  EXPECT_EQ(j["missing_shards"], nlohmann::json::array({names_[down]}));

  // A write to the stopped shard is UNAVAILABLE; one to a live shard is stored.
  std::string to_down, to_live;
  for (int i = 0; to_down.empty() || to_live.empty(); ++i) {
    const std::string id = "late-" + std::to_string(i);
    (owner(id) == down ? to_down : to_live) = id;
  }
  auto router = test::stub_for(router_.address);
  v1::IngestRequest ingest;
  *ingest.mutable_mesh() = test::mesh_message(icosphere(2));
  v1::IngestResponse ignored;
  ingest.set_id(to_down);
  EXPECT_EQ(router->Ingest(context().get(), ingest, &ignored).error_code(), grpc::StatusCode::UNAVAILABLE);
  ingest.set_id(to_live);
  EXPECT_TRUE(router->Ingest(context().get(), ingest, &ignored).ok());
  v1::DeleteRequest del;
  del.set_id(to_live);
  v1::DeleteResponse deleted;
  EXPECT_TRUE(router->Delete(context().get(), del, &deleted).ok());

  // A stored query on the stopped shard cannot be answered (its features live there).
  for (const auto& s : shapes_)
    if (owner(s.id) == down) {
      v1::RetrieveRequest on_missing = request;
      on_missing.mutable_query()->set_id(s.id);
      grpc::Status status;
      retrieve(router_.address, on_missing, &status);
      EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
      break;
    }

  // Back on the same address with the same store: whole answers again.
  shards_[down] = test::start_server(dir_->sub("shard" + std::to_string(down)), names_[down]);
  EXPECT_TRUE(await_serving(router_.address, true));
  expect_same_answer(retrieve(single_.address, request), retrieve(router_.address, request), "after the restart");
}

// kill -9 of a shard in the middle of an ingest through the router: its items fail UNAVAILABLE
// while it is down, the others are stored; restarted on its address, every acknowledged shape
// is there, and a second pass (skip_existing) stores the rest. SIGTERM drains the router (exit 0).
TEST(RouterFaults, KillNineOfAShardMidIngestLosesNoAcknowledgedShape) {
  test::TempDir dir;
  std::vector<ServerProcess> shards;
  std::vector<std::string> names;
  for (int i = 0; i < kShards; ++i) {
    shards.push_back(test::start_server(dir.sub("shard" + std::to_string(i))));
    names.push_back(shards.back().address);
  }
  ServerProcess router = start_router(names);
  const Reaper reaper{{&router, &shards[0], &shards[1], &shards[2]}};
  const int victim = 1;
  auto shape = [](int i) {
    return i % 3 == 0 ? humanoid({.subdivisions = 1, .pose = {}}).mesh
           : i % 3 == 1 ? icosphere(3, 1.0 + 0.01 * i) : torus(40, 14, 1.0, 0.3 + 0.005 * i);
  };
  std::set<std::string> acknowledged, failed;
  int victim_acknowledged = 0;
  {
    auto stub = test::stub_for(router.address);
    auto ctx = context(300);
    auto stream = stub->IngestStream(ctx.get());
    std::thread writer([&] {
      for (int i = 0; i < kShapes; ++i) {
        v1::IngestRequest r;
        r.set_id("shape-" + std::to_string(100 + i));
        *r.mutable_mesh() = test::mesh_message(shape(i));
        if (!stream->Write(r)) break;
      }
      stream->WritesDone();
    });
    v1::IngestStreamResponse a;
    bool killed = false;
    while (stream->Read(&a)) {
      if (a.code() == 0) {
        acknowledged.insert(a.id());
        if (server::owner_of(names, a.id()) == victim) ++victim_acknowledged;
      } else {
        EXPECT_EQ(a.code(), grpc::StatusCode::UNAVAILABLE) << a.id() << ": " << a.message();
        EXPECT_EQ(server::owner_of(names, a.id()), victim) << a.id();
        failed.insert(a.id());
      }
      if (!killed && victim_acknowledged == 2) {  // the victim has stored two shapes: kill it
        ASSERT_EQ(kill(shards[victim].pid, SIGKILL), 0);
        killed = true;
      }
    }
    writer.join();
    EXPECT_TRUE(stream->Finish().ok());
    EXPECT_TRUE(killed);
  }
  EXPECT_EQ(test::wait_exit(shards[victim].pid, 30), 128 + SIGKILL);
  shards[victim].pid = -1;
  std::printf("acknowledged %zu (the victim %d), failed %zu of %d\n", acknowledged.size(), victim_acknowledged,
              failed.size(), kShapes);
  EXPECT_EQ(acknowledged.size() + failed.size(), static_cast<size_t>(kShapes));
  EXPECT_GT(failed.size(), 0u) << "the kill came mid-ingest";
  EXPECT_TRUE(await_serving(router.address, false)) << "the router follows its shards' health";

  // Restarted on its address: once the router says SERVING it has reached the shard again (its
  // health check waits for the reconnect), and the very first forwarded calls succeed; before,
  // they could fail UNAVAILABLE for up to a second while the channel's reconnect backoff ran.
  shards[victim] = test::start_server(dir.sub("shard" + std::to_string(victim)), names[victim]);
  ASSERT_TRUE(await_serving(router.address, true));
  auto stub = test::stub_for(router.address);
  for (const auto& id : acknowledged) {
    v1::GetRequest get;
    get.set_id(id);
    v1::GetResponse got;
    const grpc::Status s = stub->Get(context().get(), get, &got);
    EXPECT_TRUE(s.ok()) << id << ": " << s.error_message();
  }
  // The failed ones again (one may have been stored before its answer was lost: skipped then).
  for (int i = 0; i < kShapes; ++i) {
    v1::IngestRequest r;
    r.set_id("shape-" + std::to_string(100 + i));
    if (!failed.count(r.id())) continue;
    *r.mutable_mesh() = test::mesh_message(shape(i));
    r.set_skip_existing(true);
    v1::IngestResponse answer;
    const grpc::Status s = stub->Ingest(context().get(), r, &answer);
    EXPECT_TRUE(s.ok()) << r.id() << ": " << s.error_message();
  }
  int64_t total = 0;
  list_ids(router.address, 100, &total);
  EXPECT_EQ(total, kShapes);
  EXPECT_EQ(stop(router), 0);  // SIGTERM drains and exits cleanly
  for (auto& s : shards) EXPECT_EQ(stop(s), 0);
}

// The check: `srd ingest` of SHREC'07 meshes 1-24 into one server and through the
// router over three shards, then `srd retrieve --json` prints the same text for every query
// tried (skipped without the data).
TEST(RouterShrec, CliRetrieveOver24MeshesEqualsOneServer) {
  const std::string meshes = std::string(SRD_DATA_DIR) + "/shrec07/meshes";
  if (!std::filesystem::exists(meshes + "/1.off")) GTEST_SKIP() << "no SHREC'07 data at " << meshes;
  test::TempDir dir;
  const std::vector<std::string> max_k = {"--max-k", "256"};
  ServerProcess single = test::start_server(dir.sub("single"), "127.0.0.1:0", max_k);
  std::vector<ServerProcess> shards;
  std::vector<std::string> names;
  for (int i = 0; i < kShards; ++i) {
    shards.push_back(test::start_server(dir.sub("shard" + std::to_string(i)), "127.0.0.1:0", max_k));
    names.push_back(shards.back().address);
  }
  ServerProcess router = start_router(names);
  const Reaper reaper{{&single, &router, &shards[0], &shards[1], &shards[2]}};
  std::string files;  // the first 24 models present (the data's numbering has gaps)
  std::vector<std::string> ids;
  for (int i = 1; i <= 400 && ids.size() < 24; ++i)
    if (std::filesystem::exists(meshes + "/" + std::to_string(i) + ".off")) {
      ids.push_back(std::to_string(i));
      files += " " + meshes + "/" + ids.back() + ".off";
    }
  ASSERT_EQ(test::srd_cli("ingest" + files + " --json --server " + single.address).exit_code, 0);
  ASSERT_EQ(test::srd_cli("ingest" + files + " --json --server " + router.address).exit_code, 0);
  int compared = 0;
  for (size_t q = 0; q < ids.size(); q += 4)
    for (const char* chirality : {"same", "mirror", "any"}) {
      const std::string& query = ids[q];
      const std::string args = "retrieve " + query + " -k 5 --json --chirality " + chirality + " --server ";
      const test::CliRun one = test::srd_cli(args + single.address);
      const test::CliRun routed = test::srd_cli(args + router.address);
      ASSERT_EQ(one.exit_code, 0) << one.out;
      ASSERT_EQ(routed.exit_code, 0) << routed.out;
      EXPECT_EQ(routed.out, one.out) << query << " " << chirality;
      ++compared;
    }
  EXPECT_EQ(compared, 18);
}

// TLS and tokens on both sides of the router (issue 19), certificates made at run time: a shard
// that serves TLS, requires a client certificate and a token; a router that serves TLS with its
// own token file and reaches the shard with --shard-tls-ca, its client certificate and
// --shard-token-file. Through the router: health is open, List needs the router's token, an
// ingest and a Retrieve go through; a router with the wrong shard token answers the shard's
// UNAUTHENTICATED; the router refuses the same configurations srd-server refuses.
class RouterTls : public testing::Test {
 protected:
  static constexpr const char* kClientToken = "router-client-token-0123456789";
  static constexpr const char* kShardToken = "router-to-shard-token-abcdef0123";

  void SetUp() override {
    certs_ = test::make_certificates(dir_.path());
    client_tokens_ = test::write_file(dir_.sub("client-tokens"), std::string(kClientToken) + "\n");
    client_token_ = client_tokens_;
    shard_tokens_ = test::write_file(dir_.sub("shard-tokens"), std::string("# the router's\n") + kShardToken + "\n");
    wrong_shard_token_ = test::write_file(dir_.sub("wrong"), "router-to-shard-token-abcdef012X\n");
    shard_ = test::start_server(dir_.sub("shard"), "127.0.0.1:0",
                                {"--tls-cert", certs_.server_cert, "--tls-key", certs_.server_key, "--tls-client-ca",
                                 certs_.client_cert, "--auth-token-file", shard_tokens_});
  }
  void TearDown() override {
    for (ServerProcess* p : {&router_, &shard_}) {
      if (p->pid > 0) {
        EXPECT_EQ(stop(*p), 0);
      }
    }
  }

  // The router over the one shard, with the listening side's TLS and token file, and `shard_token`.
  ServerProcess start_secure_router(const std::string& shard_token) {
    return start_router({shard_.address},
                        {"--tls-cert", certs_.server_cert, "--tls-key", certs_.server_key, "--auth-token-file",
                         client_tokens_, "--shard-tls-ca", certs_.server_cert, "--shard-tls-cert", certs_.client_cert,
                         "--shard-tls-key", certs_.client_key, "--shard-token-file", shard_token});
  }

  test::CliRun cli(const std::string& command, bool with_token = true) const {
    return test::srd_cli(command + " --server " + router_.address + " --timeout 60 --tls-ca " + certs_.server_cert +
                         (with_token ? " --token-file " + client_token_ : ""));
  }

  // Polls `srd health` through TLS until the router answers SERVING (30 s at most).
  bool await_router_serving() const {
    for (int i = 0; i < 60; ++i) {
      if (cli("health", false).exit_code == 0) return true;  // srd health exits 0 only when SERVING
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    return false;
  }

  test::TempDir dir_;
  test::TestCertificates certs_;
  std::string client_tokens_, client_token_, shard_tokens_, wrong_shard_token_;
  ServerProcess shard_, router_;
};

TEST_F(RouterTls, TlsAndTokensOnBothSides) {
  router_ = start_secure_router(shard_tokens_);
  ASSERT_TRUE(await_router_serving()) << "the router reaches its TLS shard";

  const test::CliRun no_token = cli("list", false);
  EXPECT_EQ(no_token.exit_code, 3);
  EXPECT_NE(no_token.err.find("UNAUTHENTICATED: no token"), std::string::npos) << no_token.err;
  const test::CliRun plaintext = test::srd_cli("health --timeout 20 --server " + router_.address);
  EXPECT_EQ(plaintext.exit_code, 1);  // the router serves TLS only
  EXPECT_NE(plaintext.err.find("UNAVAILABLE"), std::string::npos) << plaintext.err;

  const std::string body = dir_.sub("body.ply"), mirror = dir_.sub("mirror.ply");
  ASSERT_EQ(test::srd_cli("generate humanoid --subdivisions 1 --out " + body).exit_code, 0);
  ASSERT_EQ(test::srd_cli("generate humanoid --subdivisions 1 --mirror --out " + mirror).exit_code, 0);
  const test::CliRun ingested = cli("ingest " + body + " " + mirror + " --json");
  ASSERT_EQ(ingested.exit_code, 0) << ingested.err;
  const test::CliRun listed = cli("list --json");
  ASSERT_EQ(listed.exit_code, 0) << listed.err;
  const auto shapes = nlohmann::json::parse(listed.out);
  ASSERT_EQ(shapes.size(), 2u) << listed.out;
  const test::CliRun retrieved = cli("retrieve " + shapes[0]["id"].get<std::string>() + " -k 1 --chirality any --json");
  ASSERT_EQ(retrieved.exit_code, 0) << retrieved.err;
  EXPECT_EQ(nlohmann::json::parse(retrieved.out)["hits"][0]["id"], shapes[1]["id"]) << retrieved.out;
}

TEST_F(RouterTls, WrongShardTokenIsTheShardsUnauthenticated) {
  router_ = start_secure_router(wrong_shard_token_);
  ASSERT_TRUE(await_router_serving()) << "health is open on the shard, so the router sees it SERVING";
  const test::CliRun listed = cli("list");
  EXPECT_EQ(listed.exit_code, 3);
  EXPECT_NE(listed.err.find("UNAUTHENTICATED"), std::string::npos) << listed.err;
  EXPECT_NE(listed.err.find("shard " + shard_.address + ": invalid token"), std::string::npos) << listed.err;
}

TEST_F(RouterTls, RefusesWhatSrdServerRefuses) {
  // (timeout: a router that wrongly starts is stopped after 30 s and the test fails)
  const std::string router = "timeout 30 " + std::string(SRD_BINARY_DIR) + "/server/srd-router --shards " + shard_.address;
  const test::CliRun open = test::run_command(router + " --listen 0.0.0.0:0");
  EXPECT_EQ(open.exit_code, 1);
  EXPECT_EQ(open.err,
            "srd-router: refusing to listen on 0.0.0.0:0 without TLS: give --tls-cert and --tls-key, or --insecure to "
            "serve plaintext beyond this machine\n");
  const std::string loopback = router + " --listen 127.0.0.1:0";
  const test::CliRun tokens = test::run_command(loopback + " --auth-token-file " + client_tokens_);
  EXPECT_EQ(tokens.exit_code, 1);
  EXPECT_NE(tokens.err.find("token authentication needs TLS"), std::string::npos) << tokens.err;
  const test::CliRun shard_token_plain = test::run_command(loopback + " --shard-token-file " + shard_tokens_);
  EXPECT_EQ(shard_token_plain.exit_code, 1);
  EXPECT_NE(shard_token_plain.err.find("a token is sent to the shards only over TLS"), std::string::npos) << shard_token_plain.err;
  const test::CliRun cert_without_key =
      test::run_command(loopback + " --shard-tls-ca " + certs_.server_cert + " --shard-tls-cert " + certs_.client_cert);
  EXPECT_EQ(cert_without_key.exit_code, 1);
  EXPECT_NE(cert_without_key.err.find("mutual TLS to the shards needs both --shard-tls-cert and --shard-tls-key"), std::string::npos) << cert_without_key.err;
}

}  // namespace
}  // namespace srd
