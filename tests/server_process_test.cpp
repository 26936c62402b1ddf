// srd-server as a real process (build/server/srd-server): port 0 read from its stdout, kill -9
// in the middle of a bulk ingest, restart: every acknowledged shape is whole, nothing partial.

#include <signal.h>

#include <cstdio>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "server/convert.hpp"
#include "server/shape_store.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"

namespace srd {
namespace {

using test::context;
using test::ServerProcess;
using test::start_server;
using test::wait_exit;

TEST(ServerProcess, KillNineMidIngestKeepsEveryAcknowledgedShapeWhole) {
  test::TempDir dir;
  const std::string db = dir.sub("db");
  ServerProcess server = start_server(db);
  std::set<std::string> acknowledged;
  int sent = 0;
  {
    auto stub = test::stub_for(server.address);
    auto ctx = context();
    auto stream = stub->IngestStream(ctx.get());
    // 40 small shapes; the server is killed after the 6th acknowledgement, long before the end.
    for (int i = 0; i < 40; ++i) {
      v1::IngestRequest r;
      r.set_id("shape-" + std::to_string(100 + i));
      const Mesh m = i % 3 == 0 ? humanoid({.subdivisions = 1, .pose = {}}).mesh
                                : i % 3 == 1 ? icosphere(3, 1.0 + 0.01 * i) : torus(40, 14, 1.0, 0.3 + 0.005 * i);
      *r.mutable_mesh() = test::mesh_message(m);
      if (!stream->Write(r)) break;
      ++sent;
    }
    stream->WritesDone();
    v1::IngestStreamResponse a;
    while (stream->Read(&a)) {
      ASSERT_EQ(a.code(), 0) << a.message();
      acknowledged.insert(a.id());
      if (acknowledged.size() == 6) {
        ASSERT_EQ(kill(server.pid, SIGKILL), 0);
        break;
      }
    }
    ctx->TryCancel();
  }
  EXPECT_EQ(wait_exit(server.pid, 30), 128 + SIGKILL);
  ASSERT_EQ(acknowledged.size(), 6u);
  size_t stored = 0;
  {
    // Straight from the store: both shape families hold the same ids, every record whole.
    server::ShapeStore store(db, feature_parameters(FeatureOptions{}));
    const std::vector<std::string> ids = store.feature_ids();
    EXPECT_EQ(ids, store.mesh_ids());
    stored = ids.size();
    std::printf("sent %d, acknowledged %zu, stored %zu when killed\n", sent, acknowledged.size(), stored);
    EXPECT_LT(stored, 40u);  // the kill came mid-ingest
    for (const auto& id : acknowledged) EXPECT_TRUE(std::find(ids.begin(), ids.end(), id) != ids.end()) << id;
    for (const auto& id : ids) {
      const auto record = store.get(id);
      const auto dense = store.get_dense(id);
      ASSERT_TRUE(record && dense) << id;
      ShapeFeatures f = server::from_proto(record->features());
      server::attach_dense(*dense, f);
      EXPECT_EQ(dense->rows(), f.num_vertices) << id;  // schema 4: the distances are recomputed from the mesh
      EXPECT_EQ(dense->cols(), static_cast<int>(f.sparse.size())) << id;
      EXPECT_EQ(dense->mesh().vertices_size(), 3 * f.num_vertices) << id;
      EXPECT_EQ(record->summary().id(), id);
    }
  }
  server = start_server(db);
  {
    auto stub = test::stub_for(server.address);
    for (const auto& id : acknowledged) {
      v1::GetRequest get;
      get.set_id(id);
      get.set_include_features(true);
      v1::GetResponse got;
      const grpc::Status s = stub->Get(context().get(), get, &got);
      ASSERT_TRUE(s.ok()) << id << ": " << s.error_message();
      EXPECT_GT(got.record().features().extreme_size(), 0) << id;
    }
    v1::ListResponse list;
    ASSERT_TRUE(stub->List(context().get(), {}, &list).ok());
    EXPECT_EQ(static_cast<size_t>(list.total()), stored);
    v1::MatchRequest m;
    m.mutable_source()->set_id(*acknowledged.begin());
    m.mutable_target()->set_id(*acknowledged.rbegin());
    m.set_dense(true);
    v1::MatchResponse match;
    EXPECT_TRUE(stub->Match(context().get(), m, &match).ok());
  }
  ASSERT_EQ(kill(server.pid, SIGTERM), 0);
  EXPECT_EQ(wait_exit(server.pid, 30), 0);  // SIGTERM drains and exits cleanly
}

}  // namespace
}  // namespace srd
