#pragma once
// ShapeStore: the shapes of one srd-server in an embedded RocksDB (docs/design.md §7: RocksDB).
//
// Column families: "metadata" (schema_version, feature_parameters: the server's parameters at
// the last open), "features" (id → ShapeRecord: summary and features without dense data) and
// "meshes" (id → DenseData: the normalised mesh and the dense-map distances). One WriteBatch
// per shape across the two shape families, WAL on, synced: an acknowledged shape is whole after
// a crash, and an unacknowledged one is whole or absent. Every rocksdb::Status goes through
// server::check (one mapping). Thread-safe (RocksDB is).
//
// Integrity: paranoid_checks on open, and every read verifies the checksums of the blocks it
// reads. A shape whose block fails its checksum, or whose value does not parse, reads as
// kDataLoss (DATA_LOSS over gRPC); the shapes in other blocks read as before.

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
}  // namespace rocksdb

namespace srd::server {

class ShapeStore {
 public:
  static constexpr int kSchemaVersion = 1;

  // Opens (creating when missing) the database in `path`. kFailedPrecondition for another
  // schema version or a database held by another process.
  ShapeStore(const std::string& path, const FeatureParameters& parameters);
  ~ShapeStore();
  ShapeStore(const ShapeStore&) = delete;
  ShapeStore& operator=(const ShapeStore&) = delete;

  // The parameters it was opened with (the server's), and those the metadata held before this
  // open (empty for a new database).
  const FeatureParameters& parameters() const { return parameters_; }
  const std::optional<FeatureParameters>& previous_parameters() const { return previous_parameters_; }

  // One synced WriteBatch: the record (features family) and its dense data (meshes family).
  void put(const v1::ShapeRecord& record, const v1::DenseData& dense);
  std::optional<v1::ShapeRecord> get(const std::string& id) const;
  std::optional<v1::DenseData> get_dense(const std::string& id) const;
  bool contains(const std::string& id) const;
  // Removes both records in one synced batch; false when the id was not stored.
  bool remove(const std::string& id);
  // Every record in id order; a record that does not parse is left out with a line on stderr
  // (get() of it throws kDataLoss). A block that fails its checksum throws kDataLoss.
  void for_each(const std::function<void(const v1::ShapeRecord&)>& visit) const;
  // The keys of each shape family, in order (integrity checks: the two must be equal).
  std::vector<std::string> feature_ids() const;
  std::vector<std::string> mesh_ids() const;

 private:
  std::vector<std::string> keys(rocksdb::ColumnFamilyHandle* family) const;
  void close() noexcept;
  std::unique_ptr<rocksdb::DB> db_;
  rocksdb::ColumnFamilyHandle* default_ = nullptr;
  rocksdb::ColumnFamilyHandle* metadata_ = nullptr;
  rocksdb::ColumnFamilyHandle* features_ = nullptr;
  rocksdb::ColumnFamilyHandle* meshes_ = nullptr;
  FeatureParameters parameters_;
  std::optional<FeatureParameters> previous_parameters_;
};

}  // namespace srd::server
