#pragma once
// ShapeStore: the shapes of one srd-server in an embedded RocksDB (docs/design.md §7: RocksDB;
// §7.3: one node at scale).
//
// Column families: "metadata" (schema_version, feature_parameters: the server's parameters at
// the last open, index_format: the layout of the index records, ann_graph: the saved graph's
// description), "index" (id → IndexRecord: the
// summary and the Retrieve prefilter's descriptor, what start-up reads and the server keeps in
// memory, about 1 KB a shape), "features" (id → ShapeRecord: summary and features without dense
// data, read on demand through the block cache) and "meshes" (id → DenseData: the normalised
// mesh, from which the dense-map distances are recomputed when asked). One WriteBatch per shape across the three shape families,
// WAL on, synced: an acknowledged shape is whole after a crash, and an unacknowledged one is
// whole or absent. Every rocksdb::Status goes through server::check (one mapping). Thread-safe
// (RocksDB is).
//
// Compression: LZ4 for the index and features families, ZSTD for the meshes family (measured in
// docs/scale.md). One LRU block cache of StoreOptions::block_cache_bytes serves the reads of every
// family; the memtables of all families together stay under StoreOptions::write_buffer_bytes.
//
// Schema versions: 1 had no index family; opening a version-1 store migrates it (the index
// records are derived from the features family, in batches), and so does an index_format other
// than kIndexFormat (the descriptor changed: the index is rebuilt). 2 stored the sparse distance
// matrix whole; opening a version-1 or -2 store rewrites each features record with its strict
// upper triangle (lossless, half the record's largest field). 3 stored the dense distances
// (V × n floats, most of the disk) beside the mesh; opening a version-1 to -3 store drops them
// from each meshes record and compacts that family (docs/design.md §6.7: they are recomputed
// from the mesh; a record that still holds them, imported from an older server, is read as it
// is). The version is written last, synced. A newer version is kFailedPrecondition.
//
// The saved HNSW graph (docs/design.md §6.1): a file in the store's directory (ann_graph_path(),
// a name RocksDB does not use, so it ignores it) and its description (v1::AnnGraph: size,
// SHA-256, index format, parameters, labels) in the metadata family. save_ann_graph drops the
// description (synced), writes the file beside, syncs it, renames it into place, then writes the
// description (synced): a crash at any point leaves either no description or one that matches
// its file. saved_ann_graph checks the file against it before anyone loads it.
//
// Integrity: paranoid_checks on open, and every read verifies the checksums of the blocks it
// reads. A shape whose block fails its checksum, or whose value does not parse, reads as
// kDataLoss (DATA_LOSS over gRPC); the shapes in other blocks read as before. Start-up reads the
// index family only, so damaged features or meshes blocks are found when their shapes are read.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/features.hpp"
#include "srd/v1/srd.pb.h"

namespace rocksdb {
class DB;
class ColumnFamilyHandle;
class Cache;
}  // namespace rocksdb

namespace srd::server {

struct StoreOptions {
  int64_t block_cache_bytes = int64_t{128} << 20;  // the LRU block cache of every family's reads
  int64_t write_buffer_bytes = int64_t{64} << 20;  // the memtables of all families together
};

class ShapeStore {
 public:
  static constexpr int kSchemaVersion = 5;
  // The index records' vector (core retrieval_vector); a store whose
  // index was written with another has it rebuilt from the features at open.
  static constexpr const char* kIndexFormat = "retrieval_vector/shape_dna+hks+geodesic_histogram+kernel_spectrum+hks_quantiles/2";

  // Opens (creating when missing) the database in `path`, migrating an older schema.
  // kFailedPrecondition for a newer schema version or a database held by another process.
  ShapeStore(const std::string& path, const FeatureParameters& parameters, const StoreOptions& options = {});
  ~ShapeStore();
  ShapeStore(const ShapeStore&) = delete;
  ShapeStore& operator=(const ShapeStore&) = delete;

  // The parameters it was opened with (the server's), and those the metadata held before this
  // open (empty for a new database).
  const FeatureParameters& parameters() const { return parameters_; }
  const std::optional<FeatureParameters>& previous_parameters() const { return previous_parameters_; }
  // The schema version the store had before this open (kSchemaVersion for a new one) and the
  // index records the open wrote when it migrated or rebuilt the index (0 otherwise).
  int opened_schema_version() const { return opened_schema_version_; }
  int64_t migrated_records() const { return migrated_records_; }
  // The features records the open rewrote in schema 5's encoding (0 otherwise).
  int64_t rewritten_records() const { return rewritten_records_; }
  // The meshes records whose dense distances the open dropped (schema 4; 0 otherwise).
  int64_t dropped_dense_records() const { return dropped_dense_records_; }

  // One synced WriteBatch: the record (features family), its index record (index family) and its
  // dense data (meshes family). The two-argument form derives the index record from the record.
  void put(const v1::ShapeRecord& record, const v1::IndexRecord& index, const v1::DenseData& dense);
  void put(const v1::ShapeRecord& record, const v1::DenseData& dense);
  struct Shape {
    v1::ShapeRecord record;
    v1::IndexRecord index;
    v1::DenseData dense;
  };
  // Many shapes in one synced WriteBatch (bulk loads: scale_bench).
  void put_batch(const std::vector<Shape>& shapes);
  std::optional<v1::ShapeRecord> get(const std::string& id) const;
  // The features record and the index record of `id` from one snapshot of the store (a put
  // between the two reads cannot pair one version's features with another's vector); nothing
  // when the features record is absent. `index` is empty when its index record is missing.
  struct Stored {
    v1::ShapeRecord record;
    v1::IndexRecord index;
  };
  std::optional<Stored> get_with_index(const std::string& id) const;
  std::optional<v1::DenseData> get_dense(const std::string& id) const;
  bool contains(const std::string& id) const;
  // Removes the three records in one synced batch; false when the id was not stored.
  bool remove(const std::string& id);
  // Every record in id order; a record that does not parse is left out with a line on stderr
  // (get() of it throws kDataLoss). A block that fails its checksum throws kDataLoss.
  void for_each(const std::function<void(const v1::ShapeRecord&)>& visit) const;
  // Every index record in id order, the same way.
  void for_each_index(const std::function<void(const v1::IndexRecord&)>& visit) const;
  // The keys of each shape family, in order (integrity checks: the three must be equal).
  std::vector<std::string> feature_ids() const;
  std::vector<std::string> mesh_ids() const;
  std::vector<std::string> index_ids() const;

  // The saved graph's file, and its description when one is saved, is current (kIndexFormat
  // and these parameters) and its file is whole (size and SHA-256 as described); otherwise
  // nullopt and `why` says which of those failed.
  std::string ann_graph_path() const;
  std::optional<v1::AnnGraph> saved_ann_graph(std::string& why) const;
  // Saves a graph: `write` writes the file at the path it is given (a temporary beside
  // ann_graph_path()); `description` is completed with the index format, the parameters, the
  // file's size and digest.
  void save_ann_graph(v1::AnnGraph description, const std::function<void(const std::string& path)>& write);
  // Removes the description (the file stays until the next save replaces it).
  void drop_ann_graph();

  // Bytes of the SST files per family ("index", "features", "meshes"), and of all (measurement).
  int64_t family_bytes(const std::string& family) const;
  // Compacts every family (measurement: the disk a shape takes once compacted).
  void compact();

 private:
  std::vector<std::string> keys(rocksdb::ColumnFamilyHandle* family) const;
  void migrate(const std::string& path);
  void recode_features_records(const std::string& path);
  void drop_dense_distances(const std::string& path);
  void close() noexcept;
  std::shared_ptr<rocksdb::Cache> block_cache_;
  std::unique_ptr<rocksdb::DB> db_;
  rocksdb::ColumnFamilyHandle* default_ = nullptr;
  rocksdb::ColumnFamilyHandle* metadata_ = nullptr;
  rocksdb::ColumnFamilyHandle* features_ = nullptr;
  rocksdb::ColumnFamilyHandle* meshes_ = nullptr;
  rocksdb::ColumnFamilyHandle* index_ = nullptr;
  std::string path_;
  FeatureParameters parameters_;
  std::optional<FeatureParameters> previous_parameters_;
  int opened_schema_version_ = kSchemaVersion;
  int64_t migrated_records_ = 0;
  int64_t rewritten_records_ = 0;
  int64_t dropped_dense_records_ = 0;
};

}  // namespace srd::server
