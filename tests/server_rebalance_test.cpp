// Rebalance on real processes on 127.0.0.1 (docs/deploy.md "Rebalance"): 3 shards and srd-router,
// 40 shapes ingested, a 4th shard added and `srd rebalance` run — first stopped early
// (--max-moves) with a move interrupted between its Import and its Delete, reads through a router
// started with --previous-shards answered meanwhile, then run again to the end. Afterwards every
// shape is on its owner under the 4 shards, its records byte-equal to before, and Retrieve
// through a router over the 4 shards gives the 3-shard cluster's answers (ids, order, scores).
// Export and Import refuse malformed records, other feature parameters and a different record
// under a stored id. Every call has a deadline, every child is reaped.

#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <fstream>
#include <sstream>
#include <map>
#include <set>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/convert.hpp"
#include "server/placement.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"
#include "tests/test_certificates.hpp"

namespace srd {
namespace {

using test::context;
using test::ingest_all;
using test::ServerProcess;

constexpr int kShapes = 40;

std::string joined(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& s : names) out += (out.empty() ? "" : ",") + s;
  return out;
}

ServerProcess start_router(const std::vector<std::string>& shards, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"--shards", joined(shards), "--listen", "127.0.0.1:0", "--quiet"};
  args.insert(args.end(), extra.begin(), extra.end());
  return test::start_process("srd-router", args);
}

std::vector<std::string> list_ids(const std::string& address) {
  auto stub = test::stub_for(address);
  std::vector<std::string> ids;
  v1::ListRequest request;
  request.set_page_size(7);  // several pages
  for (int pages = 0; pages < 100; ++pages) {
    v1::ListResponse page;
    const grpc::Status s = stub->List(context().get(), request, &page);
    EXPECT_TRUE(s.ok()) << s.error_message();
    if (!s.ok()) break;
    for (const auto& shape : page.shapes()) ids.push_back(shape.id());
    if (page.next_page_token().empty()) break;
    request.set_page_token(page.next_page_token());
  }
  return ids;
}

grpc::Status export_shape(const std::string& address, const std::string& id, v1::ExportResponse& out) {
  v1::ExportRequest request;
  request.set_id(id);
  return test::stub_for(address)->Export(context().get(), request, &out);
}

grpc::Status import_shape(const std::string& address, const v1::ExportResponse& shape, bool replace,
                          v1::ImportResponse* out = nullptr) {
  v1::ImportRequest request;
  *request.mutable_record() = shape.record();
  *request.mutable_dense() = shape.dense();
  request.set_replace(replace);
  v1::ImportResponse response;
  return test::stub_for(address)->Import(context().get(), request, out ? out : &response);
}

// Get with features, as canonical bytes ("" when it failed).
std::string get_bytes(const std::string& address, const std::string& id) {
  v1::GetRequest request;
  request.set_id(id);
  request.set_include_features(true);
  v1::GetResponse response;
  const grpc::Status s = test::stub_for(address)->Get(context().get(), request, &response);
  EXPECT_TRUE(s.ok()) << id << ": " << s.error_message();
  return s.ok() ? server::canonical_bytes(response) : "";
}

v1::RetrieveResponse retrieve(const std::string& address, const std::string& id, v1::Chirality chirality) {
  v1::RetrieveRequest request;
  request.mutable_query()->set_id(id);
  request.set_k(5);
  request.set_chirality(chirality);
  v1::RetrieveResponse response;
  const grpc::Status s = test::stub_for(address)->Retrieve(context().get(), request, &response);
  EXPECT_TRUE(s.ok()) << id << ": " << s.error_message();
  return response;
}

void expect_same_hits(const v1::RetrieveResponse& want, const v1::RetrieveResponse& got, const std::string& what) {
  EXPECT_FALSE(got.partial()) << what;
  ASSERT_EQ(got.hits_size(), want.hits_size()) << what;
  for (int i = 0; i < want.hits_size(); ++i) {
    EXPECT_EQ(got.hits(i).id(), want.hits(i).id()) << what << " rank " << i;
    EXPECT_EQ(got.hits(i).score(), want.hits(i).score()) << what << " rank " << i;  // the same pair, the same bits
    EXPECT_EQ(got.hits(i).prefilter_distance(), want.hits(i).prefilter_distance()) << what << " rank " << i;
  }
}

// Kills and reaps the test's processes at its end, also when an assertion returns early: those
// declared before it (`processes`) and those it owns (`keep`; a deque, so the references handed
// out stay valid). A process started after the Reaper must be kept by it: a pointer to a later
// local would be read after that local's end (ASan: stack-use-after-scope).
struct Reaper {
  explicit Reaper(std::vector<ServerProcess*> before) : processes(std::move(before)) {}
  std::vector<ServerProcess*> processes;
  std::deque<ServerProcess> owned;
  ServerProcess& keep(ServerProcess p) { return owned.emplace_back(std::move(p)); }
  ~Reaper() {
    for (ServerProcess* p : processes) test::reap(*p);
    for (ServerProcess& p : owned) test::reap(p);
  }
};

// Three shards (--max-k 256: the router asks each for its R best) and a router; the 40 shapes
// ingested through it.
class Rebalance : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    for (int i = 0; i < 3; ++i) {
      shards_.push_back(test::start_server(dir_->sub("shard" + std::to_string(i)), "127.0.0.1:0", {"--max-k", "256"}));
      names_.push_back(shards_.back().address);
    }
    router_ = start_router(names_);
    shapes_ = test::mixed_set(kShapes);
    const auto start = std::chrono::steady_clock::now();
    ingest_all(router_.address, shapes_);
    std::printf("ingested %d shapes through the router in %.1f s\n", kShapes,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  static void TearDownTestSuite() {
    test::reap(router_);
    for (auto& s : shards_) test::reap(s);
    shards_.clear();
    names_.clear();
    delete dir_;
  }

  // The state TEST_F(Rebalance, AddingAShardMovesAQuarterAndLosesNothing) carries from stage to stage.
  struct ShardMove {
    std::vector<std::string> queries = {"humanoid-2", "mirror-5", "sphere-3", "torus-7"};
    std::map<std::string, std::string> got_before, exported_before;  // every shape's Get (with features), Export
    std::map<std::string, v1::RetrieveResponse> answers_before, answers_during;
    std::string fourth;                // the new shard's address
    std::vector<std::string> to;       // the 4 shards
    std::vector<std::string> moving;   // the ids whose owner under the 4 shards is the new one
    int first_moves = 0;               // the first run's --max-moves
    std::set<std::string> moved;       // moved by the runs so far
    std::string doubled, unmoved;      // a move cut between its Import and its Delete; an id not moved yet
    std::vector<std::string> during_queries;
    v1::MatchRequest match;            // an unmoved source (on its old shard only), a moved target
    v1::MatchResponse match_during;
    std::string command() const { return "rebalance --from " + joined(names_) + " --to " + joined(to) + " --json"; }
  };

  // Before: every shape's Get and Export, and a few Retrieve answers.
  static void record_before(ShardMove& m) {
    for (const auto& s : shapes_) {
      m.got_before[s.id] = get_bytes(router_.address, s.id);
      v1::ExportResponse e;
      ASSERT_TRUE(export_shape(router_.address, s.id, e).ok()) << s.id;
      m.exported_before[s.id] = server::canonical_bytes(e);
    }
    for (const auto& q : m.queries) m.answers_before[q] = retrieve(router_.address, q, v1::CHIRALITY_SAME);
  }

  // The ids the 4th shard takes: rendezvous hashing moves ids to the new shard only.
  static void plan_moves(ShardMove& m) {
    m.to = names_;
    m.to.push_back(m.fourth);
    for (const auto& s : shapes_) {
      const int owner = server::owner_of(m.to, s.id);
      if (owner != server::owner_of(names_, s.id)) {
        EXPECT_EQ(owner, 3) << s.id << ": rendezvous hashing moves ids to the new shard only";
        m.moving.push_back(s.id);
      }
    }
    std::printf("%zu of %d ids move to the 4th shard\n", m.moving.size(), kShapes);
    // 10 expected (a quarter); the ports, and so the ids moving, change from run to run (8 to 15 in
    // eight runs). The first run below moves up to 3 and leaves two (one doubled, one
    // unmoved): 3 or more needed, fewer happens about once in a thousand runs.
    ASSERT_GE(m.moving.size(), 3u);
    ASSERT_LE(m.moving.size(), 25u);
    m.first_moves = std::min<int>(3, static_cast<int>(m.moving.size()) - 2);
  }

  // First run: stopped after first_moves (a killed rebalance leaves the same state); then a move
  // cut after its Import, before its Delete: that shape is on both shards.
  static void first_run_and_cut(ShardMove& m) {
    test::CliRun run = test::srd_cli(m.command() + " --max-moves " + std::to_string(m.first_moves));
    ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
    const nlohmann::json j = nlohmann::json::parse(run.out);
    EXPECT_EQ(j["moved"], m.first_moves);
    EXPECT_EQ(j["failed"], 0);
    EXPECT_EQ(j["complete"], false);
    for (const auto& move : j["moves"]) {
      EXPECT_EQ(move["to"], m.fourth);
      m.moved.insert(move["id"].get<std::string>());
    }
    for (const auto& id : m.moving)
      if (!m.moved.count(id)) {
        m.doubled = id;
        break;
      }
    ASSERT_FALSE(m.doubled.empty());
    v1::ExportResponse e;
    ASSERT_TRUE(export_shape(names_[server::owner_of(names_, m.doubled)], m.doubled, e).ok());
    ASSERT_TRUE(import_shape(m.fourth, e, false).ok());
  }

  // Meanwhile, through the router with --previous-shards (`during`): every Get answered and
  // byte-equal (moved, doubled or still on its old shard), the listing has every id once, Retrieve
  // has no hit twice and ranks as before, a Match across a moved and an unmoved id works.
  static void check_during(ShardMove& m, const std::string& during) {
    for (const auto& s : shapes_) EXPECT_EQ(get_bytes(during, s.id), m.got_before[s.id]) << s.id;
    std::vector<std::string> listed = list_ids(during);
    EXPECT_EQ(listed.size(), static_cast<size_t>(kShapes));
    EXPECT_EQ(std::set<std::string>(listed.begin(), listed.end()).size(), static_cast<size_t>(kShapes));
    for (const auto& id : m.moving)
      if (!m.moved.count(id) && id != m.doubled) m.unmoved = id;
    ASSERT_FALSE(m.unmoved.empty());
    // (compared below with a router over the 4 shards once every shape is in place)
    m.during_queries = {m.unmoved, m.doubled, *m.moved.begin(), m.queries[0]};
    for (const std::string& q : m.during_queries) {
      m.answers_during[q] = retrieve(during, q, v1::CHIRALITY_SAME);
      std::set<std::string> ids;
      for (const auto& h : m.answers_during[q].hits()) {
        EXPECT_TRUE(ids.insert(h.id()).second) << q << ": " << h.id() << " answered twice";
        EXPECT_NE(h.id(), q);
      }
    }
    const std::string& q0 = m.queries[0];
    expect_same_hits(m.answers_before[q0], m.answers_during[q0], "during the move, query " + q0);
    m.match.mutable_source()->set_id(m.unmoved);
    m.match.mutable_target()->set_id(*m.moved.begin());
    const grpc::Status a = test::stub_for(during)->Match(context().get(), m.match, &m.match_during);
    ASSERT_TRUE(a.ok()) << a.error_message();
  }

  // Second run: to the end (the doubled shape's Import is the same records again: OK); a third
  // run finds nothing left to move.
  static void run_to_the_end(ShardMove& m) {
    test::CliRun run = test::srd_cli(m.command());
    ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
    nlohmann::json j = nlohmann::json::parse(run.out);
    EXPECT_EQ(j["failed"], 0);
    EXPECT_EQ(j["complete"], true);
    EXPECT_EQ(j["moved"].get<int>() + m.first_moves, static_cast<int>(m.moving.size()));
    // Kept: the shapes in place, the first run's moves, and the doubled shape's copy on the 4th (its
    // copy on the old shard is the one moved: imported again as the same records, then deleted).
    EXPECT_EQ(j["kept"].get<int>(), kShapes - j["moved"].get<int>() + 1);
    for (const auto& move : j["moves"]) m.moved.insert(move["id"].get<std::string>());
    EXPECT_EQ(m.moved, std::set<std::string>(m.moving.begin(), m.moving.end()));
    std::printf("moved %zu of %d shapes (%d in the first run, %d in the second)\n", m.moved.size(), kShapes,
                m.first_moves, j["moved"].get<int>());
    run = test::srd_cli(m.command());
    ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
    j = nlohmann::json::parse(run.out);
    EXPECT_EQ(j["moved"], 0);
    EXPECT_EQ(j["kept"], kShapes);
  }

  // After: each shard holds exactly its ids under the 4 shards; a router over the 4 (no previous
  // set, `after`) reads every shape byte-equal to before and retrieves as the 3-shard cluster did.
  static void check_after(const ShardMove& m, const std::string& after) {
    int total = 0;
    for (int i = 0; i < 4; ++i)
      for (const auto& id : list_ids(m.to[i])) {
        EXPECT_EQ(server::owner_of(m.to, id), i) << id << " on shard " << i;
        ++total;
      }
    EXPECT_EQ(total, kShapes);
    for (const auto& s : shapes_) {
      EXPECT_EQ(get_bytes(after, s.id), m.got_before.at(s.id)) << s.id;
      v1::ExportResponse e;
      ASSERT_TRUE(export_shape(after, s.id, e).ok()) << s.id;
      EXPECT_EQ(server::canonical_bytes(e), m.exported_before.at(s.id)) << s.id;
    }
    for (const auto& q : m.queries) {
      const v1::RetrieveResponse now = retrieve(after, q, v1::CHIRALITY_SAME);
      expect_same_hits(m.answers_before.at(q), now, "after the move, query " + q);
      EXPECT_EQ(now.considered(), m.answers_before.at(q).considered()) << q;
    }
    for (const auto& q : m.during_queries)
      expect_same_hits(retrieve(after, q, v1::CHIRALITY_SAME), m.answers_during.at(q), "during the move, query " + q);
    v1::MatchResponse match_after;
    const grpc::Status b = test::stub_for(after)->Match(context().get(), m.match, &match_after);
    ASSERT_TRUE(b.ok()) << b.error_message();
    test::expect_same_extremes(match_after, m.match_during);
    EXPECT_EQ(m.match_during.cost(), match_after.cost());
    EXPECT_EQ(m.match_during.distortion(), match_after.distortion());
  }

  static inline test::TempDir* dir_ = nullptr;
  static inline ServerProcess router_;
  static inline std::vector<ServerProcess> shards_;
  static inline std::vector<std::string> names_;
  static inline std::vector<test::NamedMesh> shapes_;
};

// Export gives the records as stored; Import refuses a malformed record (INVALID_ARGUMENT),
// other feature parameters (FAILED_PRECONDITION) and a different record under a stored id
// (ALREADY_EXISTS, unless replace); the same record again is OK and changes nothing. Servers
// of its own (ctest runs each test in its own process: no 40-shape set-up for this one).
TEST(RebalanceRecords, ExportAndImportCheckWhatTheyStore) {
  test::TempDir dir;
  ServerProcess source = test::start_server(dir.sub("source"));
  ServerProcess spare = test::start_server(dir.sub("spare"));
  ServerProcess other = test::start_server(dir.sub("other"), "127.0.0.1:0", {"--sparse-points", "40"});
  Reaper reaper{{&source, &spare, &other}};
  const std::vector<test::NamedMesh> one = test::mixed_set(1);
  const std::string id = one[0].id;  // a humanoid, with dense data
  ingest_all(source.address, one);
  ServerProcess& router = reaper.keep(start_router({source.address}));
  v1::ExportResponse shape;
  ASSERT_TRUE(export_shape(router.address, id, shape).ok());  // through the router: from the owner
  v1::ExportResponse direct;
  ASSERT_TRUE(export_shape(source.address, id, direct).ok());
  EXPECT_EQ(server::canonical_bytes(shape), server::canonical_bytes(direct));
  EXPECT_EQ(shape.record().summary().id(), id);
  EXPECT_GT(shape.dense().rows(), 0);  // dense data, its distances recomputed from the mesh (schema 4)
  EXPECT_EQ(shape.dense().mesh().vertices_size(), 3 * shape.dense().rows());
  v1::ExportResponse missing;
  EXPECT_EQ(export_shape(spare.address, id, missing).error_code(), grpc::StatusCode::NOT_FOUND);

  v1::ImportResponse imported;
  ASSERT_TRUE(import_shape(spare.address, shape, false, &imported).ok());
  EXPECT_TRUE(imported.stored());
  EXPECT_TRUE(imported.summary().parameters_match());
  v1::ExportResponse back;
  ASSERT_TRUE(export_shape(spare.address, id, back).ok());
  EXPECT_EQ(server::canonical_bytes(back), server::canonical_bytes(shape));  // stored exactly as exported
  ASSERT_TRUE(import_shape(spare.address, shape, false, &imported).ok());  // again: idempotent
  EXPECT_FALSE(imported.stored());

  v1::ExportResponse changed = shape;
  changed.mutable_record()->mutable_summary()->set_source_name("elsewhere.off");
  grpc::Status s = import_shape(spare.address, changed, false);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::ALREADY_EXISTS) << s.error_message();
  ASSERT_TRUE(import_shape(spare.address, changed, true, &imported).ok());
  EXPECT_TRUE(imported.stored());

  v1::ExportResponse bad = shape;  // a summary that does not describe its features
  bad.mutable_record()->mutable_summary()->set_id("bad-1");
  bad.mutable_record()->mutable_summary()->set_num_sparse(shape.record().summary().num_sparse() + 1);
  s = import_shape(spare.address, bad, false);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_NE(s.error_message().find("summary does not describe"), std::string::npos) << s.error_message();
  bad = shape;  // features whose sizes disagree
  bad.mutable_record()->mutable_summary()->set_id("bad-2");
  // The distances are stored as their strict upper triangle in floats (store schema 5,
  // docs/design.md §6.12): one value short.
  v1::ShapeFeatures* bad_features = bad.mutable_record()->mutable_features();
  ASSERT_GT(bad_features->sparse_distances_upper_float_size(), 0);
  bad_features->mutable_sparse_distances_upper_float()->RemoveLast();
  s = import_shape(spare.address, bad, false);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  bad = shape;  // dense data of another size
  bad.mutable_record()->mutable_summary()->set_id("bad-3");
  bad.mutable_dense()->set_rows(shape.dense().rows() - 1);
  s = import_shape(spare.address, bad, false);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  bad = shape;  // dense data without its distances (schema 4) nor the mesh to recompute them from
  bad.mutable_record()->mutable_summary()->set_id("bad-4");
  bad.mutable_dense()->clear_mesh();
  s = import_shape(spare.address, bad, false);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_NE(s.error_message().find("nor its mesh"), std::string::npos) << s.error_message();
  bad = shape;  // no id
  bad.mutable_record()->mutable_summary()->clear_id();
  EXPECT_EQ(import_shape(spare.address, bad, false).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(list_ids(spare.address), std::vector<std::string>{id});  // nothing else was stored

  s = import_shape(other.address, shape, false);  // a server of other feature parameters
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << s.error_message();
  EXPECT_NE(s.error_message().find("other feature parameters"), std::string::npos) << s.error_message();
}

// A 4th shard and `srd rebalance`: stopped after 3 moves, one more move cut between its Import
// and its Delete, reads answered through --previous-shards meanwhile, then run again to the end.
TEST_F(Rebalance, AddingAShardMovesAQuarterAndLosesNothing) {
  ShardMove m;
  ASSERT_NO_FATAL_FAILURE(record_before(m));
  ServerProcess fourth = test::start_server(dir_->sub("shard3"), "127.0.0.1:0", {"--max-k", "256"});
  Reaper reaper{{&fourth}};
  m.fourth = fourth.address;
  ASSERT_NO_FATAL_FAILURE(plan_moves(m));
  ServerProcess& during = reaper.keep(start_router(m.to, {"--previous-shards", joined(names_)}));
  ASSERT_NO_FATAL_FAILURE(first_run_and_cut(m));
  ASSERT_NO_FATAL_FAILURE(check_during(m, during.address));
  {  // Without --previous-shards, a shape not moved yet is not found through the new placement.
    ServerProcess& plain = reaper.keep(start_router(m.to));
    v1::GetRequest get;
    get.set_id(m.unmoved);
    v1::GetResponse r;
    EXPECT_EQ(test::stub_for(plain.address)->Get(context().get(), get, &r).error_code(), grpc::StatusCode::NOT_FOUND);
    test::reap(plain);
  }
  ASSERT_NO_FATAL_FAILURE(run_to_the_end(m));
  ASSERT_NO_FATAL_FAILURE(check_after(m, reaper.keep(start_router(m.to)).address));
  // And one more after the shard is removed again (--to a subset): everything back on 3 shards.
  const test::CliRun run = test::srd_cli("rebalance --from " + joined(m.to) + " --to " + joined(names_) + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  const nlohmann::json j = nlohmann::json::parse(run.out);
  EXPECT_EQ(j["moved"].get<int>(), static_cast<int>(m.moving.size()));
  EXPECT_EQ(j["failed"], 0);
  EXPECT_TRUE(list_ids(m.fourth).empty());
  for (const auto& s : shapes_) EXPECT_EQ(get_bytes(router_.address, s.id), m.got_before[s.id]) << s.id;
}

// Bad shard lists are refused before anything moves.
TEST(RebalanceCommand, RefusesBadShardLists) {
  test::TempDir dir;
  std::vector<ServerProcess> servers = {test::start_server(dir.sub("a")), test::start_server(dir.sub("b"))};
  Reaper reaper{{&servers[0], &servers[1]}};
  const std::vector<std::string> names = {servers[0].address, servers[1].address};
  std::vector<test::NamedMesh> shapes = test::mixed_set(4);  // a sphere and a torus: quick to ingest
  shapes.erase(shapes.begin(), shapes.begin() + 2);
  ingest_all(names[0], shapes);
  test::CliRun run = test::srd_cli("rebalance --from " + joined(names) + " --to " + names[0] + "," + names[0]);
  EXPECT_EQ(run.exit_code, 3) << run.err;
  EXPECT_NE(run.err.find("named twice"), std::string::npos) << run.err;
  run = test::srd_cli("rebalance --from " + joined(names) + " --to nonsense");
  EXPECT_EQ(run.exit_code, 3) << run.err;
  EXPECT_NE(run.err.find("host:port"), std::string::npos) << run.err;
  run = test::srd_cli("rebalance --from " + joined(names) + " --to " + joined(names) + ",127.0.0.1:1 --timeout 3");
  EXPECT_EQ(run.exit_code, 1) << run.err;  // a shard that cannot be listed: nothing moved
  EXPECT_NE(run.err.find("nothing was moved"), std::string::npos) << run.err;
  EXPECT_EQ(list_ids(names[0]).size(), 2u);  // nothing moved
  EXPECT_TRUE(list_ids(names[1]).empty());
}

// Export and Import need the token like any other call, and srd rebalance sends it (--token-file,
// over --tls-ca): a shard with TLS and a token file refuses both without it.
TEST(RebalanceTls, ExportImportAndTheCommandNeedTheToken) {
  test::TempDir dir;
  const test::TestCertificates certs = test::make_certificates(dir.path());
  const std::string tokens = test::write_file(dir.sub("tokens"), "rebalance-token-0123456789abcdef\n");
  ServerProcess shard = test::start_server(
      dir.sub("db"), "127.0.0.1:0", {"--tls-cert", certs.server_cert, "--tls-key", certs.server_key, "--auth-token-file", tokens});
  Reaper reaper{{&shard}};
  std::ifstream in(certs.server_cert);
  std::stringstream pem;
  pem << in.rdbuf();
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = pem.str();
  auto stub = v1::Srd::NewStub(grpc::CreateChannel(shard.address, grpc::SslCredentials(ssl)));
  v1::ExportRequest get;
  get.set_id("anything");
  v1::ExportResponse exported;
  EXPECT_EQ(stub->Export(context().get(), get, &exported).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  v1::ImportRequest put;
  put.mutable_record()->mutable_summary()->set_id("anything");
  v1::ImportResponse imported;
  EXPECT_EQ(stub->Import(context().get(), put, &imported).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  const std::string command = "rebalance --from " + shard.address + " --to " + shard.address + " --tls-ca " + certs.server_cert;
  test::CliRun run = test::srd_cli(command);
  EXPECT_EQ(run.exit_code, 1) << run.err;
  EXPECT_NE(run.err.find("UNAUTHENTICATED"), std::string::npos) << run.err;
  run = test::srd_cli(command + " --token-file " + tokens);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("moved 0, kept 0, failed 0"), std::string::npos) << run.out;
}

}  // namespace
}  // namespace srd
