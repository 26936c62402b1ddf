// libFuzzer target: the request validation of Ingest, Match and Retrieve, reached the way a
// client reaches it — an in-process srd-server (127.0.0.1:0, a temporary store holding three
// small shapes) called through a gRPC stub. The first byte picks the RPC, the rest is the
// request message. Every answer is a status; the server crashing, a sanitizer report in one
// of its threads, or a call outliving its deadline (libFuzzer's -timeout) is a bug.
// The limits are small (max_vertices 5000, k ≤ 10, 30 sparse points) so a valid mesh is cheap.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/server.hpp"
#include "srd/v1/srd.grpc.pb.h"
#include "tests/fuzz/fuzz_options.hpp"
#include "tests/server_fixtures.hpp"

namespace {

struct Fixture {
  srd::test::TempDir dir;
  std::unique_ptr<srd::server::Server> server;
  std::unique_ptr<srd::v1::Srd::Stub> stub;
};

// Never destroyed: libFuzzer ends the process with exit(), and joining the server's threads
// there would only slow it down (the pointer stays reachable, so LSan does not call it a leak).
Fixture& fixture() {
  static Fixture* f = [] {
    auto* fx = new Fixture;
    srd::server::ServerOptions o = srd::test::quiet_options(fx->dir.sub("db"));
    o.ingest_workers = 1;
    o.max_in_flight = 4;
    o.max_vertices = 5000;
    o.max_k = 10;
    o.max_consensus_ids = 4;
    o.max_rerank = 8;
    o.shutdown_grace = std::chrono::milliseconds(100);
    o.features = srd::fuzz::feature_options();  // 30 sparse points: an ingest costs less
    o.features.dense_data = true;               // so that dense matches are reachable
    fx->server = std::make_unique<srd::server::Server>(o);
    fx->stub = srd::test::stub_for(fx->server->address());
    // The stored shapes the requests can name: "a", "b" (a pose of it), "c" (its mirror).
    const srd::Humanoid rest = srd::humanoid({.subdivisions = 1, .pose = {}, .left_arm_scale = 1.3});
    const srd::Humanoid posed =
        srd::humanoid({.subdivisions = 1, .pose = srd::test::test_poses()[1], .left_arm_scale = 1.3});
    const std::pair<const char*, srd::Mesh> shapes[] = {
        {"a", rest.mesh}, {"b", posed.mesh}, {"c", srd::mirrored(rest).mesh}};
    for (const auto& [id, mesh] : shapes) {
      srd::v1::IngestRequest request;
      request.set_id(id);
      *request.mutable_mesh() = srd::test::mesh_message(mesh);
      srd::v1::IngestResponse response;
      const grpc::Status status = fx->stub->Ingest(srd::test::context(300).get(), request, &response);
      if (!status.ok()) {
        std::fprintf(stderr, "fuzz_requests: ingest of %s failed: %s\n", id, status.error_message().c_str());
        std::abort();
      }
    }
    return fx;
  }();
  return *f;
}

bool fixed_id(const std::string& id) { return id == "a" || id == "b" || id == "c"; }

// A status the server must never give to a malformed request: INTERNAL is a bug or a library
// failure (server/status.hpp), UNKNOWN an exception that escaped the mapping.
void check(const grpc::Status& status, const char* rpc) {
  if (status.error_code() == grpc::StatusCode::INTERNAL || status.error_code() == grpc::StatusCode::UNKNOWN) {
    std::fprintf(stderr, "fuzz_requests: %s answered %d: %s\n", rpc, status.error_code(),
                 status.error_message().c_str());
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  fixture();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  Fixture& fx = fixture();
  const void* message = data + 1;
  const int length = static_cast<int>(size - 1);
  switch (data[0] % 3) {
    case 0: {
      srd::v1::IngestRequest request;
      if (!request.ParseFromArray(message, length)) return 0;
      if (fixed_id(request.id())) request.set_id("fuzz-" + request.id());  // keep the fixture's shapes
      srd::v1::IngestResponse response;
      const grpc::Status status = fx.stub->Ingest(srd::test::context(20).get(), request, &response);
      check(status, "Ingest");
      if (status.ok()) {  // keep the store at its three shapes, so Retrieve stays as fast
        srd::v1::DeleteRequest del;
        del.set_id(request.id());
        srd::v1::DeleteResponse deleted;
        check(fx.stub->Delete(srd::test::context(20).get(), del, &deleted), "Delete");
      }
      break;
    }
    case 1: {
      srd::v1::MatchRequest request;
      if (!request.ParseFromArray(message, length)) return 0;
      srd::v1::MatchResponse response;
      check(fx.stub->Match(srd::test::context(20).get(), request, &response), "Match");
      break;
    }
    case 2: {
      srd::v1::RetrieveRequest request;
      if (!request.ParseFromArray(message, length)) return 0;
      srd::v1::RetrieveResponse response;
      check(fx.stub->Retrieve(srd::test::context(20).get(), request, &response), "Retrieve");
      break;
    }
  }
  return 0;
}
