// Match and Retrieve with inline meshes (features computed for the request, nothing stored),
// beside the same queries by stored id.

#include <gtest/gtest.h>

#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "server/server.hpp"
#include "tests/server_fixtures.hpp"

namespace srd {
namespace {

using test::context;

TEST(InlineQueries, MatchAndRetrieveAnInlineMeshLikeItsStoredCopy) {
  test::TempDir dir;
  server::Server server(test::quiet_options(dir.sub("db")));
  auto stub = test::stub_for(server.address());
  const Mesh rest = humanoid({.subdivisions = 2, .pose = {}}).mesh;
  const Mesh posed = humanoid({.subdivisions = 2, .pose = test::test_poses()[1]}).mesh;
  for (const auto& [id, mesh] : {std::pair{"rest", rest}, {"posed", posed}, {"sphere", icosphere(3)}}) {
    v1::IngestRequest r;
    r.set_id(id);
    *r.mutable_mesh() = test::mesh_message(mesh);
    v1::IngestResponse response;
    ASSERT_TRUE(stub->Ingest(context().get(), r, &response).ok());
  }

  // The same mesh inline, as PLY file bytes: the same correspondences as the stored copy.
  v1::MatchRequest by_id, inline_source;
  by_id.mutable_source()->set_id("rest");
  by_id.mutable_target()->set_id("posed");
  by_id.set_dense(true);
  inline_source = by_id;
  v1::MeshFile* file = inline_source.mutable_source()->mutable_mesh()->mutable_file();
  file->set_data(ply_bytes(rest));
  file->set_format(v1::MESH_FORMAT_PLY);
  v1::MatchResponse a, b;
  ASSERT_TRUE(stub->Match(context().get(), by_id, &a).ok());
  const grpc::Status s = stub->Match(context().get(), inline_source, &b);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(a.cost(), b.cost());
  test::expect_same_extremes(a, b);
  EXPECT_EQ(b.dense_size(), rest.num_vertices());

  // Retrieve with the posed mesh inline: the stored posed copy is its best answer (score 0).
  v1::RetrieveRequest retrieve;
  *retrieve.mutable_query()->mutable_mesh() = test::mesh_message(posed);
  retrieve.set_k(3);
  v1::RetrieveResponse r;
  ASSERT_TRUE(stub->Retrieve(context().get(), retrieve, &r).ok());
  EXPECT_EQ(r.considered(), 3);  // an inline query excludes nothing
  ASSERT_EQ(r.hits_size(), 3);
  EXPECT_EQ(r.hits(0).id(), "posed");
  EXPECT_EQ(r.hits(0).score(), 0.0);
  EXPECT_EQ(r.hits(1).id(), "rest");

  // Nothing was stored by the inline queries; a bad inline mesh is INVALID_ARGUMENT.
  v1::ListResponse list;
  ASSERT_TRUE(stub->List(context().get(), {}, &list).ok());
  EXPECT_EQ(list.total(), 3);
  file->set_data("ply\nformat ascii 1.0\nelement vertex 3\n");
  EXPECT_EQ(stub->Match(context().get(), inline_source, &b).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

}  // namespace
}  // namespace srd
