// Match and Retrieve with inline meshes (features computed for the request, nothing stored),
// beside the same queries by stored id.

#include <gtest/gtest.h>

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/mesh_io.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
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

  // Retrieve with the posed mesh inline: the stored posed copy is its best answer. It is the
  // query's exact copy: raw retrieval distance 0 and a match of SRD cost 0, distortion 0. Its
  // score is the collection re-rank's distance (docs/design.md §6.10, the default) over the three
  // stored shapes in raw order — what one server answers for any shape, and what the score and
  // prefilter_distance report.
  v1::RetrieveRequest retrieve;
  *retrieve.mutable_query()->mutable_mesh() = test::mesh_message(posed);
  retrieve.set_k(3);
  v1::RetrieveResponse r;
  ASSERT_TRUE(stub->Retrieve(context().get(), retrieve, &r).ok());
  EXPECT_EQ(r.considered(), 3);  // an inline query excludes nothing
  ASSERT_EQ(r.hits_size(), 3);
  EXPECT_EQ(r.hits(0).id(), "posed");
  EXPECT_EQ(r.hits(0).retrieval_distance(), 0.0);
  EXPECT_EQ(r.hits(0).srd_cost(), 0.0);
  EXPECT_EQ(r.hits(0).distortion(), 0.0);
  EXPECT_EQ(r.hits(1).id(), "rest");
  std::map<std::string, std::vector<float>> vectors = test::stored_vectors(*stub, {"rest", "posed", "sphere"});
  std::map<std::string, double> reranked;
  for (const auto& [d, id] : test::reranked_distances(vectors["posed"], vectors)) reranked[id] = d;
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(r.hits(i).prefilter_distance(), reranked.at(r.hits(i).id())) << i;
  EXPECT_EQ(r.hits(0).score(), r.hits(0).prefilter_distance());  // rerank_weight 0: the fused score is the distance
  for (const auto& h : r.hits()) EXPECT_DOUBLE_EQ(h.retrieval_distance(), retrieval_distance(vectors["posed"], vectors[h.id()]));

  // Nothing was stored by the inline queries; a bad inline mesh is INVALID_ARGUMENT.
  v1::ListResponse list;
  ASSERT_TRUE(stub->List(context().get(), {}, &list).ok());
  EXPECT_EQ(list.total(), 3);
  file->set_data("ply\nformat ascii 1.0\nelement vertex 3\n");
  EXPECT_EQ(stub->Match(context().get(), inline_source, &b).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

}  // namespace
}  // namespace srd
