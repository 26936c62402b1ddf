// Export and Import: a stored shape's records moved between srd-servers exactly as stored, so
// that `srd rebalance` (client/rebalance_command.cpp) moves a shape without recomputing its
// features (docs/deploy.md "Rebalance", docs/design.md §6.3).

#include "core/error.hpp"
#include "server/callback_service.hpp"
#include "server/convert.hpp"
#include "server/shape_service.hpp"

namespace srd::server {
namespace {

// The checks of an imported record that need no store: an id, features that decode (every size
// consistent), a summary that describes them, dense data that fits them. Returns the decoded
// features (for the index record).
ShapeFeatures checked_import(const v1::ImportRequest& request) {
  const v1::ShapeRecord& record = request.record();
  if (!record.has_summary() || !record.has_features())
    throw invalid_argument("an Import needs the record's summary and features (an ExportResponse's record)");
  const std::string& id = record.summary().id();
  validate_id(id);
  ShapeFeatures features;
  try {
    features = from_proto(record.features());
  } catch (const Error& e) {
    throw invalid_argument("malformed record for '" + id + "': " + e.what());
  }
  const v1::ShapeSummary& s = record.summary();
  if (s.num_input_vertices() != features.num_input_vertices || s.num_vertices() != features.num_vertices ||
      s.num_faces() != features.num_faces || s.num_sparse() != static_cast<int>(features.sparse.size()) ||
      s.num_extreme() != features.num_extreme())
    throw invalid_argument("malformed record for '" + id + "': its summary does not describe its features");
  const v1::DenseData& dense = request.dense();
  if (s.has_dense_data() != (dense.rows() > 0))
    throw invalid_argument("malformed record for '" + id + "': the summary says " +
                           (s.has_dense_data() ? "dense data, none was sent" : "no dense data, some was sent"));
  const v1::TriangleMesh& mesh = dense.mesh();
  if ((mesh.vertices_size() > 0 && mesh.vertices_size() != 3 * features.num_vertices) ||
      (mesh.faces_size() > 0 && mesh.faces_size() != 3 * features.num_faces))
    throw invalid_argument("malformed dense data for '" + id + "': its mesh has " +
                           std::to_string(mesh.vertices_size() / 3) + " vertices and " +
                           std::to_string(mesh.faces_size() / 3) + " faces, the features " +
                           std::to_string(features.num_vertices) + " and " + std::to_string(features.num_faces));
  // Store schema 4 recomputes the dense distances from the mesh: without them, the mesh is needed.
  if (dense.rows() > 0 && dense.vertex_sparse_distances_size() == 0 &&
      (mesh.vertices_size() == 0 || mesh.faces_size() == 0))
    throw invalid_argument("malformed dense data for '" + id + "': neither its distances nor its mesh were sent");
  try {
    ShapeFeatures with_dense = features;
    attach_dense(dense, with_dense);
  } catch (const Error& e) {
    throw invalid_argument("malformed dense data for '" + id + "': " + e.what());
  }
  return features;
}

}  // namespace

void ShapeService::export_shape(const v1::ExportRequest& request, v1::ExportResponse& response) const {
  validate_id(request.id());
  std::optional<v1::ShapeRecord> record = store_.get(request.id());
  if (!record) throw Error(ErrorKind::kNotFound, "no shape '" + request.id() + "'");
  std::optional<v1::DenseData> dense = store_.get_dense(request.id());
  if (!dense) throw Error(ErrorKind::kDataLoss, "'" + request.id() + "' has a record but no dense-data record");
  *response.mutable_record() = std::move(*record);
  *response.mutable_dense() = std::move(*dense);
}

void ShapeService::import_shape(const v1::ImportRequest& request, v1::ImportResponse& response) {
  const ShapeFeatures features = checked_import(request);
  const v1::ShapeRecord& record = request.record();
  const std::string& id = record.summary().id();
  if (!(features.parameters == parameters_))
    throw Error(ErrorKind::kFailedPrecondition,
                "'" + id + "' was computed with other feature parameters than this server's: it cannot be imported here");
  if (std::optional<v1::ShapeRecord> stored = store_.get(id)) {
    const std::optional<v1::DenseData> stored_dense = store_.get_dense(id);
    const bool same = canonical_bytes(*stored) == canonical_bytes(record) && stored_dense &&
                      canonical_bytes(*stored_dense) == canonical_bytes(request.dense());
    if (same) {
      if (const EntryPtr entry = index_.find(id)) *response.mutable_summary() = entry->summary;
      response.set_stored(false);
      return;
    }
    if (!request.replace())
      throw ImportConflict("'" + id + "' is stored here with other records (replace to overwrite)");
  }
  const v1::IndexRecord index = index_record(record.summary(), features);
  store_.put(record, index, request.dense());
  EntryPtr entry = index_.make_entry(index);
  *response.mutable_summary() = entry->summary;
  response.set_stored(true);
  index_.put(std::move(entry));
}

grpc::ServerUnaryReactor* SrdCallbackService::Export(grpc::CallbackServerContext* ctx, const v1::ExportRequest* request,
                                                     v1::ExportResponse* response) {
  return now(ctx, "Export", request->id(), [&] { service_.export_shape(*request, *response); });
}

grpc::ServerUnaryReactor* SrdCallbackService::Import(grpc::CallbackServerContext* /*ctx*/, const v1::ImportRequest* request,
                                                     v1::ImportResponse* response) {
  const auto start = Clock::now();
  auto* reactor = UnaryReactor::make();
  std::string conflict;
  grpc::Status status = mapped_status([&] {
    try {
      service_.import_shape(*request, *response);
    } catch (const ImportConflict& e) {  // ALREADY_EXISTS, the one status no srd::Error kind maps to
      conflict = e.what();
    }
  });
  if (!conflict.empty()) status = grpc::Status(grpc::StatusCode::ALREADY_EXISTS, conflict);
  log("Import", request->record().summary().id(), status, ms_since(start));
  reactor->finish(status);
  return reactor;
}

}  // namespace srd::server
