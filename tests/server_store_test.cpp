// ShapeStore on a temporary directory: records whole in the three shape families, removal of
// all, reopening, a store held by another opener, the migration of a schema-1 store (the layout
// the code before the index family wrote, made here with RocksDB directly). ShapeIndex: the HNSW
// prefilter against the exact scan, with deletes and replaces.

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>
#include <rocksdb/db.h>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/mesh_check.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/dense_distances.hpp"
#include "server/shape_index.hpp"
#include "server/shape_service.hpp"
#include "server/shape_store.hpp"
#include "tests/server_fixtures.hpp"

namespace srd {
namespace {

TEST(ShapeStore, PutGetRemoveAcrossBothFamiliesAndReopen) {
  test::TempDir dir;
  FeatureOptions options;
  options.dense_basis = 12;  // the ZoomOut basis travels with the dense data
  const FeatureParameters parameters = feature_parameters(options);
  const PreparedMesh prepared = prepare_mesh(icosphere(2));
  const ShapeFeatures features = compute_features(prepared, options);
  ASSERT_EQ(features.dense_basis.cols(), 12);
  v1::ShapeRecord record;
  record.mutable_summary()->set_id("s");
  *record.mutable_features() = server::to_proto(features);
  {
    server::ShapeStore store(dir.sub("db"), parameters);
    EXPECT_FALSE(store.previous_parameters().has_value());  // a new store
    EXPECT_FALSE(store.get("s").has_value());
    store.put(record, server::dense_to_proto(features, prepared.mesh));
    EXPECT_TRUE(store.contains("s"));
  }
  server::ShapeStore store(dir.sub("db"), parameters);
  ASSERT_TRUE(store.previous_parameters().has_value());
  EXPECT_TRUE(*store.previous_parameters() == parameters);
  const auto got = store.get("s");
  const auto dense = store.get_dense("s");
  ASSERT_TRUE(got && dense);
  ShapeFeatures back = server::from_proto(got->features());
  server::attach_dense(*dense, back);  // the ZoomOut basis (the distances: below)
  EXPECT_EQ(back.sparse, features.sparse);
  EXPECT_EQ(back.extreme, features.extreme);
  EXPECT_EQ(back.tuple_srds.histograms(), features.tuple_srds.histograms());
  ASSERT_FALSE(features.sparse_gradients.empty());
  EXPECT_EQ(back.sparse_gradients.num_sources, features.sparse_gradients.num_sources);
  EXPECT_EQ(back.sparse_gradients.normals, features.sparse_gradients.normals);
  EXPECT_EQ(back.sparse_gradients.gradients, features.sparse_gradients.gradients);
  EXPECT_EQ((back.embedding - features.embedding).cwiseAbs().maxCoeff(), 0.0);
  ASSERT_EQ(features.sparse_positions.rows(), static_cast<Eigen::Index>(features.sparse.size()));
  EXPECT_TRUE(back.sparse_positions == features.sparse_positions);
  // Schema 5: the sparse distances as their upper triangle in floats, the input ids delta-coded,
  // each decoded to the computed values bit for bit.
  const auto n = static_cast<int>(features.sparse.size());
  EXPECT_EQ(got->features().sparse_distances_size() + got->features().sparse_distances_upper_size(), 0);
  EXPECT_EQ(got->features().sparse_distances_upper_float_size(), n * (n - 1) / 2);
  EXPECT_TRUE(back.sparse_distances == features.sparse_distances);
  EXPECT_EQ(got->features().input_vertex_size(), 0);
  EXPECT_EQ(got->features().input_vertex_delta_size(), features.num_vertices);
  EXPECT_EQ(back.input_vertex, features.input_vertex);
  // Schema 4: the mesh and the sizes, not the dense distances; recomputed from the mesh, they are
  // the computed ones bit for bit.
  EXPECT_EQ(dense->vertex_sparse_distances_size(), 0);
  EXPECT_EQ(dense->rows(), features.num_vertices);
  EXPECT_EQ(dense->cols(), n);
  EXPECT_FALSE(back.has_dense_data());
  server::DenseDistances recompute(1);
  recompute.attach("s", *dense, back);
  EXPECT_TRUE(back.vertex_sparse_distances == features.vertex_sparse_distances);
  EXPECT_TRUE(server::stored_mesh(*dense, back).vertices == prepared.mesh.vertices);
  EXPECT_TRUE(server::stored_mesh(*dense, back).faces == prepared.mesh.faces);
  EXPECT_EQ(back.dense_basis, features.dense_basis);
  EXPECT_EQ(back.vertex_mass, features.vertex_mass);
  EXPECT_EQ(back.parameters.dense_basis, 12);
  // The index record: the summary and the descriptor of the features.
  EXPECT_EQ(store.index_ids(), std::vector<std::string>{"s"});
  int visited = 0;
  store.for_each_index([&](const v1::IndexRecord& index) {
    ++visited;
    EXPECT_EQ(index.summary().id(), "s");
    EXPECT_EQ(server::retrieval_vector_of(index), retrieval_vector(features));
    EXPECT_EQ(static_cast<int>(retrieval_vector(features).size()), retrieval_vector_size(parameters));
  });
  EXPECT_EQ(visited, 1);
  EXPECT_TRUE(store.remove("s"));
  EXPECT_FALSE(store.remove("s"));
  EXPECT_TRUE(store.feature_ids().empty());
  EXPECT_TRUE(store.mesh_ids().empty());
  EXPECT_TRUE(store.index_ids().empty());
}

// Runs `write(db, handles)` on the store at `path` opened raw with the default family and
// `families` (handles[1] is the first of them), then closes it: the tests' stores as older code
// wrote them, or changed by hand. `create`: a new store (and its families).
template <class Write>
void write_raw_store(const std::string& path, const std::vector<std::string>& families, Write write,
                     bool create = false) {
  rocksdb::DBOptions options;
  options.create_if_missing = options.create_missing_column_families = create;
  std::vector<rocksdb::ColumnFamilyDescriptor> descriptors = {{rocksdb::kDefaultColumnFamilyName, {}}};
  for (const std::string& f : families) descriptors.emplace_back(f, rocksdb::ColumnFamilyOptions{});
  std::vector<rocksdb::ColumnFamilyHandle*> handles;
  rocksdb::DB* db = nullptr;
  ASSERT_TRUE(rocksdb::DB::Open(options, path, descriptors, &handles, &db).ok());
  write(db, handles);
  for (auto* h : handles) ASSERT_TRUE(db->DestroyColumnFamilyHandle(h).ok());
  ASSERT_TRUE(db->Close().ok());
  delete db;
}
const std::vector<std::string> kSchemaOneFamilies = {"metadata", "features", "meshes"};
const std::vector<std::string> kFamilies = {"metadata", "features", "meshes", "index"};

// A store as the schema-1 code wrote it: four families (no index), schema_version "1", RocksDB's
// default options (Snappy), one ShapeRecord and DenseData per shape, plus one record that does
// not parse.
void write_schema1_store(const std::string& path, const FeatureParameters& parameters,
                         const std::vector<std::pair<v1::ShapeRecord, v1::DenseData>>& shapes) {
  write_raw_store(
      path, kSchemaOneFamilies,
      [&](rocksdb::DB* db, const std::vector<rocksdb::ColumnFamilyHandle*>& handles) {
        ASSERT_TRUE(db->Put({}, handles[1], "schema_version", "1").ok());
        ASSERT_TRUE(db->Put({}, handles[1], "feature_parameters", server::to_proto(parameters).SerializeAsString()).ok());
        for (const auto& [record, dense] : shapes) {
          ASSERT_TRUE(db->Put({}, handles[2], record.summary().id(), record.SerializeAsString()).ok());
          ASSERT_TRUE(db->Put({}, handles[3], record.summary().id(), dense.SerializeAsString()).ok());
        }
        ASSERT_TRUE(db->Put({}, handles[2], "zz-garbage", std::string("\x0a\xff\x01", 3)).ok());
      },
      /*create=*/true);
}

TEST(ShapeStore, SchemaOneStoreIsMigratedAndServesAsBefore) {
  test::TempDir dir;
  const FeatureOptions options;
  const FeatureParameters parameters = feature_parameters(options);
  std::vector<std::pair<v1::ShapeRecord, v1::DenseData>> shapes;
  std::vector<ShapeFeatures> computed;
  for (const auto& [id, mesh] : std::vector<std::pair<std::string, Mesh>>{
           {"human", humanoid({.subdivisions = 1, .pose = {}}).mesh}, {"torus", torus(40, 14, 1.0, 0.3)}}) {
    const PreparedMesh prepared = prepare_mesh(mesh);
    computed.push_back(compute_features(prepared, options));
    v1::ShapeRecord record;
    record.mutable_summary()->set_id(id);
    record.mutable_summary()->set_num_vertices(computed.back().num_vertices);
    *record.mutable_features() = server::to_proto(computed.back());
    shapes.emplace_back(record, server::dense_to_proto(computed.back(), prepared.mesh));
  }
  const std::string db = dir.sub("db");
  write_schema1_store(db, parameters, shapes);
  {
    server::ShapeStore store(db, parameters);
    EXPECT_EQ(store.opened_schema_version(), 1);
    EXPECT_EQ(store.migrated_records(), 2);  // the garbage record is left out
    EXPECT_EQ(store.index_ids(), (std::vector<std::string>{"human", "torus"}));
    EXPECT_EQ(store.feature_ids(), (std::vector<std::string>{"human", "torus", "zz-garbage"}));
    store.for_each_index([&](const v1::IndexRecord& index) {
      const int i = index.summary().id() == "human" ? 0 : 1;
      EXPECT_EQ(index.summary().num_vertices(), computed[i].num_vertices);
      EXPECT_EQ(server::retrieval_vector_of(index), retrieval_vector(computed[i]));
    });
    // The service over the migrated store: the records and the dense data as written.
    server::ServerOptions service_options;
    service_options.log_requests = false;
    server::ShapeService service(store, service_options);
    v1::ListResponse list;
    service.list({}, list);
    ASSERT_EQ(list.total(), 2);
    EXPECT_TRUE(list.shapes(0).parameters_match());
    v1::MatchRequest match;
    match.mutable_source()->set_id("human");
    match.mutable_target()->set_id("human");
    match.set_dense(true);
    v1::MatchResponse matched;
    service.match(match, matched);
    const MatchResult direct = Matcher(server::match_options_from_proto(match)).match(computed[0], computed[0]);
    EXPECT_EQ(matched.cost(), direct.cost);
    EXPECT_EQ(matched.dense_size(), computed[0].num_input_vertices);
    try {
      v1::GetRequest get;
      get.set_id("zz-garbage");
      v1::GetResponse got;
      service.get(get, got);
      ADD_FAILURE() << "a garbage record was read";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kDataLoss) << e.what();
    }
  }
  server::ShapeStore again(db, parameters);  // migrated once
  EXPECT_EQ(again.opened_schema_version(), server::ShapeStore::kSchemaVersion);
  EXPECT_EQ(again.migrated_records(), 0);
  EXPECT_EQ(again.index_ids().size(), 2u);
}

// The rest humanoid (subdivision 1) and its mirror as an ingest computes them: the features, the
// record (with dense data) and the dense data, not stored.
struct StoredShape {
  ShapeFeatures features;
  v1::ShapeRecord record;
  v1::DenseData dense;
};
std::vector<StoredShape> humanoid_and_mirror(const FeatureOptions& options) {
  std::vector<StoredShape> out;
  for (const auto& [id, mesh] : std::vector<std::pair<std::string, Mesh>>{
           {"human", humanoid({.subdivisions = 1, .pose = {}}).mesh},
           {"mirror", mirrored(humanoid({.subdivisions = 1, .pose = {}})).mesh}}) {
    const PreparedMesh prepared = prepare_mesh(mesh);
    StoredShape& shape = out.emplace_back();
    shape.features = compute_features(prepared, options);
    shape.record.mutable_summary()->set_id(id);
    shape.record.mutable_summary()->set_has_dense_data(true);
    *shape.record.mutable_features() = server::to_proto(shape.features);
    shape.dense = server::dense_to_proto(shape.features, prepared.mesh);
  }
  return out;
}

// The service's options without its request log, and a Match of the stored "human" against
// "mirror" (humanoid_and_mirror), chirality any.
server::ServerOptions quiet_service() {
  server::ServerOptions options;
  options.log_requests = false;
  return options;
}
v1::MatchRequest human_against_mirror() {
  v1::MatchRequest match;
  match.mutable_source()->set_id("human");
  match.mutable_target()->set_id("mirror");
  match.set_chirality(v1::CHIRALITY_ANY);
  return match;
}

// A features record of today's code in the encoding of an older schema: the input vertex ids plain
// (field 7), the sparse distances in double, whole (field 12) before schema 3, else their upper
// triangle (field 25), each nudged off the float grid by 2^-35 of itself, as the double geodesics
// the older code stored were; read at float precision, they are today's values again.
v1::ShapeFeatures older_encoding(const v1::ShapeFeatures& today, const ShapeFeatures& f, int schema) {
  v1::ShapeFeatures old = today;
  old.clear_input_vertex_delta();
  old.mutable_input_vertex()->Add(f.input_vertex.begin(), f.input_vertex.end());
  old.clear_sparse_distances_upper_float();
  const Eigen::MatrixXd& d = f.sparse_distances;
  auto nudged = [](double x) { return x + std::ldexp(x, -35); };
  for (Eigen::Index r = 0; r < d.rows(); ++r)
    for (Eigen::Index c = schema < 3 ? 0 : r + 1; c < d.cols(); ++c)
      schema < 3 ? old.add_sparse_distances(nudged(d(r, c))) : old.add_sparse_distances_upper(nudged(d(r, c)));
  return old;
}

// A store as the schema-2 or schema-4 code wrote it (older_encoding: the sparse distances in double,
// whole at 2, their upper triangle at 4; the input vertex ids plain): opened, every features record
// is rewritten in schema 5's encoding and nothing else in it changes, the index is rebuilt from
// what they read as, the family shrinks, and the records read as today's features: Get field for
// field, the retrieval vectors, Match as the direct match. Reopened, nothing is rewritten again.
class OlderSchemaStore : public testing::TestWithParam<int> {};

TEST_P(OlderSchemaStore, IsRewrittenInFloatsAndReadsAsTodaysFeatures) {
  const int schema = GetParam();
  test::TempDir dir;
  const FeatureOptions options;
  const FeatureParameters parameters = feature_parameters(options);
  const std::string db = dir.sub("db");
  std::vector<ShapeFeatures> computed;
  std::vector<v1::ShapeRecord> written;
  {
    server::ShapeStore store(db, parameters);
    for (const StoredShape& shape : humanoid_and_mirror(options)) {
      computed.push_back(shape.features);
      store.put(shape.record, shape.dense);
      written.push_back(shape.record);
    }
  }
  int64_t bytes_before = 0;
  write_raw_store(db, kFamilies, [&](rocksdb::DB* raw, const std::vector<rocksdb::ColumnFamilyHandle*>& handles) {
    for (size_t i = 0; i < written.size(); ++i) {
      v1::ShapeRecord old = written[i];
      *old.mutable_features() = older_encoding(written[i].features(), computed[i], schema);
      ASSERT_TRUE(raw->Put({}, handles[2], old.summary().id(), old.SerializeAsString()).ok());
      std::printf("%s: features record %zu bytes at schema %d, %zu at schema 5\n", old.summary().id().c_str(),
                  old.ByteSizeLong(), schema, written[i].ByteSizeLong());
      EXPECT_GT(old.ByteSizeLong(), written[i].ByteSizeLong() * 13 / 10);  // measured 1.46× at 4, 2.35× at 2
    }
    ASSERT_TRUE(raw->Put({}, handles[1], "schema_version", std::to_string(schema)).ok());
    ASSERT_TRUE(raw->Flush({}, handles[2]).ok());
    ASSERT_TRUE(raw->CompactRange({}, handles[2], nullptr, nullptr).ok());
    uint64_t sst = 0;
    ASSERT_TRUE(raw->GetIntProperty(handles[2], "rocksdb.total-sst-files-size", &sst));
    bytes_before = static_cast<int64_t>(sst);
  });
  {
    server::ShapeStore store(db, parameters);
    EXPECT_EQ(store.opened_schema_version(), schema);
    EXPECT_EQ(store.rewritten_records(), 2);
    EXPECT_EQ(store.migrated_records(), 2);
    const int64_t bytes_after = store.family_bytes("features");
    std::printf("features family: %lld bytes at schema %d, %lld after the rewrite\n",
                static_cast<long long>(bytes_before), schema, static_cast<long long>(bytes_after));
    EXPECT_LT(bytes_after, bytes_before);
    for (size_t i = 0; i < written.size(); ++i) {
      const auto got = store.get(written[i].summary().id());
      ASSERT_TRUE(got);
      // What schema 5 writes, field for field (the timings map serializes in no fixed order).
      EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(*got, written[i]));
      const ShapeFeatures back = server::from_proto(got->features());
      EXPECT_TRUE(back.sparse_distances == computed[i].sparse_distances);
      EXPECT_EQ(back.input_vertex, computed[i].input_vertex);
    }
    store.for_each_index([&](const v1::IndexRecord& index) {
      const int i = index.summary().id() == "human" ? 0 : 1;
      EXPECT_EQ(server::retrieval_vector_of(index), retrieval_vector(computed[i]));
    });
    server::ShapeService service(store, quiet_service());
    const v1::MatchRequest match = human_against_mirror();
    v1::MatchResponse matched;
    service.match(match, matched);
    const MatchResult direct = Matcher(server::match_options_from_proto(match)).match(computed[0], computed[1]);
    EXPECT_EQ(matched.cost(), direct.cost);
    EXPECT_EQ(matched.distortion(), direct.distortion);
    EXPECT_EQ(matched.mirrored(), direct.chosen_candidate().mirrored);
    EXPECT_EQ(matched.sparse_size(), static_cast<int>(direct.sparse.size()));
  }
  server::ShapeStore again(db, parameters);  // rewritten once
  EXPECT_EQ(again.opened_schema_version(), server::ShapeStore::kSchemaVersion);
  EXPECT_EQ(again.rewritten_records(), 0);
  EXPECT_EQ(again.migrated_records(), 0);
}

INSTANTIATE_TEST_SUITE_P(ShapeStore, OlderSchemaStore, testing::Values(2, 4),
                         [](const testing::TestParamInfo<int>& info) { return "Schema" + std::to_string(info.param); });

// A store whose index records hold an older retrieval vector (the 47 floats of index format
// ".../shape_dna+hks+geodesic_histogram/1", before the kernel spectrum and the HKS quantiles):
// opened, every index record is rebuilt from the features with today's retrieval_vector, once.
TEST(ShapeStore, OlderIndexFormatIsRebuiltAtOpen) {
  test::TempDir dir;
  const FeatureOptions options;
  const FeatureParameters parameters = feature_parameters(options);
  const std::string db = dir.sub("db");
  std::vector<ShapeFeatures> computed;
  std::vector<std::string> ids;
  {
    server::ShapeStore store(db, parameters);
    for (const StoredShape& shape : humanoid_and_mirror(options)) {
      computed.push_back(shape.features);
      ids.push_back(shape.record.summary().id());
      store.put(shape.record, shape.dense);
    }
  }
  write_raw_store(db, kFamilies, [&](rocksdb::DB* raw, const std::vector<rocksdb::ColumnFamilyHandle*>& handles) {
    for (const std::string& id : ids) {
      std::string value;
      ASSERT_TRUE(raw->Get({}, handles[4], id, &value).ok());
      v1::IndexRecord index;
      ASSERT_TRUE(index.ParseFromString(value));
      ASSERT_EQ(index.retrieval_vector_size(), retrieval_vector_size(parameters));
      index.mutable_retrieval_vector()->Truncate(19 + 12 + kGeodesicHistogramBins);  // the old size
      ASSERT_TRUE(raw->Put({}, handles[4], id, index.SerializeAsString()).ok());
    }
    ASSERT_TRUE(raw->Put({}, handles[1], "index_format", "retrieval_vector/shape_dna+hks+geodesic_histogram/1").ok());
  });
  {
    server::ShapeStore store(db, parameters);
    EXPECT_EQ(store.opened_schema_version(), server::ShapeStore::kSchemaVersion);
    EXPECT_EQ(store.migrated_records(), 2);
    int seen = 0;
    store.for_each_index([&](const v1::IndexRecord& index) {
      const size_t i = std::find(ids.begin(), ids.end(), index.summary().id()) - ids.begin();
      ASSERT_LT(i, ids.size());
      EXPECT_EQ(server::retrieval_vector_of(index), retrieval_vector(computed[i]));
      ++seen;
    });
    EXPECT_EQ(seen, 2);
  }
  server::ShapeStore again(db, parameters);  // rebuilt once
  EXPECT_EQ(again.migrated_records(), 0);
}

// Sets a store's schema_version by hand (the families as ShapeStore opens them).
void set_schema_version(const std::string& db, const std::string& version) {
  write_raw_store(db, kFamilies, [&](rocksdb::DB* raw, const std::vector<rocksdb::ColumnFamilyHandle*>& handles) {
    ASSERT_TRUE(raw->Put({}, handles[1], "schema_version", version).ok());
  });
}

// A store as the schema-3 code wrote it (each meshes record with the V × n dense distances,
// version 3): opened, the distances are dropped from every record and nothing else in it changes,
// the family shrinks, and a dense Match through the service — its distances recomputed from the
// stored mesh — is the direct match of the computed features, every vertex of the dense map.
TEST(ShapeStore, SchemaThreeStoreDropsTheDenseDistancesAndDenseMatchesAsBefore) {
  test::TempDir dir;
  const FeatureOptions options;
  const FeatureParameters parameters = feature_parameters(options);
  const std::string db = dir.sub("db");
  std::vector<ShapeFeatures> computed;
  std::vector<v1::DenseData> written;  // schema 3's values
  int64_t bytes_before = 0;
  {
    server::ShapeStore store(db, parameters);
    for (StoredShape& shape : humanoid_and_mirror(options)) {
      computed.push_back(shape.features);
      server::put_dense_distances(shape.features, shape.dense);
      store.put(shape.record, shape.dense);
      written.push_back(shape.dense);
    }
    store.compact();
    bytes_before = store.family_bytes("meshes");
  }
  set_schema_version(db, "3");
  server::ShapeStore store(db, parameters);
  EXPECT_EQ(store.opened_schema_version(), 3);
  EXPECT_EQ(store.dropped_dense_records(), 2);
  EXPECT_EQ(store.rewritten_records(), 0);  // written by today's code: already schema 5's encoding
  EXPECT_EQ(store.migrated_records(), 2);   // the index records rebuilt (every migration to 5 does)
  const int64_t bytes_after = store.family_bytes("meshes");
  std::printf("meshes family: %lld bytes at schema 3, %lld after the drop\n", static_cast<long long>(bytes_before),
              static_cast<long long>(bytes_after));
  EXPECT_LT(bytes_after, bytes_before / 2);
  const std::vector<std::string> ids = {"human", "mirror"};
  for (size_t i = 0; i < ids.size(); ++i) {
    const auto got = store.get_dense(ids[i]);
    ASSERT_TRUE(got);
    EXPECT_EQ(got->vertex_sparse_distances_size(), 0);
    v1::DenseData expected = written[i];
    expected.clear_vertex_sparse_distances();
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(*got, expected));
  }
  server::ShapeService service(store, quiet_service());
  v1::MatchRequest match = human_against_mirror();
  match.set_dense(true);
  const MatchResult direct = Matcher(server::match_options_from_proto(match)).match(computed[0], computed[1]);
  const std::vector<int> direct_dense = input_vertex_dense_map(computed[0], computed[1], direct.dense);
  for (int round = 0; round < 2; ++round) {  // recomputed, then from the cache
    v1::MatchResponse matched;
    service.match(match, matched);
    EXPECT_EQ(matched.cost(), direct.cost);
    EXPECT_EQ(matched.distortion(), direct.distortion);
    EXPECT_EQ(matched.mirrored(), direct.chosen_candidate().mirrored);
    EXPECT_EQ(std::vector<int>(matched.dense().begin(), matched.dense().end()), direct_dense) << "round " << round;
  }
  EXPECT_EQ(service.dense_distances().recomputed(), 2);
  EXPECT_EQ(service.dense_distances().hits(), 2);
  // A value that still holds the distances (imported from a schema-3 server) is read as it is.
  server::DenseDistances uncached(0);
  ShapeFeatures imported = server::from_proto(store.get("human")->features());
  uncached.attach("human", written[0], imported);
  EXPECT_EQ(uncached.recomputed(), 0);
  EXPECT_TRUE(imported.vertex_sparse_distances == computed[0].vertex_sparse_distances);
}

// The cache of recomputed distances answers only the very mesh and sparse ids it computed from:
// a replaced shape (another mesh under the id) recomputes; the least recently used goes first.
TEST(DenseDistances, CacheAnswersOnlyTheSameMeshAndKeepsTheLastUsed) {
  std::vector<ShapeFeatures> features;
  std::vector<v1::DenseData> dense;
  for (const Mesh& mesh : {icosphere(2), torus(24, 10, 1.0, 0.3), icosphere(3)}) {
    const PreparedMesh prepared = prepare_mesh(mesh);
    features.push_back(compute_features(prepared));
    dense.push_back(server::dense_to_proto(features.back(), prepared.mesh));
  }
  server::DenseDistances cache(2);
  auto attach = [&](const std::string& id, int i) {
    ShapeFeatures f = server::from_proto(server::to_proto(features[i]));
    cache.attach(id, dense[i], f);
    EXPECT_TRUE(f.vertex_sparse_distances == features[i].vertex_sparse_distances) << id << " " << i;
  };
  attach("a", 0);
  attach("a", 0);
  EXPECT_EQ(cache.recomputed(), 1);
  EXPECT_EQ(cache.hits(), 1);
  attach("a", 1);  // replaced by another mesh
  EXPECT_EQ(cache.recomputed(), 2);
  attach("b", 2);
  attach("a", 1);
  EXPECT_EQ(cache.hits(), 2);
  attach("c", 0);  // evicts b, the least recently used
  attach("b", 2);
  EXPECT_EQ(cache.recomputed(), 5);
  EXPECT_THROW(server::DenseDistances(-1), Error);
  v1::DenseData truncated = dense[0];
  truncated.mutable_mesh()->mutable_faces()->RemoveLast();
  ShapeFeatures f = server::from_proto(server::to_proto(features[0]));
  try {
    cache.attach("a", truncated, f);
    ADD_FAILURE() << "a truncated mesh was used";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInternal) << e.what();
  }
}

TEST(ShapeStore, NewerSchemaVersionIsFailedPrecondition) {
  test::TempDir dir;
  const FeatureParameters parameters = feature_parameters(FeatureOptions{});
  write_schema1_store(dir.sub("db"), parameters, {});
  write_raw_store(dir.sub("db"), kSchemaOneFamilies,  // made newer by hand
                  [](rocksdb::DB* db, const std::vector<rocksdb::ColumnFamilyHandle*>& handles) {
                    ASSERT_TRUE(db->Put({}, handles[1], "schema_version", "6").ok());
                  });
  try {
    server::ShapeStore store(dir.sub("db"), parameters);
    FAIL() << "a newer schema was opened";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kFailedPrecondition);
    EXPECT_NE(std::string(e.what()).find("schema version 6"), std::string::npos) << e.what();
  }
}

// Index records with random descriptors of the default parameters' sizes: HKS slots decreasing
// in [0, 1), SRD means a histogram summing to 3 (as the tuple SRDs' three histograms do).
v1::IndexRecord random_record(const std::string& id, const FeatureParameters& p, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  ShapeFeatures f;
  f.parameters = p;
  v1::IndexRecord r;
  r.mutable_summary()->set_id(id);
  *r.mutable_parameters() = server::to_proto(p);
  for (int i = 0; i < retrieval_vector_size(p); ++i) r.add_retrieval_vector(static_cast<float>(u(rng) * u(rng)));
  return r;
}

std::vector<std::string> ids_of(const server::ShapeIndex::Prefiltered& p) {
  std::vector<std::string> out;
  for (const auto& [entry, distance] : p.candidates) out.push_back(entry->summary.id());
  return out;
}

// The fraction of the exact scan's candidates the graph's answer holds, over `queries`.
double recall(const server::ShapeIndex& index, const std::vector<std::vector<float>>& queries, int count) {
  int found = 0, wanted = 0;
  for (const std::vector<float>& q : queries) {
    const auto exact = index.prefilter(q, "", count, true);
    const auto approximate = index.prefilter(q, "", count);
    EXPECT_TRUE(approximate.approximate);
    EXPECT_EQ(approximate.considered, exact.considered);
    const std::vector<std::string> a = ids_of(approximate), e = ids_of(exact);
    const std::set<std::string> got(a.begin(), a.end());
    for (const std::string& id : e) found += static_cast<int>(got.count(id));
    wanted += static_cast<int>(e.size());
    // What both hold is ranked alike, with the same (exact) distances.
    for (size_t i = 0; i < std::min(a.size(), e.size()) && a[i] == e[i]; ++i)
      EXPECT_EQ(approximate.candidates[i].second, exact.candidates[i].second);
  }
  return static_cast<double>(found) / wanted;
}

TEST(ShapeIndex, GraphCandidatesMatchTheExactScanThroughDeletesAndReplaces) {
  const FeatureParameters p = feature_parameters(FeatureOptions{});
  server::IndexOptions options;
  options.ann_threshold = 500;
  server::ShapeIndex index(p, options);
  std::mt19937 rng(17);
  std::vector<server::EntryPtr> entries;
  for (int i = 0; i < 2000; ++i) entries.push_back(index.make_entry(random_record("s" + std::to_string(i), p, rng)));
  index.put_all(entries);
  ASSERT_TRUE(index.ann_active());
  std::vector<std::vector<float>> queries;
  for (int i = 0; i < 40; ++i) queries.push_back(server::retrieval_vector_of(random_record("q", p, rng)));
  const double r = recall(index, queries, 40);
  std::printf("recall of 40 candidates among 2000: %.4f\n", r);
  EXPECT_GE(r, 0.99);
  // A stored shape as the query is left out of its own candidates.
  const auto self = index.prefilter(entries[5]->descriptor, "s5", 10);
  EXPECT_EQ(self.considered, 1999);
  for (const std::string& id : ids_of(self)) EXPECT_NE(id, "s5");

  // Delete 500, replace 300 with new descriptors (one of them onto a query), add 300.
  for (int i = 0; i < 500; ++i) index.erase("s" + std::to_string(i));
  for (int i = 1000; i < 1300; ++i) index.put(index.make_entry(random_record("s" + std::to_string(i), p, rng)));
  v1::IndexRecord near = random_record("s1100", p, rng);
  near.clear_retrieval_vector();
  for (float x : queries[0]) near.add_retrieval_vector(x);
  index.put(index.make_entry(near));
  for (int i = 2000; i < 2300; ++i) index.put(index.make_entry(random_record("s" + std::to_string(i), p, rng)));
  EXPECT_EQ(index.size(), 1800);
  const double after = recall(index, queries, 40);
  std::printf("after deletes and replaces: %.4f\n", after);
  EXPECT_GE(after, 0.99);
  const auto first = index.prefilter(queries[0], "", 40);
  ASSERT_FALSE(first.candidates.empty());
  EXPECT_EQ(first.candidates[0].first->summary.id(), "s1100");  // the replaced vector is found
  EXPECT_EQ(first.candidates[0].second, 0.0);
  for (const std::string& id : ids_of(first)) EXPECT_GE(std::stoi(id.substr(1)), 500) << id << " was deleted";
  EXPECT_EQ(first.considered, 1800);
}

// The store, 1,500 random index records and 30 queries of SavedGraphIsReloadedAndStays... below.
struct SavedGraph {
  using Graph = server::ShapeIndex::LoadReport::Graph;
  test::TempDir dir;
  FeatureParameters p = feature_parameters(FeatureOptions{});
  server::ShapeStore store{dir.sub("db"), p};
  server::IndexOptions options = [] {
    server::IndexOptions o;
    o.ann_threshold = 500;
    return o;
  }();
  std::mt19937 rng{23};
  std::vector<v1::IndexRecord> records;
  std::vector<std::vector<float>> queries;
  SavedGraph() {
    for (int i = 0; i < 1500; ++i) records.push_back(random_record("s" + std::to_string(i), p, rng));
    for (int i = 0; i < 30; ++i) queries.push_back(server::retrieval_vector_of(random_record("q", p, rng)));
  }
  // `index` loaded from the records and the store's saved graph.
  server::ShapeIndex::LoadReport load(server::ShapeIndex& index) {
    std::vector<server::EntryPtr> entries;
    for (const auto& r : records) entries.push_back(index.make_entry(r));
    return index.load(entries, store);
  }
  // The graph's candidates equal the exact scan's, id for id and distance for distance.
  void expect_exact(const server::ShapeIndex& index, const char* when) const {
    for (const auto& q : queries) {
      const auto approximate = index.prefilter(q, "", 10), exact = index.prefilter(q, "", 10, true);
      EXPECT_TRUE(approximate.approximate) << when;
      EXPECT_EQ(ids_of(approximate), ids_of(exact)) << when;
      EXPECT_EQ(approximate.considered, exact.considered) << when;
    }
  }
};

// A damaged file (SHA-256), other graph options, a truncated hnswlib file (DATA_LOSS) and a
// missing file: each rebuilt with its reason; below the threshold no graph is read.
void expect_damaged_graphs_rebuilt(SavedGraph& g) {
  using Graph = SavedGraph::Graph;
  {  // Damaged: one byte of the file inverted (setting it to a constant could leave it unchanged).
    std::fstream f(g.store.ann_graph_path(), std::ios::in | std::ios::out | std::ios::binary);
    char byte = 0;
    f.seekg(1000);
    ASSERT_TRUE(f.get(byte));
    f.seekp(1000);
    f.put(static_cast<char>(~byte));
  }
  {
    server::ShapeIndex index(g.p, g.options);
    const auto report = g.load(index);
    EXPECT_EQ(report.graph, Graph::kBuilt);
    EXPECT_NE(report.why_built.find("SHA-256"), std::string::npos) << report.why_built;
    g.expect_exact(index, "rebuilt after damage");
  }
  {  // Other graph options: stale, rebuilt (and saved with them).
    server::IndexOptions other = g.options;
    other.ann.m = 8;
    server::ShapeIndex index(g.p, other);
    const auto report = g.load(index);
    EXPECT_EQ(report.graph, Graph::kBuilt);
    EXPECT_NE(report.why_built.find("graph options"), std::string::npos) << report.why_built;
  }
  {  // hnswlib's file truncated: AnnIndex::load refuses it as DATA_LOSS (before any digest).
    const std::string cut = g.dir.sub("cut.hnsw");
    std::filesystem::copy_file(g.store.ann_graph_path(), cut);
    std::filesystem::resize_file(cut, std::filesystem::file_size(cut) - 100);
    try {
      server::AnnIndex::load(cut, server::prefilter_dimensions(g.p), server::AnnOptions{.m = 8}, 2000);
      ADD_FAILURE() << "a truncated graph was loaded";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kDataLoss) << e.what();
    }
  }
  // Missing: rebuilt.
  std::filesystem::remove(g.store.ann_graph_path());
  server::ShapeIndex index(g.p, g.options);
  const auto report = g.load(index);
  EXPECT_EQ(report.graph, Graph::kBuilt);
  EXPECT_EQ(report.why_built, "its file is missing");
  // Below the threshold: no graph, none read.
  server::IndexOptions high = g.options;
  high.ann_threshold = 100000;
  server::ShapeIndex small(g.p, high);
  EXPECT_EQ(g.load(small).graph, Graph::kNone);
  EXPECT_FALSE(small.ann_active());
}

// The saved graph (ShapeIndex::load): built and saved at the first start, loaded at the next,
// reconciled with index records changed after the save (deletes, replaces, adds: a crash that
// lost the shutdown's save), and rebuilt when its file is damaged, missing or of other options.
TEST(ShapeIndex, SavedGraphIsReloadedAndStaysExactThroughDeletesAndReplaces) {
  using Graph = SavedGraph::Graph;
  SavedGraph g;

  std::vector<std::vector<std::string>> first_answers;
  {
    server::ShapeIndex index(g.p, g.options);
    const auto report = g.load(index);
    EXPECT_EQ(report.graph, Graph::kBuilt);
    EXPECT_EQ(report.why_built, "none is saved");
    EXPECT_FALSE(index.save_graph(g.store));  // saved when built: nothing changed since
    for (const auto& q : g.queries) first_answers.push_back(ids_of(index.prefilter(q, "", 40)));
  }
  {
    server::ShapeIndex index(g.p, g.options);
    const auto report = g.load(index);
    ASSERT_EQ(report.graph, Graph::kLoaded) << report.why_built;
    EXPECT_EQ(report.reconciled, 0);
    for (size_t i = 0; i < g.queries.size(); ++i)
      EXPECT_EQ(ids_of(index.prefilter(g.queries[i], "", 40)), first_answers[i]);
  }
  // After the save: 300 deleted, 200 replaced (one onto a query), 200 added, as the index family
  // holds them after a crash that lost the shutdown's save.
  g.records.erase(g.records.begin(), g.records.begin() + 300);  // s0..s299
  for (size_t i = 0; i < 200; ++i) g.records[i] = random_record(g.records[i].summary().id(), g.p, g.rng);
  g.records[5].clear_retrieval_vector();
  for (float x : g.queries[0]) g.records[5].add_retrieval_vector(x);
  for (int i = 1500; i < 1700; ++i) g.records.push_back(random_record("s" + std::to_string(i), g.p, g.rng));
  {
    server::ShapeIndex index(g.p, g.options);
    const auto report = g.load(index);
    ASSERT_EQ(report.graph, Graph::kLoaded) << report.why_built;
    EXPECT_EQ(report.reconciled, 700);
    EXPECT_EQ(index.size(), 1400);
    g.expect_exact(index, "reloaded after deletes, replaces and adds");
    const auto first = index.prefilter(g.queries[0], "", 40);
    ASSERT_FALSE(first.candidates.empty());
    EXPECT_EQ(first.candidates[0].first->summary.id(), g.records[5].summary().id());
    EXPECT_EQ(first.candidates[0].second, 0.0);
    for (const std::string& id : ids_of(first)) EXPECT_GE(std::stoi(id.substr(1)), 300) << id << " was deleted";
    // Changes while serving are saved at shutdown.
    index.erase(g.records[10].summary().id());
    g.records.erase(g.records.begin() + 10);
    EXPECT_TRUE(index.save_graph(g.store));
  }
  {
    server::ShapeIndex index(g.p, g.options);
    const auto report = g.load(index);
    ASSERT_EQ(report.graph, Graph::kLoaded) << report.why_built;
    EXPECT_EQ(report.reconciled, 0);
    g.expect_exact(index, "reloaded after the shutdown's save");
  }
  expect_damaged_graphs_rebuilt(g);
}

TEST(ShapeStore, SecondOpenOfAHeldStoreIsFailedPrecondition) {
  test::TempDir dir;
  const FeatureParameters parameters = feature_parameters(FeatureOptions{});
  server::ShapeStore first(dir.sub("db"), parameters);
  try {
    server::ShapeStore second(dir.sub("db"), parameters);
    FAIL() << "a held store opened twice";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kFailedPrecondition) << e.what();
  }
}

// A MatchRequest carries every matcher option it maps; unset fields keep MatchOptions' defaults.
TEST(Convert, MatchOptionsRoundTripThroughTheRequest) {
  // Every field the request maps.
  auto expect_same = [](const MatchOptions& got, const MatchOptions& want) {
    EXPECT_EQ(got.method, want.method);
    EXPECT_EQ(got.metric, want.metric);
    EXPECT_EQ(got.chirality, want.chirality);
    EXPECT_EQ(got.dense, want.dense);
    EXPECT_EQ(got.one_to_one_sparse, want.one_to_one_sparse);
    EXPECT_EQ(got.orient_embedding, want.orient_embedding);
    EXPECT_EQ(got.zoomout, want.zoomout);
    EXPECT_EQ(got.orient_zoomout, want.orient_zoomout);
  };
  expect_same(server::match_options_from_proto(v1::MatchRequest{}), MatchOptions{});

  // Every field away from its default, and back.
  MatchOptions o;
  o.method = MatchMethod::kExhaustive;
  o.metric = SrdMetric::kL1;
  o.chirality = Chirality::kAny;
  o.dense = true;
  o.one_to_one_sparse = true;
  o.orient_embedding = false;
  o.zoomout = false;
  o.orient_zoomout = false;
  v1::MatchRequest request;
  server::set_match_options(o, request);
  expect_same(server::match_options_from_proto(request), o);
  for (MatchMethod method : {MatchMethod::kPaper, MatchMethod::kPartial}) {
    o.method = method;
    server::set_match_options(o, request);
    EXPECT_EQ(server::match_options_from_proto(request).method, method);
  }
  for (SrdMetric metric : {SrdMetric::kL2, SrdMetric::kChiSquared}) {
    o.metric = metric;
    server::set_match_options(o, request);
    EXPECT_EQ(server::match_options_from_proto(request).metric, metric);
  }

  // Values this build does not know (a newer client) are refused, not guessed.
  request.set_metric(static_cast<v1::SrdMetric>(17));
  try {
    server::match_options_from_proto(request);
    ADD_FAILURE() << "an unknown metric was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("metric 17"), std::string::npos) << e.what();
  }
  request.set_metric(v1::SRD_METRIC_DEFAULT);
  request.set_chirality(static_cast<v1::Chirality>(9));
  EXPECT_THROW(server::match_options_from_proto(request), Error);
  request.set_chirality(v1::CHIRALITY_SAME);
  request.set_method(static_cast<v1::MatchMethod>(8));
  EXPECT_THROW(server::match_options_from_proto(request), Error);
  // No method given: the paper's sign search.
  EXPECT_EQ(server::match_options_from_proto(v1::MatchRequest{}).method, MatchMethod::kPaper);
}

// FeatureParameters carries every feature-changing option. A store written before fields 11-16
// of the proto message existed has records without them: they read as the options' defaults (what
// those records were computed with), so such a record still matches a default server.
TEST(Convert, FeatureParametersWithoutTheLaterFieldsReadAsTheDefaults) {
  const FeatureParameters defaults = feature_parameters(FeatureOptions{});
  v1::FeatureParameters old;  // what the code before fields 11-16 wrote for the defaults
  old.set_bins(defaults.bins);
  old.set_gradient_threshold(defaults.gradient_threshold);
  old.set_hks_time_factor(defaults.hks_time_factor);
  old.set_num_eigenpairs(defaults.num_eigenpairs);
  old.set_target_sparse_points(defaults.target_sparse_points);
  old.set_max_extreme_points(defaults.max_extreme_points);
  old.set_embedding_dimensions(defaults.embedding_dimensions);
  old.set_soft_bins(defaults.soft_bins);
  old.set_dense_basis(defaults.dense_basis);
  old.set_gradient_weight(defaults.gradient_weight);
  EXPECT_FALSE(old.has_extreme_neighbours());
  EXPECT_TRUE(server::from_proto(old) == defaults);
  // Through bytes, as the store holds it: parameters_match is this comparison (server.cpp).
  v1::FeatureParameters parsed;
  ASSERT_TRUE(parsed.ParseFromString(old.SerializeAsString()));
  EXPECT_TRUE(server::from_proto(parsed) == defaults);

  // Every field round-trips, and each of the options that used to be left out tells two
  // parameter sets apart.
  FeatureOptions other;
  other.sampling.extreme_neighbours = 6;
  other.embedding.sigma = 0.3;
  other.spectrum.shift = -0.1;
  other.spectrum.guard_eigenpairs = 15;
  other.spectrum.ncv = 80;
  other.spectrum.tolerance = 1e-8;
  const FeatureParameters p = feature_parameters(other);
  EXPECT_TRUE(server::from_proto(server::to_proto(p)) == p);
  EXPECT_FALSE(p == defaults);
  for (auto change : std::initializer_list<void (*)(FeatureOptions&)>{
           [](FeatureOptions& o) { o.sampling.extreme_neighbours = 6; },
           [](FeatureOptions& o) { o.embedding.sigma = 0.3; },
           [](FeatureOptions& o) { o.spectrum.shift = -0.1; },
           [](FeatureOptions& o) { o.spectrum.guard_eigenpairs = 15; },
           [](FeatureOptions& o) { o.spectrum.ncv = 80; },
           [](FeatureOptions& o) { o.spectrum.tolerance = 1e-8; }}) {
    FeatureOptions o;
    change(o);
    EXPECT_FALSE(feature_parameters(o) == defaults);
    EXPECT_FALSE(server::from_proto(server::to_proto(feature_parameters(o))) == defaults);
  }
  // Options that do not change the numbers do not: the dense data alone, the iteration limit.
  FeatureOptions same;
  same.spectrum.max_iterations = 5000;
  same.dense_data = false;
  EXPECT_TRUE(feature_parameters(same) == defaults);
}

}  // namespace
}  // namespace srd
