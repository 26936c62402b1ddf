#include "server/shape_store.hpp"

#include <cstdio>

#include <rocksdb/db.h>
#include <rocksdb/options.h>
#include <rocksdb/write_batch.h>

#include "core/error.hpp"
#include "server/convert.hpp"
#include "server/status.hpp"

namespace srd::server {
namespace {

constexpr const char* kSchemaKey = "schema_version";
constexpr const char* kParametersKey = "feature_parameters";

rocksdb::WriteOptions synced() {
  rocksdb::WriteOptions options;
  options.sync = true;        // acknowledged shapes survive power loss, not only a process crash
  options.disableWAL = false;
  return options;
}

// Every read verifies the checksums of the blocks it touches (RocksDB's default, stated here
// because the DATA_LOSS answers depend on it).
rocksdb::ReadOptions verified() {
  rocksdb::ReadOptions options;
  options.verify_checksums = true;
  return options;
}

// A stored value that does not parse was damaged after its checksum was taken (or written by
// something else): kDataLoss, like a checksum mismatch.
template <class Message>
Message parse(const std::string& bytes, const std::string& what) {
  Message m;
  if (!m.ParseFromString(bytes)) throw Error(ErrorKind::kDataLoss, "store: the stored " + what + " does not parse");
  return m;
}

// The message stored under `id` in `family`, or nothing when absent.
template <class Message>
std::optional<Message> read(rocksdb::DB& db, rocksdb::ColumnFamilyHandle* family, const std::string& id,
                            const std::string& what) {
  std::string value;
  const rocksdb::Status s = db.Get(verified(), family, id, &value);
  if (s.IsNotFound()) return std::nullopt;
  check(s, "read " + what);
  return parse<Message>(value, what);
}

}  // namespace

ShapeStore::ShapeStore(const std::string& path, const FeatureParameters& parameters) : parameters_(parameters) {
  rocksdb::DBOptions options;
  options.create_if_missing = true;
  options.create_missing_column_families = true;
  options.paranoid_checks = true;
  std::vector<rocksdb::ColumnFamilyDescriptor> families = {
      {rocksdb::kDefaultColumnFamilyName, {}}, {"metadata", {}}, {"features", {}}, {"meshes", {}}};
  std::vector<rocksdb::ColumnFamilyHandle*> handles;
  rocksdb::DB* db = nullptr;
  check(rocksdb::DB::Open(options, path, families, &handles, &db), "open " + path);
  db_.reset(db);
  default_ = handles[0], metadata_ = handles[1], features_ = handles[2], meshes_ = handles[3];

  try {  // the metadata: on any failure close what was opened, then report
    std::string value;
    const rocksdb::Status schema = db_->Get({}, metadata_, kSchemaKey, &value);
    if (!schema.IsNotFound()) {
      check(schema, "read schema version");
      if (value != std::to_string(kSchemaVersion)) {
        const std::string found = value;
        throw Error(ErrorKind::kFailedPrecondition, "store " + path + " has schema version " + found +
                                                        ", this server writes " + std::to_string(kSchemaVersion));
      }
      const rocksdb::Status p = db_->Get({}, metadata_, kParametersKey, &value);
      check(p, "read feature parameters");
      previous_parameters_ = from_proto(parse<v1::FeatureParameters>(value, "feature parameters"));
    }
    rocksdb::WriteBatch batch;
    check(batch.Put(metadata_, kSchemaKey, std::to_string(kSchemaVersion)), "batch schema version");
    check(batch.Put(metadata_, kParametersKey, to_proto(parameters).SerializeAsString()), "batch parameters");
    check(db_->Write(synced(), &batch), "write metadata");
  } catch (...) {
    close();
    throw;
  }
}

void ShapeStore::close() noexcept {
  if (!db_) return;
  // A destructor cannot throw: a failed close is reported, and loses nothing already synced.
  for (auto* h : {default_, metadata_, features_, meshes_}) {
    const rocksdb::Status s = db_->DestroyColumnFamilyHandle(h);
    if (!s.ok()) std::fprintf(stderr, "srd store: closing a column family: %s\n", s.ToString().c_str());
  }
  const rocksdb::Status s = db_->Close();
  if (!s.ok()) std::fprintf(stderr, "srd store: close: %s\n", s.ToString().c_str());
  db_.reset();
}

ShapeStore::~ShapeStore() { close(); }

void ShapeStore::put(const v1::ShapeRecord& record, const v1::DenseData& dense) {
  const std::string& id = record.summary().id();
  rocksdb::WriteBatch batch;
  check(batch.Put(features_, id, record.SerializeAsString()), "batch features of " + id);
  check(batch.Put(meshes_, id, dense.SerializeAsString()), "batch mesh of " + id);
  check(db_->Write(synced(), &batch), "write " + id);
}

std::optional<v1::ShapeRecord> ShapeStore::get(const std::string& id) const {
  return read<v1::ShapeRecord>(*db_, features_, id, "features of " + id);
}

std::optional<v1::DenseData> ShapeStore::get_dense(const std::string& id) const {
  return read<v1::DenseData>(*db_, meshes_, id, "mesh of " + id);
}

bool ShapeStore::contains(const std::string& id) const {
  std::string value;
  const rocksdb::Status s = db_->Get(verified(), features_, id, &value);
  if (s.IsNotFound()) return false;
  check(s, "read features of " + id);
  return true;
}

bool ShapeStore::remove(const std::string& id) {
  if (!contains(id)) return false;
  rocksdb::WriteBatch batch;
  check(batch.Delete(features_, id), "batch delete features of " + id);
  check(batch.Delete(meshes_, id), "batch delete mesh of " + id);
  check(db_->Write(synced(), &batch), "delete " + id);
  return true;
}

void ShapeStore::for_each(const std::function<void(const v1::ShapeRecord&)>& visit) const {
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(verified(), features_));
  for (it->SeekToFirst(); it->Valid(); it->Next()) {
    v1::ShapeRecord record;
    if (!record.ParseFromString(it->value().ToString())) {
      std::fprintf(stderr, "srd store: the stored features of %s do not parse: left out (DATA_LOSS when read)\n",
                   it->key().ToString().c_str());
      continue;
    }
    visit(record);
  }
  check(it->status(), "iterate features");
}

std::vector<std::string> ShapeStore::keys(rocksdb::ColumnFamilyHandle* family) const {
  std::vector<std::string> out;
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(verified(), family));
  for (it->SeekToFirst(); it->Valid(); it->Next()) out.push_back(it->key().ToString());
  check(it->status(), "iterate keys");
  return out;
}

std::vector<std::string> ShapeStore::feature_ids() const { return keys(features_); }
std::vector<std::string> ShapeStore::mesh_ids() const { return keys(meshes_); }

}  // namespace srd::server
