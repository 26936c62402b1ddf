// What TLS costs the Match RPC (issue 19's target: TLS adds <= 0.5 ms to the p50): the same two
// stored humanoids matched on three in-process servers in the same run, plaintext, TLS, and TLS
// with a bearer token, their calls interleaved (plain, TLS, TLS+token, then the next round) so
// the machine's noise falls on all three alike. Channels are made once (the handshake is not
// in the per-call figures). Counters: p50 and p99 of each in ms and the p50 differences.

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "core/shapes.hpp"
#include "tests/bench_main.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/test_certificates.hpp"

namespace srd {
namespace {

using Clock = std::chrono::steady_clock;
constexpr const char* kToken = "tls-bench-token-0123456789abcdef";

std::string read(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

struct Servers {
  Servers() : certs(test::make_certificates(dir.path())) {
    const std::string tokens = test::write_file(dir.sub("tokens"), std::string(kToken) + "\n");
    server::ServerOptions p = test::quiet_options(dir.sub("plain"));
    server::ServerOptions t = test::quiet_options(dir.sub("tls"));
    t.tls_cert_file = certs.server_cert, t.tls_key_file = certs.server_key;
    server::ServerOptions a = t;
    a.db_path = dir.sub("token");
    a.auth_token_file = tokens;
    plain = std::make_unique<server::Server>(p);
    tls = std::make_unique<server::Server>(t);
    token = std::make_unique<server::Server>(a);
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = read(certs.server_cert);
    stubs.push_back(test::stub_for(plain->address()));
    stubs.push_back(v1::Srd::NewStub(grpc::CreateChannel(tls->address(), grpc::SslCredentials(ssl))));
    stubs.push_back(v1::Srd::NewStub(grpc::CreateChannel(token->address(), grpc::SslCredentials(ssl))));
    const std::vector<HumanoidPose> poses = test::test_poses();
    for (int i = 0; i < 2; ++i) {
      v1::IngestRequest r;
      r.set_id("humanoid-" + std::to_string(i));
      *r.mutable_mesh() = test::mesh_message(humanoid({.subdivisions = 2, .pose = poses[i]}).mesh);
      for (size_t s = 0; s < stubs.size(); ++s) {
        auto ctx = test::context(600);
        if (s == 2) ctx->AddMetadata("authorization", std::string("Bearer ") + kToken);
        v1::IngestResponse response;
        if (!stubs[s]->Ingest(ctx.get(), r, &response).ok()) throw std::runtime_error("ingest failed");
      }
    }
  }
  test::TempDir dir;
  test::TestCertificates certs;
  std::unique_ptr<server::Server> plain, tls, token;
  std::vector<std::unique_ptr<v1::Srd::Stub>> stubs;  // plaintext, TLS, TLS + token
};
std::unique_ptr<Servers> g_servers;

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

void BM_MatchRpcTlsCost(benchmark::State& state) {
  if (!g_servers) g_servers = std::make_unique<Servers>();
  v1::MatchRequest request;
  request.mutable_source()->set_id("humanoid-0");
  request.mutable_target()->set_id("humanoid-1");
  std::vector<double> ms[3];
  for (auto _ : state) {
    for (int s = 0; s < 3; ++s) {
      grpc::ClientContext ctx;
      if (s == 2) ctx.AddMetadata("authorization", std::string("Bearer ") + kToken);
      v1::MatchResponse r;
      const auto t0 = Clock::now();
      if (!g_servers->stubs[s]->Match(&ctx, request, &r).ok()) state.SkipWithError("match failed");
      ms[s].push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
  }
  const char* names[] = {"plain", "tls", "tls_token"};
  for (int s = 0; s < 3; ++s) {
    state.counters[std::string(names[s]) + "_p50_ms"] = percentile(ms[s], 0.5);
    state.counters[std::string(names[s]) + "_p99_ms"] = percentile(ms[s], 0.99);
  }
  state.counters["tls_minus_plain_p50_ms"] = percentile(ms[1], 0.5) - percentile(ms[0], 0.5);
  state.counters["token_minus_plain_p50_ms"] = percentile(ms[2], 0.5) - percentile(ms[0], 0.5);
}
BENCHMARK(BM_MatchRpcTlsCost)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(500);

}  // namespace
}  // namespace srd

int main(int argc, char** argv) {
  const int rc = srd::bench::run(argc, argv, [] {});
  srd::g_servers.reset();
  return rc;
}
