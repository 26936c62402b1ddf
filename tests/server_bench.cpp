// srd-server over loopback (issue 5, benchmarks; not in ctest): ingest throughput with 1 and 2
// feature workers beside its floor (one shape's features time / workers, measured in the same
// run), Match and Retrieve RPC latency p50/p99 for stored ids beside the floor of an empty RPC
// (the health check) over the same channel, and the same Match and Retrieve called on a
// ShapeService directly (no RPC) for what the transport adds. Run: build/tests/server_bench.

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include <sys/resource.h>

#include "core/features.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/laplacian.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/stopwatch.hpp"
#include "grpc/health/v1/health.grpc.pb.h"
#include "tbb/task_arena.h"
#include "server/convert.hpp"
#include "server/dense_distances.hpp"
#include "server/server.hpp"
#include "server/shape_service.hpp"
#include "server/shape_store.hpp"
#include "tests/bench_main.hpp"
#include "tests/server_fixtures.hpp"

namespace srd {
namespace {

server::ServerOptions bench_options(const std::string& db, int workers) {
  server::ServerOptions o = test::quiet_options(db);
  o.ingest_workers = workers;
  o.max_in_flight = 64;
  o.stream_window = 2 * workers;
  return o;
}

std::vector<Mesh> ingest_meshes() {  // 8 humanoids of level 2 (3,618 vertices), 4 poses and mirrors
  std::vector<Mesh> out;
  for (const auto& s : test::generated_set(4))
    if (s.shape_class == "humanoid" || s.shape_class == "mirror") out.push_back(s.mesh);
  return out;
}

// This process's CPU time (user + system, every thread) in ms.
double process_cpu_ms() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  auto ms = [](const timeval& t) { return t.tv_sec * 1e3 + t.tv_usec / 1e3; };
  return ms(u.ru_utime) + ms(u.ru_stime);
}

// Times `call` once per iteration; its p50 and p99 latency in ms as counters, and the process's
// CPU time per call (client and in-process server): on a machine shared with other builds the
// latency waits for the cores, the CPU time much less so.
template <class Call>
void time_calls(benchmark::State& state, Call&& call) {
  std::vector<double> ms;
  const double cpu0 = process_cpu_ms();
  for (auto _ : state) {
    const auto t0 = Clock::now();
    call();
    ms.push_back(ms_since(t0));
  }
  const double cpu = process_cpu_ms() - cpu0;
  std::sort(ms.begin(), ms.end());
  if (ms.empty()) return;
  state.counters["p50_ms"] = ms[ms.size() / 2];
  state.counters["p99_ms"] = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  state.counters["cpu_ms/call"] = cpu / ms.size();
}

v1::MatchRequest match_request() {  // of two stored poses
  v1::MatchRequest request;
  request.mutable_source()->set_id("humanoid-0");
  request.mutable_target()->set_id("humanoid-1");
  return request;
}

v1::RetrieveRequest retrieve_request() {  // the top 10 for a stored pose
  v1::RetrieveRequest request;
  request.mutable_query()->set_id("humanoid-0");
  request.set_k(10);
  return request;
}

// Floors of the ingest figure, in process, no RPC and no store: the same 8 shapes' features
// (prepare + pipeline) on `threads` threads, each in its own one-slot task arena like the
// server's workers. threads:1 is the one-core rate; threads:2 is what two cores give this
// machine for the same work, the ceiling of the 2-worker ingest.
void BM_FeaturesFloor(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const std::vector<Mesh> meshes = ingest_meshes();
  int64_t shapes = 0;
  for (auto _ : state) {
    std::atomic<size_t> next{0};
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t)
      pool.emplace_back([&] {
        tbb::task_arena(1).execute([&] {
          for (size_t i; (i = next++) < meshes.size();)
            benchmark::DoNotOptimize(compute_features(prepare_mesh(meshes[i])));
        });
      });
    for (auto& t : pool) t.join();
    shapes += static_cast<int64_t>(meshes.size());
  }
  state.counters["shapes_per_s"] = benchmark::Counter(static_cast<double>(shapes), benchmark::Counter::kIsRate);
  state.SetLabel("floor for ingest with as many workers");
}
BENCHMARK(BM_FeaturesFloor)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void BM_IngestStream(benchmark::State& state) {
  const int workers = static_cast<int>(state.range(0));
  test::TempDir dir;
  server::Server server(bench_options(dir.sub("db"), workers));
  auto stub = test::stub_for(server.address());
  const std::vector<Mesh> meshes = ingest_meshes();
  int64_t shapes = 0;
  for (auto _ : state) {
    auto ctx = test::context(600);
    auto stream = stub->IngestStream(ctx.get());
    for (size_t i = 0; i < meshes.size(); ++i) {
      v1::IngestRequest r;
      r.set_id("shape-" + std::to_string(i));
      r.set_replace(true);  // recompute every iteration
      *r.mutable_mesh() = test::mesh_message(meshes[i]);
      stream->Write(r);
    }
    stream->WritesDone();
    v1::IngestStreamResponse a;
    while (stream->Read(&a))
      if (a.code() != 0) state.SkipWithError(a.message().c_str());
    if (!stream->Finish().ok()) state.SkipWithError("stream failed");
    shapes += static_cast<int64_t>(meshes.size());
  }
  state.counters["shapes_per_s"] = benchmark::Counter(static_cast<double>(shapes), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_IngestStream)->Arg(1)->Arg(2)->ArgName("workers")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

// A server with `n` stored shapes: the 12 generated ones, then level-1 humanoids in varied poses.
// `collection`: the default collection re-rank (docs/design.md §6.10); false: srd-server
// --retrieval-collection-rerank none, the query expansion.
server::ServerOptions stored_options(const std::string& db, bool collection) {
  server::ServerOptions o = bench_options(db, 2);
  if (!collection) o.retrieval.collection = {};
  return o;
}

struct StoredServer {
  explicit StoredServer(int n, bool collection = true) : server(stored_options(dir.sub("db"), collection)) {
    channel = grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials());
    stub = v1::Srd::NewStub(channel);
    auto ctx = test::context(3600);
    auto stream = stub->IngestStream(ctx.get());
    const auto set = test::generated_set(4);
    for (int i = 0; i < n; ++i) {
      v1::IngestRequest r;
      if (i < static_cast<int>(set.size())) {
        r.set_id(set[i].id);
        *r.mutable_mesh() = test::mesh_message(set[i].mesh);
      } else {
        HumanoidPose p;
        p.left_shoulder = 0.01 * (i % 50), p.right_elbow = 0.013 * (i % 37), p.left_knee = 0.011 * (i % 29);
        const Humanoid h = humanoid({.subdivisions = 1, .pose = p});
        r.set_id("extra-" + std::to_string(i));
        *r.mutable_mesh() = test::mesh_message(i % 2 ? mirrored(h).mesh : h.mesh);
      }
      stream->Write(r);
    }
    stream->WritesDone();
    v1::IngestStreamResponse a;
    while (stream->Read(&a)) stored += a.code() == 0;
    stream->Finish();
  }
  test::TempDir dir;
  server::Server server;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Srd::Stub> stub;
  int stored = 0;
};

// Servers by stored count, built on first use and shut down in main before static destruction.
std::map<std::pair<int, bool>, std::unique_ptr<StoredServer>> g_servers;
StoredServer& stored_server(int n, bool collection = true) {
  auto& s = g_servers[{n, collection}];
  if (!s) s = std::make_unique<StoredServer>(n, collection);
  return *s;
}

void BM_HealthRpc(benchmark::State& state) {  // the floor: an empty RPC over the same channel
  StoredServer& s = stored_server(12);
  auto health = grpc::health::v1::Health::NewStub(s.channel);
  time_calls(state, [&] {
    grpc::health::v1::HealthCheckResponse r;
    grpc::ClientContext ctx;
    if (!health->Check(&ctx, {}, &r).ok()) state.SkipWithError("health failed");
  });
}
BENCHMARK(BM_HealthRpc)->Unit(benchmark::kMicrosecond)->UseRealTime()->Iterations(2000);

void BM_MatchRpc(benchmark::State& state) {
  StoredServer& s = stored_server(12);
  const v1::MatchRequest request = match_request();
  time_calls(state, [&] {
    grpc::ClientContext ctx;
    v1::MatchResponse r;
    if (!s.stub->Match(&ctx, request, &r).ok()) state.SkipWithError("match failed");
  });
}
BENCHMARK(BM_MatchRpc)->Unit(benchmark::kMicrosecond)->UseRealTime()->Iterations(1000);

// collection:1 — the default, the collection re-rank (kChosenCollectionRerank, a pool of 96);
// collection:0 — the query expansion (--retrieval-collection-rerank none).
void BM_RetrieveRpc(benchmark::State& state) {
  StoredServer& s = stored_server(static_cast<int>(state.range(0)), state.range(1) != 0);
  const v1::RetrieveRequest request = retrieve_request();
  time_calls(state, [&] {
    grpc::ClientContext ctx;
    v1::RetrieveResponse r;
    if (!s.stub->Retrieve(&ctx, request, &r).ok()) state.SkipWithError("retrieve failed");
  });
  state.counters["stored"] = s.stored;
}
BENCHMARK(BM_RetrieveRpc)
    ->ArgsProduct({{12, 220, 1000}, {0, 1}})
    ->ArgNames({"stored", "collection"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(100);

// A dense Match of two stored SHREC'07 humans, models 1 and 8 (11,015 vertices), through the
// RPC, beside its floors measured in the same run (docs/scale.md, "Dense maps"). The three
// arguments are where the dense distances come from: 0 "stored", the V × n floats in the store
// (what every store held before schema 4: the records imported with their distances); 1
// "recomputed" from the stored mesh at every call (--dense-cache 0); 2 "cached" (--dense-cache 4,
// recomputed at the first call only).
std::string shrec_path(int model) {
  return std::string(SRD_DATA_DIR) + "/shrec07/meshes/" + std::to_string(model) + ".off";
}

struct DenseServer {
  explicit DenseServer(int mode) {
    server::ServerOptions o = bench_options(dir.sub("db"), 2);
    o.dense_cache_shapes = mode == 2 ? 4 : 0;
    server.emplace(o);
    stub = test::stub_for(server->address());
    for (const int model : {1, 8}) {
      v1::IngestRequest r;
      r.set_id(std::to_string(model));
      *r.mutable_mesh() = test::mesh_message(read_mesh(shrec_path(model)));
      v1::IngestResponse response;
      grpc::ClientContext ctx;
      ok = ok && stub->Ingest(&ctx, r, &response).ok();
      if (mode == 0 && ok) ok = store_distances(r.id());
    }
  }
  // The shape re-imported with its distances in its meshes record (schema 3's layout).
  bool store_distances(const std::string& id) {
    v1::ExportRequest e;
    e.set_id(id);
    v1::ExportResponse exported;
    grpc::ClientContext ctx;
    if (!stub->Export(&ctx, e, &exported).ok()) return false;
    ShapeFeatures f = server::from_proto(exported.record().features());
    server::DenseDistances(0).attach(id, exported.dense(), f);
    v1::ImportRequest i;
    *i.mutable_record() = exported.record();
    *i.mutable_dense() = exported.dense();
    server::put_dense_distances(f, *i.mutable_dense());
    i.set_replace(true);
    v1::ImportResponse imported;
    grpc::ClientContext ctx2;
    return stub->Import(&ctx2, i, &imported).ok() && imported.stored();
  }
  test::TempDir dir;
  std::optional<server::Server> server;
  std::unique_ptr<v1::Srd::Stub> stub;
  bool ok = true;
};

void BM_DenseMatchRpc(benchmark::State& state) {
  if (!std::filesystem::exists(shrec_path(8))) return state.SkipWithError("SHREC'07 data not found");
  DenseServer s(static_cast<int>(state.range(0)));
  if (!s.ok) return state.SkipWithError("ingest failed");
  v1::MatchRequest request;
  request.mutable_source()->set_id("1");
  request.mutable_target()->set_id("8");
  request.set_dense(true);
  time_calls(state, [&] {
    grpc::ClientContext ctx;
    v1::MatchResponse r;
    if (!s.stub->Match(&ctx, request, &r).ok()) state.SkipWithError("match failed");
  });
  state.SetLabel(state.range(0) == 0 ? "stored" : state.range(0) == 1 ? "recomputed" : "cached");
}
BENCHMARK(BM_DenseMatchRpc)->DenseRange(0, 2)->ArgName("distances")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(20);

// Its floors, model 8 on one thread: the bare factorization (Laplacian, analysis, numeric
// factorization of the grounded Laplacian), and the recomputation alone (core
// vertex_sparse_distances of the features' sparse points: two factorizations and one solve).
void BM_DenseFloor(benchmark::State& state) {
  if (!std::filesystem::exists(shrec_path(8))) return state.SkipWithError("SHREC'07 data not found");
  const PreparedMesh prepared = prepare_mesh(read_mesh(shrec_path(8)));
  const std::vector<int> sparse = compute_features(prepared).sparse;
  const bool bare = state.range(0) == 0;
  tbb::task_arena(1).execute([&] {
    time_calls(state, [&] {
      if (bare) {
        const SparseMatrix L = cotangent_laplacian(prepared.mesh);
        benchmark::DoNotOptimize(GroundedLaplacian(L, 0));
      } else {
        benchmark::DoNotOptimize(vertex_sparse_distances(prepared.mesh, sparse));
      }
    });
  });
  state.SetLabel(bare ? "bare factorization, model 8" : "vertex_sparse_distances, model 8");
}
BENCHMARK(BM_DenseFloor)->DenseRange(0, 1)->ArgName("stage")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(20);

// The 12 generated shapes in a ShapeService over its own store, called without gRPC.
struct StoredService {
  StoredService()
      : options(test::quiet_options(dir.sub("db"))), store(options.db_path, feature_parameters(options.features)),
        service(store, options) {
    for (const auto& s : test::generated_set(4)) {
      v1::IngestRequest r;
      r.set_id(s.id);
      *r.mutable_mesh() = test::mesh_message(s.mesh);
      v1::IngestResponse response;
      service.ingest(r, response);
    }
  }
  test::TempDir dir;
  server::ServerOptions options;
  server::ShapeStore store;
  server::ShapeService service;
};
std::unique_ptr<StoredService> g_service;
StoredService& stored_service() {
  if (!g_service) g_service = std::make_unique<StoredService>();
  return *g_service;
}

// The Match and Retrieve RPCs' requests, answered by ShapeService::match / retrieve directly.
void BM_Direct(benchmark::State& state, const std::function<void(server::ShapeService&)>& call) {
  server::ShapeService& service = stored_service().service;
  time_calls(state, [&] { call(service); });
}
BENCHMARK_CAPTURE(BM_Direct, Match, [request = match_request()](server::ShapeService& s) {
  v1::MatchResponse r;
  s.match(request, r);
})->Unit(benchmark::kMicrosecond)->UseRealTime()->Iterations(1000);
BENCHMARK_CAPTURE(BM_Direct, Retrieve, [request = retrieve_request()](server::ShapeService& s) {
  v1::RetrieveResponse r;
  s.retrieve(request, r);
})->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(100);

}  // namespace
}  // namespace srd

int main(int argc, char** argv) {
  const int rc = srd::bench::run(argc, argv, [] {});
  srd::g_servers.clear();
  srd::g_service.reset();
  return rc;
}
