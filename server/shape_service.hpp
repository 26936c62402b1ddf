#pragma once
// ShapeService: the service logic of srd-server, free of gRPC plumbing. Each call takes the
// request and response messages of srd.v1, returns, or throws srd::Error (the one mapping to a
// gRPC code is server/status.hpp's mapped_status, in the callback service). Thread-safe: calls
// run concurrently (the index is shared-locked, the store is RocksDB). A test constructs one over
// a ShapeStore and calls it directly, no sockets; srd-server's Server owns one with its store.
//
// Ingest validates (request_validation.hpp), computes the features on the calling thread,
// stores them as one synced batch, then indexes them. The index holds summaries and prefilter
// descriptors only (server/shape_index.hpp): Match and Retrieve read the features of the shapes
// they compare from the store, through its block cache (and dense data when a dense map is
// asked: the stored mesh, from which the distances are recomputed, docs/design.md §6.7); an
// inline mesh's features are computed for the request only. The files: shape_service.cpp (ingest, get, list, delete, match, stats),
// shape_service_retrieve.cpp (retrieve),
// shape_service_export.cpp (export, import: srd rebalance).

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/features.hpp"
#include "server/dense_distances.hpp"
#include "server/request_validation.hpp"
#include "server/server.hpp"
#include "server/shape_index.hpp"
#include "server/shape_store.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::server {

// Import of an id stored with other records, without replace: ALREADY_EXISTS over gRPC (the
// one status no srd::Error kind maps to).
struct ImportConflict : Error {
  explicit ImportConflict(const std::string& message) : Error(ErrorKind::kFailedPrecondition, message) {}
};

class ShapeService {
 public:
  // Over `store`, which must outlive the service and be opened with the feature parameters of
  // options.features (kInvalidArgument otherwise); loads the index from it. Uses the options'
  // features, limits and rerank_distortion_weight (kInvalidArgument unless finite, ≥ 0).
  ShapeService(ShapeStore& store, const ServerOptions& options);
  // Opens its own store at options.db_path.
  explicit ShapeService(const ServerOptions& options);
  // Saves the HNSW graph with the store when it changed (ShapeIndex::save_graph).
  ~ShapeService();
  ShapeService(const ShapeService&) = delete;
  ShapeService& operator=(const ShapeService&) = delete;

  const ServerOptions& options() const { return options_; }

  // The cheap part of Ingest, before any mesh work: true when answered (already stored, and
  // skip_existing); kFailedPrecondition for an id stored without replace or skip_existing, or
  // stored with other feature parameters.
  bool ingest_precheck(const v1::IngestRequest& request, v1::IngestResponse& response) const;
  // ingest_precheck, then decode, compute, store as one synced batch, index. A bad mesh throws
  // before the store.
  void ingest(const v1::IngestRequest& request, v1::IngestResponse& response);
  void get(const v1::GetRequest& request, v1::GetResponse& response) const;
  void list(const v1::ListRequest& request, v1::ListResponse& response) const;
  void remove(const v1::DeleteRequest& request, v1::DeleteResponse& response);
  void match(const v1::MatchRequest& request, v1::MatchResponse& response) const;
  void retrieve(const v1::RetrieveRequest& request, v1::RetrieveResponse& response) const;
  // A stored shape's records exactly as stored, nothing recomputed (kNotFound when absent,
  // kDataLoss when a family lacks it). shape_service_export.cpp.
  void export_shape(const v1::ExportRequest& request, v1::ExportResponse& response) const;
  // Stores exported records as they are, in one synced batch, then indexes them.
  // kInvalidArgument for a malformed record or dense data (sizes that disagree), kFailedPrecondition
  // for other feature parameters than the service's; the very same records already stored are OK
  // (stored = false); different ones under the id throw ImportConflict unless replace.
  void import_shape(const v1::ImportRequest& request, v1::ImportResponse& response);
  // What the service knows of the Stats answer: stored shapes and the feature parameters.
  void stats(v1::StatsResponse& response) const;
  // The milliseconds the constructor took to load the index from the store, to run the warm-up
  // after it (ServerOptions::warmup_queries) and to touch the heap reserve
  // (ServerOptions::heap_reserve_mb); 0 when none.
  double load_ms() const { return load_ms_; }
  double warmup_ms() const { return warmup_ms_; }
  double heap_reserve_ms() const { return heap_reserve_ms_; }
  // The MB the heap reserve touched (ServerOptions::heap_reserve_mb resolved by heap_reserve_for).
  int heap_reserve_mb() const { return heap_reserve_mb_; }
  const ShapeIndex& index() const { return index_; }
  // What the start-up did with the HNSW graph (loaded, built, none).
  const ShapeIndex::LoadReport& index_load() const { return index_load_; }

  // True when the request names an inline mesh (features computed here: pool work).
  static bool needs_features(const v1::MatchRequest& r) { return r.source().has_mesh() || r.target().has_mesh(); }
  static bool needs_features(const v1::RetrieveRequest& r) { return r.query().has_mesh(); }
  // True when a Match may take more than a few ms: inline meshes, consensus (2·|consensus_ids|
  // + 1 matches), a dense map (its stored shapes' distances recomputed unless cached).
  static bool pool_work(const v1::MatchRequest& r) {
    return needs_features(r) || r.consensus_ids_size() > 0 || r.dense();
  }
  // The recomputed dense distances kept (--dense-cache), its hits and recomputations.
  const DenseDistances& dense_distances() const { return dense_distances_; }

 private:
  // ServerOptions::warmup_queries Retrieve calls by stored ids, their answers dropped.
  void warm_up(int queries);
  ShapeService(std::unique_ptr<ShapeStore> owned, const ServerOptions& options);

  // A stored shape's features (kNotFound when absent, kFailedPrecondition for other parameters),
  // with its dense data when asked; or an inline mesh's, computed for this request.
  std::shared_ptr<const ShapeFeatures> inline_features(const v1::ShapeFeatures& proto, const char* role, bool dense) const;
  // `stored_vector`, when given, gets a stored shape's retrieval vector as its index record holds
  // it, read with the features from one snapshot (left empty for an inline shape, or when the
  // index record has none of the features' size).
  std::shared_ptr<const ShapeFeatures> resolve(const v1::ShapeRef& ref, const char* role, bool dense,
                                               std::vector<float>* stored_vector = nullptr) const;
  // A stored shape's features read from the store (kNotFound when absent, kDataLoss when damaged).
  std::shared_ptr<ShapeFeatures> stored_features(const std::string& id, const char* role,
                                                 std::vector<float>* stored_vector = nullptr) const;
  // A Match's consensus collection, ids and features (without dense data): its consensus_ids, or
  // with consensus_auto the source's own top consensus_auto_k Retrieve hits (chirality ANY), the
  // target left out.
  struct ConsensusShapes {
    std::vector<std::string> ids;
    std::vector<std::shared_ptr<const ShapeFeatures>> features;
  };
  ConsensusShapes consensus_shapes(const v1::MatchRequest& request, const ShapeFeatures& source) const;
  // A Retrieve's query: its features, the id left out of its answer (empty for an inline query)
  // and its retrieval vector — for a stored id the one its index record holds (resolve's
  // stored_vector; the server's vector weights are the index's), else computed.
  struct RetrieveQuery {
    std::shared_ptr<const ShapeFeatures> features;
    std::string id;
    std::vector<float> vector;
  };
  RetrieveQuery retrieve_query(const v1::ShapeRef& ref, std::string id) const;
  // Retrieve's ranking for a query: the first k hits (chirality as Retrieve defines it), and what
  // it considered. `expansion`, when given, are the query expansion's neighbour vectors instead of
  // the query's own nearest stored shapes; `candidates_only`: the first k by expanded distance,
  // not reranked (RETRIEVE_STAGE_CANDIDATES). shape_service_retrieve.cpp, docs/design.md §6.2.
  void ranked_hits(const RetrieveQuery& query, int k, Chirality chirality, double distortion_weight, int rerank,
                   v1::RetrieveResponse& response, const std::vector<std::vector<float>>* expansion = nullptr,
                   bool candidates_only = false) const;
  // RETRIEVE_STAGE_NEIGHBOURS and RETRIEVE_STAGE_RERANK (srd-router's stages, docs/design.md §6.2).
  void nearest_neighbours(const RetrieveQuery& query, v1::RetrieveResponse& response) const;
  void rerank_ids(const RetrieveQuery& query, const v1::RetrieveRequest& request,
                  const std::vector<std::vector<float>>& expansion, double distortion_weight,
                  v1::RetrieveResponse& response) const;

  const ServerOptions options_;
  const ServiceLimits limits_;
  const FeatureParameters parameters_;
  std::unique_ptr<ShapeStore> owned_store_;  // null when the store is the caller's
  ShapeStore& store_;
  ShapeIndex index_;
  double load_ms_ = 0;
  double warmup_ms_ = 0;
  double heap_reserve_ms_ = 0;
  int heap_reserve_mb_ = 0;
  ShapeIndex::LoadReport index_load_;
  mutable DenseDistances dense_distances_;
  std::atomic<int> ingests_running_{0};
};

// Touches `mb` MB of heap in 1 MB blocks and frees them, so that the allocator holds that many
// faulted pages (ServerOptions::heap_reserve_mb); with tcmalloc its gradual release is turned off
// first. Returns the milliseconds it took (0 for mb ≤ 0).
double reserve_heap(int mb);
// Whether the binary links tcmalloc (srd_allocator), whose pages reserve_heap keeps.
bool tcmalloc_linked();

// Hands the allocator's free pages back to the system (tcmalloc's ReleaseFreeMemory when linked,
// glibc's malloc_trim otherwise).
void release_free_memory();

}  // namespace srd::server
