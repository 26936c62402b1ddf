// A damaged store (issue 19): a copy of a real store with bytes flipped in one SST data block of
// the meshes or the features family, and a features record that does not parse. The shapes they
// hold answer DATA_LOSS; the server starts and keeps serving every other shape.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <rocksdb/db.h>

#include "core/error.hpp"
#include "core/shapes.hpp"
#include "server/server.hpp"
#include "tests/server_fixtures.hpp"

namespace srd {
namespace {

namespace fs = std::filesystem;
using test::context;

void ingest(v1::Srd::Stub& stub, const std::string& id, const Mesh& mesh) {
  v1::IngestRequest r;
  r.set_id(id);
  *r.mutable_mesh() = test::mesh_message(mesh);
  v1::IngestResponse response;
  const grpc::Status s = stub.Ingest(context().get(), r, &response);
  ASSERT_TRUE(s.ok()) << id << ": " << s.error_message();
}

grpc::Status match(v1::Srd::Stub& stub, const std::string& source, const std::string& target, bool dense) {
  v1::MatchRequest m;
  m.mutable_source()->set_id(source);
  m.mutable_target()->set_id(target);
  m.set_dense(dense);
  v1::MatchResponse response;
  return stub.Match(context().get(), m, &response);
}

grpc::Status get(v1::Srd::Stub& stub, const std::string& id) {
  v1::GetRequest g;
  g.set_id(id);
  g.set_include_features(true);
  v1::GetResponse response;
  return stub.Get(context().get(), g, &response);
}

// The SST files of column family `family` in the store at `db`, with their smallest keys.
std::vector<rocksdb::LiveFileMetaData> family_files(const std::string& db, const std::string& family) {
  std::vector<rocksdb::ColumnFamilyDescriptor> families = {
      {rocksdb::kDefaultColumnFamilyName, {}}, {"metadata", {}}, {"features", {}}, {"meshes", {}}, {"index", {}}};
  std::vector<rocksdb::ColumnFamilyHandle*> handles;
  rocksdb::DB* raw = nullptr;
  const rocksdb::Status s = rocksdb::DB::OpenForReadOnly({}, db, families, &handles, &raw);
  EXPECT_TRUE(s.ok()) << s.ToString();
  if (!s.ok()) return {};
  std::vector<rocksdb::LiveFileMetaData> all, out;
  raw->GetLiveFilesMetaData(&all);
  for (const auto& f : all)
    if (f.column_family_name == family) out.push_back(f);
  for (auto* h : handles) raw->DestroyColumnFamilyHandle(h);
  delete raw;
  return out;
}

// Writes an unparsable value for `id` straight into the features family.
void write_garbage_record(const std::string& db, const std::string& id) {
  std::vector<rocksdb::ColumnFamilyDescriptor> families = {
      {rocksdb::kDefaultColumnFamilyName, {}}, {"metadata", {}}, {"features", {}}, {"meshes", {}}, {"index", {}}};
  std::vector<rocksdb::ColumnFamilyHandle*> handles;
  rocksdb::DB* raw = nullptr;
  ASSERT_TRUE(rocksdb::DB::Open({}, db, families, &handles, &raw).ok());
  // Field 1 (summary), length-delimited, claiming 255 bytes of which none follow.
  ASSERT_TRUE(raw->Put({}, handles[2], id, std::string("\x0a\xff\x01", 3)).ok());
  ASSERT_TRUE(raw->Flush({}, handles[2]).ok());
  for (auto* h : handles) raw->DestroyColumnFamilyHandle(h);
  delete raw;
}

// The SST of `family` in `db` that holds alpha alone (each family's first flush).
std::string alpha_file(const std::string& db, const std::string& family) {
  for (const auto& f : family_files(db, family))
    if (f.smallestkey == "alpha" && f.largestkey == "alpha") return db + f.name;
  ADD_FAILURE() << "no " << family << " SST holding alpha alone";
  return {};
}

// Inverts 16 bytes at `offset` of `path` (inside its first data block).
void flip_bytes(const std::string& path, std::streamoff offset) {
  ASSERT_GT(fs::file_size(path), static_cast<uintmax_t>(offset) + 4096);
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  char bytes[16];
  f.seekg(offset);
  f.read(bytes, sizeof bytes);
  for (char& b : bytes) b = static_cast<char>(~b);
  f.seekp(offset);
  f.write(bytes, sizeof bytes);
}

TEST(StoreCorruption, DamagedShapesAnswerDataLossTheOthersServe) {
  test::TempDir dir;
  const std::string db = dir.sub("db");
  {  // one shape per open: each reopen flushes the recovered WAL into SSTs of its own
    server::Server server(test::quiet_options(db));
    ingest(*test::stub_for(server.address()), "alpha", icosphere(3));
  }
  {
    server::Server server(test::quiet_options(db));
    auto stub = test::stub_for(server.address());
    ingest(*stub, "beta", torus(40, 14, 1.0, 0.3));
    ingest(*stub, "gamma", humanoid({.subdivisions = 1, .pose = {}}).mesh);
  }
  { server::Server flush(test::quiet_options(db)); }

  const std::string copy = dir.sub("copy");
  fs::copy(db, copy, fs::copy_options::recursive);
  write_garbage_record(copy, "delta");
  // Flip 16 bytes inside the first data block of the meshes SST that holds only alpha.
  flip_bytes(alpha_file(copy, "meshes"), 1000);

  server::Server server(test::quiet_options(copy));  // starts: the damage is found on read
  auto stub = test::stub_for(server.address());
  const grpc::Status dense_alpha = match(*stub, "alpha", "beta", true);
  EXPECT_EQ(dense_alpha.error_code(), grpc::StatusCode::DATA_LOSS) << dense_alpha.error_message();
  EXPECT_NE(dense_alpha.error_message().find("store: read mesh of alpha: Corruption"), std::string::npos)
      << dense_alpha.error_message();
  std::printf("dense match of alpha: %s\n", dense_alpha.error_message().c_str());
  const grpc::Status garbage = get(*stub, "delta");
  EXPECT_EQ(garbage.error_code(), grpc::StatusCode::DATA_LOSS) << garbage.error_message();
  EXPECT_EQ(garbage.error_message(), "store: the stored features of delta does not parse");
  // Everything else serves: alpha's features (another SST), beta and gamma whole.
  EXPECT_TRUE(get(*stub, "alpha").ok());
  EXPECT_TRUE(get(*stub, "beta").ok());
  EXPECT_TRUE(match(*stub, "alpha", "beta", false).ok());
  const grpc::Status dense_others = match(*stub, "gamma", "beta", true);
  EXPECT_TRUE(dense_others.ok()) << dense_others.error_message();
  v1::ListResponse list;
  ASSERT_TRUE(stub->List(context().get(), {}, &list).ok());
  EXPECT_EQ(list.total(), 3);  // delta left out of the index
  // The damaged shape can be deleted and ingested again.
  v1::DeleteRequest del;
  del.set_id("delta");
  v1::DeleteResponse deleted;
  EXPECT_TRUE(stub->Delete(context().get(), del, &deleted).ok());
  EXPECT_EQ(get(*stub, "delta").error_code(), grpc::StatusCode::NOT_FOUND);

  // The original store is untouched.
  server::Server original(test::quiet_options(db));
  EXPECT_TRUE(match(*test::stub_for(original.address()), "alpha", "beta", true).ok());
}

// Start-up reads the index family alone (schema 2), so a damaged block of the features family
// no longer stops it: the shape it holds is listed, answers DATA_LOSS when its features are read
// (Get, Match), and is left out of Retrieve's candidates; every other shape serves.
TEST(StoreCorruption, DamagedFeaturesBlockAnswersDataLossTheOthersServe) {
  test::TempDir dir;
  const std::string db = dir.sub("db");
  {
    server::Server server(test::quiet_options(db));
    ingest(*test::stub_for(server.address()), "alpha", icosphere(3));
  }
  {
    server::Server server(test::quiet_options(db));
    auto stub = test::stub_for(server.address());
    ingest(*stub, "beta", torus(40, 14, 1.0, 0.3));
    ingest(*stub, "gamma", humanoid({.subdivisions = 1, .pose = {}}).mesh);
  }
  { server::Server flush(test::quiet_options(db)); }
  flip_bytes(alpha_file(db, "features"), 1000);

  server::Server server(test::quiet_options(db));
  auto stub = test::stub_for(server.address());
  const grpc::Status got = get(*stub, "alpha");
  EXPECT_EQ(got.error_code(), grpc::StatusCode::DATA_LOSS) << got.error_message();
  EXPECT_NE(got.error_message().find("store: read features of alpha: Corruption"), std::string::npos)
      << got.error_message();
  std::printf("get of alpha: %s\n", got.error_message().c_str());
  const grpc::Status matched = match(*stub, "alpha", "beta", false);
  EXPECT_EQ(matched.error_code(), grpc::StatusCode::DATA_LOSS) << matched.error_message();
  EXPECT_TRUE(get(*stub, "beta").ok());
  EXPECT_TRUE(match(*stub, "gamma", "beta", true).ok());
  v1::ListResponse list;
  ASSERT_TRUE(stub->List(context().get(), {}, &list).ok());
  EXPECT_EQ(list.total(), 3);  // alpha is listed: its index record is whole
  v1::RetrieveRequest retrieve;
  retrieve.mutable_query()->set_id("beta");
  retrieve.set_k(5);
  v1::RetrieveResponse retrieved;
  const grpc::Status r = stub->Retrieve(context().get(), retrieve, &retrieved);
  ASSERT_TRUE(r.ok()) << r.error_message();
  EXPECT_EQ(retrieved.considered(), 2);
  ASSERT_EQ(retrieved.hits_size(), 1);  // alpha left out of the rerank
  EXPECT_EQ(retrieved.hits(0).id(), "gamma");
}

}  // namespace
}  // namespace srd
