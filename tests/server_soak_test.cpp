// The soak under faults (issue 19): 8 client threads mix Ingest, Match, Retrieve and Delete
// through the real srd-server while it is kill -9'd and restarted 3 times. Afterwards every
// acknowledged ingest is in the store and whole (features and dense data read back), every
// acknowledged delete is gone, and no status but UNAVAILABLE / DEADLINE_EXCEEDED was answered.
// Every status is counted and printed with the p50/p99 latency of each method under load.
//
// 60 s by default; SRD_SOAK_SECONDS sets the length (the bound: 300, the 5 minute run).

#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/shape_store.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"

namespace srd {
namespace {

using Clock = std::chrono::steady_clock;

// A sanitizer tree (SRD_TEST_SANITIZED, tests/CMakeLists.txt) runs every call about 10× slower
// (ASan at load ~8: Ingest p50 4.4 s, 22 ingests in 60 s over 8 clients): each call gets 60 s
// instead of 20, a client matches, retrieves and deletes once it holds 1 shape instead of 3, and
// the work floors are divided by the slowdown, at least 1 of each.
#ifdef SRD_TEST_SANITIZED
constexpr int kSlowdown = 10;
#else
constexpr int kSlowdown = 1;
#endif
constexpr int kDeadline = kSlowdown == 1 ? 20 : 60;
constexpr size_t kMinLive = kSlowdown == 1 ? 3 : 1;
constexpr int kMinOk = kSlowdown == 1 ? 2 : 1;

// A port that was free a moment ago (the server binds it again after each restart; gRPC sets
// SO_REUSEADDR, so a killed server's port is not held by TIME_WAIT).
int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t size = sizeof a;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &size) != 0)
    throw std::runtime_error("no free port");
  close(fd);
  return ntohs(a.sin_port);
}

struct Ledger {
  std::mutex mutex;
  std::map<std::string, std::map<std::string, int>> codes;  // method → status name → count
  std::map<std::string, std::vector<double>> ok_ms;         // method → latencies of OK answers
  std::vector<std::string> unexpected;                      // "method id: CODE message"
  std::set<std::string> ingested, deleted;                  // acknowledged
  std::set<std::string> uncertain;                          // an ingest or delete whose answer was lost
  Clock::time_point start = Clock::now();
  std::vector<std::pair<double, std::string>> failures;     // (s since start, "method CODE: message")

  void record(const std::string& method, const std::string& id, const grpc::Status& s, double ms) {
    std::lock_guard lock(mutex);
    static const char* names[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",
                                  "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
                                  "FAILED_PRECONDITION", "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL",
                                  "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"};
    ++codes[method][names[s.error_code()]];
    if (s.ok()) {
      ok_ms[method].push_back(ms);
      return;
    }
    failures.emplace_back(std::chrono::duration<double>(Clock::now() - start).count(),
                          method + " " + names[s.error_code()] + ": " + s.error_message());
    if (s.error_code() != grpc::StatusCode::UNAVAILABLE && s.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED)
      unexpected.push_back(method + " " + id + ": " + names[s.error_code()] + " " + s.error_message());
  }
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

// One client: its own ids (so no other thread deletes what it matches), a new id per ingest.
void client_loop(int thread, const std::string& address, const std::atomic<bool>& stop, Ledger& ledger) {
  // Reconnect within 0.1-0.5 s of a restart instead of gRPC's backoff of up to 120 s: the
  // soak measures the server, not how long an idle client waits before it tries again. (Not
  // GRPC_ARG_MIN_RECONNECT_BACKOFF_MS: it is also the connect timeout, and 100 ms cuts off
  // handshakes on a loaded machine, "tcp handshaker shutdown".)
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 500);
  auto stub = v1::Srd::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
  std::mt19937 random(1234 + thread);
  std::vector<std::string> live;
  int next = 0;
  auto timed = [&](const std::string& method, const std::string& id, auto call) {
    const auto start = Clock::now();
    const grpc::Status s = call();
    ledger.record(method, id, s, std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    if (s.error_code() == grpc::StatusCode::UNAVAILABLE) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    return s;
  };
  while (!stop) {
    const int op = live.size() < kMinLive ? 0 : std::uniform_int_distribution<int>(0, 9)(random);
    if (op <= 3) {  // ingest, 40%
      const std::string id = "t" + std::to_string(thread) + "-" + std::to_string(next++);
      v1::IngestRequest r;
      r.set_id(id);
      const double x = std::uniform_real_distribution<double>(0, 1)(random);
      *r.mutable_mesh() = test::mesh_message(next % 2 ? torus(32, 12, 1.0, 0.25 + 0.2 * x) : icosphere(3, 1.0 + x));
      v1::IngestResponse response;
      const grpc::Status s = timed("Ingest", id, [&] { return stub->Ingest(test::context(kDeadline).get(), r, &response); });
      std::lock_guard lock(ledger.mutex);
      if (s.ok()) ledger.ingested.insert(id), live.push_back(id);
      else ledger.uncertain.insert(id);  // stored or not: never used again
    } else if (op <= 5) {  // match, 20%
      v1::MatchRequest m;
      m.mutable_source()->set_id(live[random() % live.size()]);
      m.mutable_target()->set_id(live[random() % live.size()]);
      m.set_dense(random() % 2 == 0);
      v1::MatchResponse response;
      timed("Match", m.source().id(), [&] { return stub->Match(test::context(kDeadline).get(), m, &response); });
    } else if (op <= 7) {  // retrieve, 20%
      v1::RetrieveRequest q;
      q.mutable_query()->set_id(live[random() % live.size()]);
      q.set_k(2);
      q.set_chirality(v1::CHIRALITY_ANY);
      v1::RetrieveResponse response;
      timed("Retrieve", q.query().id(), [&] { return stub->Retrieve(test::context(kDeadline).get(), q, &response); });
    } else {  // delete, 20%
      const size_t at = random() % live.size();
      const std::string id = live[at];
      live.erase(live.begin() + at);  // deleted or maybe deleted: never used again
      v1::DeleteRequest d;
      d.set_id(id);
      v1::DeleteResponse response;
      const grpc::Status s = timed("Delete", id, [&] { return stub->Delete(test::context(kDeadline).get(), d, &response); });
      std::lock_guard lock(ledger.mutex);
      if (s.ok()) ledger.deleted.insert(id);
      else ledger.uncertain.insert(id);
    }
  }
}

TEST(Soak, EightClientsThroughThreeKillNineRestartsLoseNothingAcknowledged) {
  const char* env = std::getenv("SRD_SOAK_SECONDS");
  const int seconds = env ? std::max(20, std::atoi(env)) : 60;
  test::TempDir dir;
  const std::string db = dir.sub("db");
  const std::string listen = "127.0.0.1:" + std::to_string(free_port());
  const std::vector<std::string> extra = {"--max-in-flight", "16"};
  test::ServerProcess server = test::start_server(db, listen, extra);

  Ledger ledger;
  std::atomic<bool> stop = false;
  std::vector<std::thread> clients;
  for (int t = 0; t < 8; ++t) clients.emplace_back(client_loop, t, server.address, std::cref(stop), std::ref(ledger));
  const auto start = ledger.start;
  auto since_start = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  std::vector<double> downtime_ms;
  std::vector<std::pair<double, double>> outages;  // (killed, serving again) in s since start
  for (int kill_number = 1; kill_number <= 3; ++kill_number) {
    std::this_thread::sleep_until(start + std::chrono::seconds(seconds * kill_number / 4));
    ASSERT_EQ(kill(server.pid, SIGKILL), 0);
    const auto killed = Clock::now();
    const double killed_s = since_start();
    EXPECT_EQ(test::wait_exit(server.pid, 30), 128 + SIGKILL);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    server = test::start_server(db, listen, extra);
    downtime_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - killed).count());
    outages.emplace_back(killed_s, since_start());
  }
  std::this_thread::sleep_until(start + std::chrono::seconds(seconds));
  stop = true;
  for (auto& c : clients) c.join();
  ASSERT_EQ(kill(server.pid, SIGTERM), 0);
  EXPECT_EQ(test::wait_exit(server.pid, 60), 0);

  std::printf("soak %d s, 8 clients, 3 kill -9 restarts (down %.0f, %.0f, %.0f ms)\n", seconds, downtime_ms[0],
              downtime_ms[1], downtime_ms[2]);
  for (const auto& [method, codes] : ledger.codes) {
    std::printf("  %-9s", method.c_str());
    for (const auto& [code, n] : codes) std::printf(" %s %d", code.c_str(), n);
    const auto& ms = ledger.ok_ms[method];
    std::printf("  | OK p50 %.1f ms p99 %.1f ms\n", percentile(ms, 0.5), percentile(ms, 0.99));
  }
  std::printf("  acknowledged: %zu ingests, %zu deletes; %zu answers lost in the kills\n", ledger.ingested.size(),
              ledger.deleted.size(), ledger.uncertain.size());
  // Where the failures fell: within an outage (from the kill to serving again), in the 5 s
  // after it (clients reconnecting, calls queued behind the restart), or elsewhere.
  int within = 0, after = 0, elsewhere = 0;
  std::map<std::string, std::string> first_message;  // "method CODE" → its first message
  for (const auto& [t, what] : ledger.failures) {
    bool in = false, near = false;
    for (const auto& [down, up] : outages) in |= t >= down && t <= up, near |= t > up && t <= up + 5;
    (in ? within : near ? after : elsewhere) += 1;
    first_message.emplace(what.substr(0, what.find(':')), what);
  }
  std::printf("  failures: %d during the outages, %d in the 5 s after, %d elsewhere\n", within, after, elsewhere);
  std::map<int, int> per_second;
  for (const auto& f : ledger.failures) ++per_second[static_cast<int>(f.first)];
  std::printf("  failures per second (s:count):");
  for (const auto& [t, n] : per_second) std::printf(" %d:%d", t, n);
  std::printf("\n  outages (s):");
  for (const auto& [down, up] : outages) std::printf(" %.1f-%.1f", down, up);
  std::printf("\n");
  for (const auto& [kind, what] : first_message) std::printf("  first %s\n", what.c_str());
  std::map<std::string, std::pair<double, std::string>> last_message;
  for (const auto& [t, what] : ledger.failures) last_message[what.substr(0, what.find(':'))] = {t, what};
  for (const auto& [kind, tw] : last_message) std::printf("  last (%.1f s) %s\n", tw.first, tw.second.c_str());
  EXPECT_TRUE(ledger.unexpected.empty());
  for (const auto& u : ledger.unexpected) ADD_FAILURE() << u;
  // The soak did real work (60 s: 20, 6, 4; under a sanitizer 2, 1, 1).
  EXPECT_GE(ledger.codes["Ingest"]["OK"], std::max(kMinOk, seconds / 3 / kSlowdown));
  EXPECT_GE(ledger.codes["Match"]["OK"], std::max(kMinOk, seconds / 10 / kSlowdown));
  EXPECT_GE(ledger.codes["Delete"]["OK"], std::max(kMinOk, seconds / 15 / kSlowdown));

  // Straight from the store: both shape families hold the same ids; every acknowledged ingest
  // that was not deleted is there and whole, every acknowledged delete is gone.
  server::ShapeStore store(db, feature_parameters(FeatureOptions{}));
  const std::vector<std::string> ids = store.feature_ids();
  EXPECT_EQ(ids, store.mesh_ids());
  const std::set<std::string> stored(ids.begin(), ids.end());
  int whole = 0;
  for (const auto& id : ledger.ingested) {
    if (ledger.deleted.count(id) || ledger.uncertain.count(id)) continue;
    ASSERT_TRUE(stored.count(id)) << "acknowledged ingest " << id << " lost";
    const auto record = store.get(id);
    const auto dense = store.get_dense(id);
    ASSERT_TRUE(record && dense) << id;
    ShapeFeatures f = server::from_proto(record->features());
    server::attach_dense(*dense, f);
    EXPECT_GT(f.num_extreme(), 0) << id;
    EXPECT_EQ(dense->rows(), f.num_vertices) << id;  // schema 4: the distances are recomputed from the mesh
    EXPECT_EQ(dense->cols(), static_cast<int>(f.sparse.size())) << id;
    EXPECT_EQ(dense->mesh().vertices_size(), 3 * f.num_vertices) << id;
    ++whole;
  }
  for (const auto& id : ledger.deleted) EXPECT_FALSE(stored.count(id)) << "acknowledged delete " << id << " is back";
  std::printf("  store: %zu shapes, %d acknowledged and whole, %zu deletes gone\n", ids.size(), whole,
              ledger.deleted.size());
}

}  // namespace
}  // namespace srd
