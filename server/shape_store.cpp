#include "server/shape_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

#include <openssl/evp.h>

#include <rocksdb/cache.h>
#include <rocksdb/db.h>
#include <rocksdb/metadata.h>
#include <rocksdb/options.h>
#include <rocksdb/table.h>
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
// The value is parsed where RocksDB holds it (a pinned block-cache entry when cached): no copy of
// the 100-odd KB of a features record into a string first.
template <class Message>
std::optional<Message> read(rocksdb::DB& db, rocksdb::ColumnFamilyHandle* family, const std::string& id,
                            const std::string& what, const rocksdb::ReadOptions& options = verified()) {
  rocksdb::PinnableSlice value;
  const rocksdb::Status s = db.Get(options, family, id, &value);
  if (s.IsNotFound()) return std::nullopt;
  check(s, "read " + what);
  Message m;
  if (value.size() > static_cast<size_t>(std::numeric_limits<int>::max()) ||
      !m.ParseFromArray(value.data(), static_cast<int>(value.size())))
    throw Error(ErrorKind::kDataLoss, "store: the stored " + what + " does not parse");
  return m;
}

// Every shape family reads through the one block cache; `compression` for all its levels.
rocksdb::ColumnFamilyOptions family_options(const std::shared_ptr<rocksdb::Cache>& cache,
                                            rocksdb::CompressionType compression) {
  rocksdb::ColumnFamilyOptions options;
  rocksdb::BlockBasedTableOptions table;
  table.block_cache = cache;
  options.table_factory.reset(rocksdb::NewBlockBasedTableFactory(table));
  options.compression = compression;
  options.bottommost_compression = compression;
  return options;
}

constexpr const char* kIndexFormatKey = "index_format";
constexpr const char* kAnnGraphKey = "ann_graph";
constexpr const char* kAnnGraphFile = "srd-ann-graph.hnsw";

// SHA-256 of a file, read in 1 MB blocks.
std::string file_sha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kDataLoss, "cannot read " + path);
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(), &EVP_MD_CTX_free);
  if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1)
    throw Error(ErrorKind::kInternal, "store: SHA-256 unavailable");
  std::vector<char> block(1 << 20);
  while (in) {
    in.read(block.data(), static_cast<std::streamsize>(block.size()));
    if (in.gcount() > 0) EVP_DigestUpdate(ctx.get(), block.data(), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) throw Error(ErrorKind::kDataLoss, "error reading " + path);
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  EVP_DigestFinal_ex(ctx.get(), digest, &size);
  return std::string(reinterpret_cast<const char*>(digest), size);
}

// fsync of a file or a directory (the rename of the graph's file made durable).
void sync_path(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) throw Error(ErrorKind::kInternal, "store: cannot open " + path + " to sync it");
  const int r = ::fsync(fd);
  ::close(fd);
  if (r != 0) throw Error(ErrorKind::kInternal, "store: cannot sync " + path);
}
constexpr int kMigrationBatch = 256;  // index records per (unsynced) batch; the version is written last, synced

}  // namespace

ShapeStore::ShapeStore(const std::string& path, const FeatureParameters& parameters, const StoreOptions& store_options)
    : path_(path), parameters_(parameters) {
  if (store_options.block_cache_bytes < 0 || store_options.write_buffer_bytes <= 0)
    throw invalid_argument("store: the block cache must not be negative and the write buffer positive");
  block_cache_ = rocksdb::NewLRUCache(static_cast<size_t>(store_options.block_cache_bytes));
  rocksdb::DBOptions options;
  options.create_if_missing = true;
  options.create_missing_column_families = true;
  options.paranoid_checks = true;
  options.db_write_buffer_size = static_cast<size_t>(store_options.write_buffer_bytes);
  const auto lz4 = family_options(block_cache_, rocksdb::kLZ4Compression);
  const auto zstd = family_options(block_cache_, rocksdb::kZSTD);
  std::vector<rocksdb::ColumnFamilyDescriptor> families = {{rocksdb::kDefaultColumnFamilyName, {}},
                                                           {"metadata", {}},
                                                           {"features", lz4},
                                                           {"meshes", zstd},
                                                           {"index", lz4}};
  std::vector<rocksdb::ColumnFamilyHandle*> handles;
  rocksdb::DB* db = nullptr;
  check(rocksdb::DB::Open(options, path, families, &handles, &db), "open " + path);
  db_.reset(db);
  default_ = handles[0], metadata_ = handles[1], features_ = handles[2], meshes_ = handles[3], index_ = handles[4];

  try {  // the metadata: on any failure close what was opened, then report
    std::string value;
    const rocksdb::Status schema = db_->Get({}, metadata_, kSchemaKey, &value);
    bool rebuild_index = false;
    if (!schema.IsNotFound()) {
      check(schema, "read schema version");
      if (value != "1" && value != "2" && value != "3" && value != "4" && value != std::to_string(kSchemaVersion)) {
        const std::string found = value;
        throw Error(ErrorKind::kFailedPrecondition, "store " + path + " has schema version " + found +
                                                        ", this server writes " + std::to_string(kSchemaVersion));
      }
      opened_schema_version_ = std::stoi(value);
      const rocksdb::Status p = db_->Get({}, metadata_, kParametersKey, &value);
      check(p, "read feature parameters");
      previous_parameters_ = from_proto(parse<v1::FeatureParameters>(value, "feature parameters"));
      const rocksdb::Status f = db_->Get({}, metadata_, kIndexFormatKey, &value);
      if (!f.IsNotFound()) check(f, "read index format");
      rebuild_index = f.IsNotFound() || value != kIndexFormat;
    }
    if (opened_schema_version_ < 5) recode_features_records(path);
    if (rebuild_index || opened_schema_version_ < 5) migrate(path);  // after the recode: from what it reads as
    if (opened_schema_version_ < 4) drop_dense_distances(path);
    rocksdb::WriteBatch batch;
    check(batch.Put(metadata_, kSchemaKey, std::to_string(kSchemaVersion)), "batch schema version");
    check(batch.Put(metadata_, kParametersKey, to_proto(parameters).SerializeAsString()), "batch parameters");
    check(batch.Put(metadata_, kIndexFormatKey, kIndexFormat), "batch index format");
    check(db_->Write(synced(), &batch), "write metadata");
  } catch (...) {
    close();
    throw;
  }
}

// The index family rebuilt from the features family: its old keys deleted, then one index
// record per features record that parses and decodes (the others are left out with a line, and
// read as kDataLoss). The caller writes the schema version after, synced: a crash before it
// leaves the old version, and the next open migrates again.
void ShapeStore::migrate(const std::string& path) {
  std::fprintf(stderr, "srd store: %s: building the index records (schema version %d -> %d)\n", path.c_str(),
               opened_schema_version_, kSchemaVersion);
  rocksdb::WriteBatch batch;
  auto flush = [&](bool force) {
    if (batch.Count() == 0 || (!force && batch.Count() < kMigrationBatch)) return;
    check(db_->Write(force ? synced() : rocksdb::WriteOptions(), &batch), "write index records");
    batch.Clear();
  };
  for (const std::string& id : keys(index_)) {
    check(batch.Delete(index_, id), "batch delete index record");
    flush(false);
  }
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(verified(), features_));
  for (it->SeekToFirst(); it->Valid(); it->Next()) {
    const std::string id = it->key().ToString();
    v1::ShapeRecord record;
    std::optional<v1::IndexRecord> index;
    if (record.ParseFromString(it->value().ToString())) {
      try {
        index = index_record(record.summary(), from_proto(record.features()));
      } catch (const Error& e) {
        std::fprintf(stderr, "srd store: the stored features of %s are inconsistent (%s): left out\n", id.c_str(),
                     e.what());
      }
    } else {
      std::fprintf(stderr, "srd store: the stored features of %s do not parse: left out (DATA_LOSS when read)\n",
                   id.c_str());
    }
    if (!index) continue;
    check(batch.Put(index_, id, index->SerializeAsString()), "batch index record of " + id);
    ++migrated_records_;
    flush(false);
  }
  check(it->status(), "iterate features");
  flush(true);
}

// Schema 2-4 → 5 (docs/design.md §6.12): every features record in an older encoding (the sparse
// distances whole or as doubles, the input vertex ids plain) rewritten as today's code writes it
// (convert.hpp recode_features: what it reads as does not change), in unsynced batches, then the
// family compacted so that the disk is given back now. The caller rebuilds the index records from
// the rewritten features and writes the version after, synced: a crash before it leaves the old
// version, and the next open goes on (the records rewritten already have nothing to rewrite).
void ShapeStore::recode_features_records(const std::string& path) {
  std::fprintf(stderr, "srd store: %s: rewriting the features records in schema %d's encoding (schema version %d -> %d)\n",
               path.c_str(), kSchemaVersion, opened_schema_version_, kSchemaVersion);
  rocksdb::WriteBatch batch;
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(verified(), features_));
  for (it->SeekToFirst(); it->Valid(); it->Next()) {
    v1::ShapeRecord record;
    if (!record.ParseFromArray(it->value().data(), static_cast<int>(it->value().size()))) continue;  // DATA_LOSS when read
    if (!recode_features(*record.mutable_features())) continue;
    check(batch.Put(features_, it->key(), record.SerializeAsString()), "batch rewritten features");
    ++rewritten_records_;
    if (batch.Count() >= kMigrationBatch) {
      check(db_->Write({}, &batch), "write rewritten features");
      batch.Clear();
    }
  }
  check(it->status(), "iterate features");
  check(db_->Write(synced(), &batch), "write rewritten features");
  if (rewritten_records_ == 0) return;
  check(db_->Flush({}, features_), "flush features");
  check(db_->CompactRange({}, features_, nullptr, nullptr), "compact features");
}

// Schema 3 → 4 (docs/design.md §6.7): every meshes record that holds the dense distances
// rewritten without them (the mesh, the sizes and the ZoomOut basis stay), in unsynced batches;
// the caller writes the version after, synced (a crash before it: the next open goes on). The
// distances are then recomputed from the mesh when a dense map is asked, bit for bit those
// dropped when the build computes as the one that ingested (tested on a store written by the
// schema-3 code). The family is compacted after, so that the disk is given back now.
void ShapeStore::drop_dense_distances(const std::string& path) {
  std::fprintf(stderr, "srd store: %s: dropping the stored dense distances, recomputed from the mesh when asked "
                       "(schema version %d -> %d)\n", path.c_str(), opened_schema_version_, kSchemaVersion);
  rocksdb::WriteBatch batch;
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(verified(), meshes_));
  for (it->SeekToFirst(); it->Valid(); it->Next()) {
    v1::DenseData dense;
    if (!dense.ParseFromArray(it->value().data(), static_cast<int>(it->value().size()))) continue;  // DATA_LOSS when read
    if (dense.vertex_sparse_distances_size() == 0) continue;
    dense.clear_vertex_sparse_distances();
    check(batch.Put(meshes_, it->key(), dense.SerializeAsString()), "batch dense data without distances");
    ++dropped_dense_records_;
    if (batch.Count() >= kMigrationBatch) {
      check(db_->Write({}, &batch), "write dense data without distances");
      batch.Clear();
    }
  }
  check(it->status(), "iterate meshes");
  check(db_->Write(synced(), &batch), "write dense data without distances");
  if (dropped_dense_records_ == 0) return;
  check(db_->Flush({}, meshes_), "flush meshes");
  check(db_->CompactRange({}, meshes_, nullptr, nullptr), "compact meshes");
}

void ShapeStore::close() noexcept {
  if (!db_) return;
  // A destructor cannot throw: a failed close is reported, and loses nothing already synced.
  for (auto* h : {default_, metadata_, features_, meshes_, index_}) {
    const rocksdb::Status s = db_->DestroyColumnFamilyHandle(h);
    if (!s.ok()) std::fprintf(stderr, "srd store: closing a column family: %s\n", s.ToString().c_str());
  }
  const rocksdb::Status s = db_->Close();
  if (!s.ok()) std::fprintf(stderr, "srd store: close: %s\n", s.ToString().c_str());
  db_.reset();
}

ShapeStore::~ShapeStore() { close(); }

void ShapeStore::put(const v1::ShapeRecord& record, const v1::IndexRecord& index, const v1::DenseData& dense) {
  put_batch({Shape{record, index, dense}});
}

void ShapeStore::put(const v1::ShapeRecord& record, const v1::DenseData& dense) {
  put(record, index_record(record.summary(), from_proto(record.features())), dense);
}

void ShapeStore::put_batch(const std::vector<Shape>& shapes) {
  rocksdb::WriteBatch batch;
  for (const Shape& shape : shapes) {
    const std::string& id = shape.record.summary().id();
    if (shape.index.summary().id() != id) throw Error(ErrorKind::kInternal, "store: index record of another id than " + id);
    check(batch.Put(features_, id, shape.record.SerializeAsString()), "batch features of " + id);
    check(batch.Put(index_, id, shape.index.SerializeAsString()), "batch index record of " + id);
    check(batch.Put(meshes_, id, shape.dense.SerializeAsString()), "batch mesh of " + id);
  }
  check(db_->Write(synced(), &batch), shapes.size() == 1 ? "write " + shapes[0].record.summary().id() : "write shapes");
}

std::optional<v1::ShapeRecord> ShapeStore::get(const std::string& id) const {
  return read<v1::ShapeRecord>(*db_, features_, id, "features of " + id);
}

std::optional<ShapeStore::Stored> ShapeStore::get_with_index(const std::string& id) const {
  rocksdb::ManagedSnapshot snapshot(db_.get());
  rocksdb::ReadOptions options = verified();
  options.snapshot = snapshot.snapshot();
  std::optional<v1::ShapeRecord> record = read<v1::ShapeRecord>(*db_, features_, id, "features of " + id, options);
  if (!record) return std::nullopt;
  std::optional<v1::IndexRecord> index = read<v1::IndexRecord>(*db_, index_, id, "index record of " + id, options);
  return Stored{std::move(*record), index ? std::move(*index) : v1::IndexRecord{}};
}

std::optional<v1::DenseData> ShapeStore::get_dense(const std::string& id) const {
  return read<v1::DenseData>(*db_, meshes_, id, "mesh of " + id);
}

bool ShapeStore::contains(const std::string& id) const {
  rocksdb::PinnableSlice value;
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
  check(batch.Delete(index_, id), "batch delete index record of " + id);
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

void ShapeStore::for_each_index(const std::function<void(const v1::IndexRecord&)>& visit) const {
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(verified(), index_));
  v1::IndexRecord record;
  for (it->SeekToFirst(); it->Valid(); it->Next()) {
    if (!record.ParseFromArray(it->value().data(), static_cast<int>(it->value().size()))) {
      std::fprintf(stderr, "srd store: the index record of %s does not parse: left out\n", it->key().ToString().c_str());
      continue;
    }
    visit(record);
  }
  check(it->status(), "iterate index");
}

std::vector<std::string> ShapeStore::feature_ids() const { return keys(features_); }
std::vector<std::string> ShapeStore::mesh_ids() const { return keys(meshes_); }
std::vector<std::string> ShapeStore::index_ids() const { return keys(index_); }

std::string ShapeStore::ann_graph_path() const { return (std::filesystem::path(path_) / kAnnGraphFile).string(); }

std::optional<v1::AnnGraph> ShapeStore::saved_ann_graph(std::string& why) const {
  std::string value;
  const rocksdb::Status s = db_->Get(verified(), metadata_, kAnnGraphKey, &value);
  if (s.IsNotFound()) {
    why = "none is saved";
    return std::nullopt;
  }
  check(s, "read the saved graph's description");
  v1::AnnGraph graph;
  if (!graph.ParseFromString(value)) {
    why = "its description does not parse";
    return std::nullopt;
  }
  if (graph.index_format() != kIndexFormat || !(from_proto(graph.parameters()) == parameters_)) {
    why = "it was saved with another index format or other feature parameters";
    return std::nullopt;
  }
  const std::string file = ann_graph_path();
  std::error_code error;
  const auto bytes = std::filesystem::file_size(file, error);
  if (error) {
    why = "its file is missing";
    return std::nullopt;
  }
  if (bytes != graph.file_bytes()) {
    why = "its file has " + std::to_string(bytes) + " bytes, not the " + std::to_string(graph.file_bytes()) + " saved";
    return std::nullopt;
  }
  if (file_sha256(file) != graph.sha256()) {
    why = "its file fails its SHA-256 (damaged)";
    return std::nullopt;
  }
  return graph;
}

void ShapeStore::save_ann_graph(v1::AnnGraph description, const std::function<void(const std::string& path)>& write) {
  drop_ann_graph();
  const std::string file = ann_graph_path(), temporary = file + ".tmp";
  write(temporary);
  sync_path(temporary, false);
  std::error_code error;
  description.set_file_bytes(std::filesystem::file_size(temporary, error));
  if (error) throw Error(ErrorKind::kInternal, "store: the graph was not written to " + temporary);
  description.set_sha256(file_sha256(temporary));
  description.set_index_format(kIndexFormat);
  *description.mutable_parameters() = to_proto(parameters_);
  description.set_saved_unix_ms(std::chrono::duration_cast<std::chrono::milliseconds>(
                                    std::chrono::system_clock::now().time_since_epoch()).count());
  std::filesystem::rename(temporary, file, error);
  if (error) throw Error(ErrorKind::kInternal, "store: cannot rename " + temporary + ": " + error.message());
  sync_path(path_, true);
  check(db_->Put(synced(), metadata_, kAnnGraphKey, description.SerializeAsString()), "write the graph's description");
}

void ShapeStore::drop_ann_graph() {
  check(db_->Delete(synced(), metadata_, kAnnGraphKey), "drop the graph's description");
}

int64_t ShapeStore::family_bytes(const std::string& family) const {
  rocksdb::ColumnFamilyHandle* handle = family == "index"      ? index_
                                        : family == "features" ? features_
                                        : family == "meshes"   ? meshes_
                                                               : nullptr;
  if (!handle) throw invalid_argument("store: no shape family '" + family + "'");
  rocksdb::ColumnFamilyMetaData meta;
  db_->GetColumnFamilyMetaData(handle, &meta);
  return static_cast<int64_t>(meta.size);
}

void ShapeStore::compact() {
  for (auto* h : {features_, meshes_, index_}) {
    check(db_->Flush({}, h), "flush");
    check(db_->CompactRange({}, h, nullptr, nullptr), "compact");
  }
}

}  // namespace srd::server
