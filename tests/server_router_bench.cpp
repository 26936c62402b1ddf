// srd-router over 3 shards against one srd-server, the same shapes, the same run: ingest rate
// (one IngestStream of N shapes into an empty store) and Retrieve latency (k = 10, stored-id
// queries cycling over the shapes). All processes are the real binaries on 127.0.0.1; on this
// 2-core machine the 3 shards share the cores with the router and with each other. The router's
// Retrieve (docs/design.md §6.2) does one server's matches — each batch of 8 candidates matched by
// the shards that hold them — plus two scatter round trips (the expansion's neighbours, the
// candidates) and one per rerank batch; on separate machines a batch's matches run in parallel.
//   build/tests/server_router_bench --benchmark_repetitions=3     (SRD_ROUTER_BENCH_SHAPES=1000)

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include <benchmark/benchmark.h>
#include <grpcpp/grpcpp.h>

#include "grpc/health/v1/health.grpc.pb.h"

#include "tests/bench_main.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"

namespace srd {
namespace {

int shape_count() {
  const char* env = std::getenv("SRD_ROUTER_BENCH_SHAPES");
  return env ? std::max(8, std::atoi(env)) : 1000;
}

const std::vector<test::NamedMesh>& shapes() {
  static const std::vector<test::NamedMesh> s = test::mixed_set(shape_count());
  return s;
}

// One server, or three shards and a router; address() is what clients talk to.
struct Deployment {
  explicit Deployment(bool routed) {
    const std::vector<std::string> max_k = {"--max-k", "256"};
    if (!routed) {
      processes.push_back(test::start_server(dir.sub("single"), "127.0.0.1:0", max_k));
      return;
    }
    std::string list;
    for (int i = 0; i < 3; ++i) {
      processes.push_back(test::start_server(dir.sub("shard" + std::to_string(i)), "127.0.0.1:0", max_k));
      list += (i ? "," : "") + processes.back().address;
    }
    processes.push_back(test::start_process("srd-router", {"--shards", list, "--listen", "127.0.0.1:0", "--quiet"}));
  }
  ~Deployment() {
    for (auto& p : processes) test::reap(p);
  }
  const std::string& address() const { return processes.back().address; }
  // The CPU time (user + system) all its processes have used, in ms (/proc/PID/stat).
  double cpu_ms() const {
    double total = 0;
    for (const auto& p : processes) {
      std::ifstream stat("/proc/" + std::to_string(p.pid) + "/stat");
      std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
      std::istringstream rest(text.substr(text.rfind(')') + 2));  // after "pid (comm) "
      std::string field;
      double utime = 0, stime = 0;
      for (int i = 3; i <= 15 && rest >> field; ++i) {
        if (i == 14) utime = std::stod(field);
        if (i == 15) stime = std::stod(field);
      }
      total += (utime + stime) * 1000.0 / sysconf(_SC_CLK_TCK);
    }
    return total;
  }

  test::TempDir dir;
  std::vector<test::ServerProcess> processes;
};

std::unique_ptr<Deployment>& deployment(bool routed) {
  static std::unique_ptr<Deployment> d[2];
  return d[routed];
}

// Ingests every shape through one IngestStream; the number stored.
int ingest(const std::string& address) {
  const auto answers = test::ingest_stream(address, shapes(), 3600);
  return static_cast<int>(std::count_if(answers.begin(), answers.end(), [](const auto& a) { return a.code() == 0; }));
}

// The deployment of BM_Retrieve and BM_Health, made and filled by the first of them that runs.
Deployment& stored_deployment(bool routed) {
  if (!deployment(routed)) {
    deployment(routed) = std::make_unique<Deployment>(routed);
    ingest(deployment(routed)->address());
  }
  return *deployment(routed);
}

// p50_ms and p99_ms of the calls' latencies `ms` (sorted here).
void set_latency_counters(benchmark::State& state, std::vector<double>& ms) {
  std::sort(ms.begin(), ms.end());
  if (ms.empty()) return;
  state.counters["p50_ms"] = ms[ms.size() / 2];
  state.counters["p99_ms"] = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
}

// A fresh deployment per iteration: the rate of one whole ingest (the meshes are generated before).
void BM_Ingest(benchmark::State& state) {
  const bool routed = state.range(0) != 0;
  shapes();
  int stored = 0;
  for (auto _ : state) {
    state.PauseTiming();
    deployment(routed) = std::make_unique<Deployment>(routed);
    state.ResumeTiming();
    stored = ingest(deployment(routed)->address());
  }
  if (stored != static_cast<int>(shapes().size())) state.SkipWithError("not every shape was stored");
  state.SetItemsProcessed(state.iterations() * stored);
  if (!routed) {  // the capacity plan's per-shape figures (docs/deploy.md): store, memory, record
    const Deployment& d = *deployment(false);
    std::uintmax_t disk = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(d.dir.sub("single")))
      if (e.is_regular_file()) disk += e.file_size();
    const double rss = test::rss_mb(d.processes.back().pid);
    v1::GetRequest get;
    get.set_id(shapes().front().id);
    get.set_include_features(true);
    v1::GetResponse got;
    test::stub_for(d.address())->Get(test::context().get(), get, &got);
    state.counters["disk_KB/shape"] = disk / 1024.0 / stored;
    state.counters["rss_MB"] = rss;
    state.counters["features_KB(humanoid)"] = got.record().features().ByteSizeLong() / 1024.0;
  }
  state.SetLabel(routed ? "router over 3 shards" : "one server");
}
BENCHMARK(BM_Ingest)->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Retrieve(benchmark::State& state) {
  const bool routed = state.range(0) != 0;
  Deployment& d = stored_deployment(routed);
  auto stub = test::stub_for(d.address());
  size_t next = 0;
  std::vector<double> ms;
  int reranked = 0;
  const double cpu0 = d.cpu_ms();
  for (auto _ : state) {
    v1::RetrieveRequest request;
    request.mutable_query()->set_id(shapes()[next++ % shapes().size()].id);
    request.set_k(10);
    v1::RetrieveResponse response;
    const auto t0 = std::chrono::steady_clock::now();
    const grpc::Status s = stub->Retrieve(test::context().get(), request, &response);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    reranked += response.reranked();
    if (!s.ok() || response.hits_size() != 10) {
      state.SkipWithError(s.error_message().c_str());
      break;
    }
  }
  set_latency_counters(state, ms);
  if (!ms.empty()) {
    state.counters["reranked"] = static_cast<double>(reranked) / ms.size();
    // The servers' and the router's CPU per Retrieve: what the latency would be on idle cores
    // if the work did not overlap (the machine is shared with other builds).
    state.counters["cpu_ms/call"] = (d.cpu_ms() - cpu0) / ms.size();
  }
  state.SetLabel(std::string(routed ? "router over 3 shards" : "one server") + ", " +
                 std::to_string(shapes().size()) + " stored, k = 10");
}
// A fixed count, so that both deployments answer the same queries (the first 30 ids).
BENCHMARK(BM_Retrieve)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(30);

// The floor: an empty RPC (the health check) to the same address, router or server.
void BM_Health(benchmark::State& state) {
  const bool routed = state.range(0) != 0;
  Deployment& d = stored_deployment(routed);
  auto health = grpc::health::v1::Health::NewStub(
      grpc::CreateChannel(d.address(), grpc::InsecureChannelCredentials()));
  std::vector<double> ms;
  for (auto _ : state) {
    grpc::health::v1::HealthCheckResponse r;
    const auto t0 = std::chrono::steady_clock::now();
    const grpc::Status s = health->Check(test::context().get(), {}, &r);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (!s.ok()) {
      state.SkipWithError(s.error_message().c_str());
      break;
    }
  }
  set_latency_counters(state, ms);
  state.SetLabel(routed ? "router over 3 shards" : "one server");
}
BENCHMARK(BM_Health)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(500);

}  // namespace
}  // namespace srd

int main(int argc, char** argv) {
  return srd::bench::run(argc, argv, [] {});
}
