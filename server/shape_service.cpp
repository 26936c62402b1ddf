#include "server/shape_service.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "core/consensus.hpp"
#include "core/consensus_auto.hpp"
#include "core/error.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/retrieval.hpp"
#include "core/stopwatch.hpp"
#include "server/convert.hpp"

#include <malloc.h>

// gperftools' C entry point, present when the binary links tcmalloc (srd_allocator).
extern "C" void MallocExtension_ReleaseFreeMemory() __attribute__((weak));
extern "C" void MallocExtension_SetMemoryReleaseRate(double rate) __attribute__((weak));

namespace srd::server {
namespace {

// The summary of a shape ingested now, whose features took `features_ms`.
v1::ShapeSummary summary_of(const v1::IngestRequest& request, const ShapeFeatures& features, double features_ms) {
  v1::ShapeSummary s;
  s.set_id(request.id());
  if (request.mesh().has_file()) s.set_source_name(request.mesh().file().name());
  s.set_num_input_vertices(features.num_input_vertices);
  s.set_num_vertices(features.num_vertices);
  s.set_num_faces(features.num_faces);
  s.set_num_sparse(static_cast<int>(features.sparse.size()));
  s.set_num_extreme(features.num_extreme());
  s.set_has_dense_data(features.has_dense_data());
  s.set_ingested_unix_ms(std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::system_clock::now().time_since_epoch()).count());
  s.set_features_ms(features_ms);
  s.set_parameters_match(true);
  return s;
}

// A match's correspondences in input vertex ids, its scores and warnings.
void set_match_response(const MatchResult& result, const ShapeFeatures& source, const ShapeFeatures& target,
                        bool dense, v1::MatchResponse& response) {
  auto add = [&](const std::vector<std::pair<int, int>>& pairs, auto* out) {
    for (const auto& [s, t] : input_vertex_pairs(source, target, pairs)) {
      v1::Correspondence* c = out->Add();
      c->set_source(s);
      c->set_target(t);
    }
  };
  add(result.extreme, response.mutable_extreme());
  add(result.sparse, response.mutable_sparse());
  if (dense) {  // per source INPUT vertex, −1 for vertices the preparation dropped
    const std::vector<int> map = input_vertex_dense_map(source, target, result.dense);
    response.mutable_dense()->Add(map.begin(), map.end());
  }
  response.set_cost(result.cost);
  response.set_distortion(result.distortion);
  response.set_srd_decided(result.srd_decided);
  response.set_zoomout_start(result.zoomout_start);
  response.set_mirrored(result.chosen_candidate().mirrored);
  if (std::isfinite(result.chirality_margin)) response.set_chirality_margin(result.chirality_margin);
  if (std::isfinite(result.orientation_consistency)) response.set_orientation_consistency(result.orientation_consistency);
  if (std::isfinite(result.chirality_frame)) response.set_chirality_frame(result.chirality_frame);
  if (std::isfinite(result.limb_frame)) response.set_limb_frame(result.limb_frame);
  response.set_limb_frame_replaced(result.limb_frame_replaced);
  for (const auto& w : result.warnings) response.add_warnings(w);
}

}  // namespace

ShapeService::ShapeService(ShapeStore& store, const ServerOptions& options)
    : options_(options), limits_(options), parameters_(feature_parameters(options.features)), store_(store),
      index_(parameters_, options.index), dense_distances_(options.dense_cache_shapes) {
  if (!(store_.parameters() == parameters_))
    throw invalid_argument("the store was opened with other feature parameters than the service's");
  const double w = options_.rerank_distortion_weight;
  if (!(w >= 0 && std::isfinite(w))) throw invalid_argument("rerank_distortion_weight must be finite and not negative");
  const auto start = Clock::now();
  index_load_ = index_.load(
      [&] {
        std::vector<EntryPtr> entries;
        store_.for_each_index([&](const v1::IndexRecord& record) {
          try {
            entries.push_back(index_.make_entry(record));
          } catch (const Error& e) {  // an inconsistent index record: left out, like one that does not parse
            std::fprintf(stderr, "srd-server: the index record of %s is left out: %s\n", record.summary().id().c_str(),
                         e.what());
          }
        });
        return entries;
      },
      store_);
  load_ms_ = ms_since(start);  // no line here: srd-server's refusals must stay one line
  warm_up(options_.warmup_queries);
  const int64_t features_bytes = options_.heap_reserve_mb == kHeapReserveAuto ? store_.family_bytes("features") : 0;
  heap_reserve_mb_ = heap_reserve_for(options_.heap_reserve_mb, features_bytes, options_.store.block_cache_bytes);
  heap_reserve_ms_ = reserve_heap(heap_reserve_mb_);
  if (store_.previous_parameters() && !(*store_.previous_parameters() == parameters_))
    std::fprintf(stderr, "srd-server: the store's shapes were computed with other feature parameters; "
                         "they are reported FAILED_PRECONDITION until re-ingested\n");
}

ShapeService::~ShapeService() {
  try {  // the graph as it is now, so that the next start loads it instead of building it
    index_.save_graph(store_);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "srd-server: the HNSW graph was not saved (the next start rebuilds it): %s\n", e.what());
  }
}

ShapeService::ShapeService(const ServerOptions& options)
    : ShapeService(std::make_unique<ShapeStore>(options.db_path, feature_parameters(options.features), options.store),
                   options) {}

ShapeService::ShapeService(std::unique_ptr<ShapeStore> owned, const ServerOptions& options)
    : ShapeService(*owned, options) {
  owned_store_ = std::move(owned);
}

bool ShapeService::ingest_precheck(const v1::IngestRequest& request, v1::IngestResponse& response) const {
  validate_ingest(request);
  const EntryPtr entry = index_.find(request.id());
  if (!entry || request.replace()) return false;
  if (!request.skip_existing())
    throw Error(ErrorKind::kFailedPrecondition, request.id() + " is already stored (replace or skip_existing)");
  if (!entry->compatible)
    throw Error(ErrorKind::kFailedPrecondition,
                request.id() + " is stored with other feature parameters (replace to recompute)");
  *response.mutable_summary() = entry->summary;
  response.set_skipped(true);
  return true;
}

void ShapeService::ingest(const v1::IngestRequest& request, v1::IngestResponse& response) {
  if (ingest_precheck(request, response)) return;
  // The feature computation's memory goes back to the system when the last ingest running ends
  // (RSS after an ingest: docs/scale.md).
  struct Running {
    std::atomic<int>& count;
    explicit Running(std::atomic<int>& c) : count(c) { ++count; }
    ~Running() {
      if (--count == 0) release_free_memory();
    }
  } running(ingests_running_);
  const auto start = Clock::now();
  const PreparedMesh prepared = prepare_mesh(decode_mesh(request.mesh(), limits_.max_vertices, request.id()));
  ShapeFeatures features = compute_features(prepared, options_.features);
  v1::ShapeRecord record;
  *record.mutable_summary() = summary_of(request, features, ms_since(start));
  *record.mutable_features() = to_proto(features);
  const v1::IndexRecord index = index_record(record.summary(), features);
  store_.put(record, index, dense_to_proto(features, prepared.mesh));
  for (const auto& w : features.warnings) response.add_warnings(w);
  EntryPtr entry = index_.make_entry(index);
  *response.mutable_summary() = entry->summary;
  index_.put(std::move(entry));
}

void ShapeService::get(const v1::GetRequest& request, v1::GetResponse& response) const {
  validate_id(request.id());
  std::optional<v1::ShapeRecord> record = store_.get(request.id());
  if (!record) throw Error(ErrorKind::kNotFound, "no shape '" + request.id() + "'");
  record->mutable_summary()->set_parameters_match(from_proto(record->features().parameters()) == parameters_);
  if (!request.include_features()) record->clear_features();
  *response.mutable_record() = std::move(*record);
}

void ShapeService::list(const v1::ListRequest& request, v1::ListResponse& response) const {
  validate_list(request);
  const int size = request.page_size() == 0 ? 100 : std::min(request.page_size(), 1000);
  index_.page(request.page_token(), size, response);
}

void ShapeService::remove(const v1::DeleteRequest& request, v1::DeleteResponse& response) {
  validate_id(request.id());
  if (!store_.remove(request.id())) throw Error(ErrorKind::kNotFound, "no shape '" + request.id() + "'");
  index_.erase(request.id());
  response.set_deleted(true);
}

ShapeService::ConsensusShapes ShapeService::consensus_shapes(const v1::MatchRequest& request,
                                                             const ShapeFeatures& source) const {
  ConsensusShapes out;
  out.ids.assign(request.consensus_ids().begin(), request.consensus_ids().end());
  if (request.consensus_auto()) {  // docs/design.md §3, consensus auto: the source's own neighbours
    const int k = request.consensus_auto_k() > 0 ? request.consensus_auto_k() : kConsensusAutoK;
    const std::string source_id = request.source().has_id() ? request.source().id() : std::string();
    const std::string target_id = request.target().has_id() ? request.target().id() : std::string();
    v1::RetrieveResponse hits;
    // The source is the caller's: held here without ownership.
    const RetrieveQuery query{std::shared_ptr<const ShapeFeatures>(std::shared_ptr<void>(), &source), source_id,
                              retrieval_vector(source, options_.retrieval.weights)};
    ranked_hits(query, k + 1, Chirality::kAny, options_.rerank_distortion_weight, 0, hits);
    std::vector<std::string> ranked;
    for (const v1::RetrieveHit& hit : hits.hits()) ranked.push_back(hit.id());
    out.ids = consensus_auto_collection(ranked, target_id, k);
  }
  for (const std::string& id : out.ids) {
    v1::ShapeRef ref;
    ref.set_id(id);
    out.features.push_back(resolve(ref, "consensus shape", false));
  }
  return out;
}

void ShapeService::match(const v1::MatchRequest& request, v1::MatchResponse& response) const {
  const MatchOptions options = validate_match(request, limits_);
  std::shared_ptr<const ShapeFeatures> source = resolve(request.source(), "source", request.dense());
  std::shared_ptr<const ShapeFeatures> target = resolve(request.target(), "target", request.dense());
  const auto start = Clock::now();
  const ConsensusShapes through = consensus_shapes(request, *source);
  MatchResult result;
  if (through.ids.empty()) {
    result = Matcher(options).match(*source, *target);
  } else {
    std::vector<const ShapeFeatures*> collection;
    for (const auto& x : through.features) collection.push_back(x.get());
    ConsensusMatch c = consensus_match(*source, *target, collection, options);
    result = std::move(c.match);
    if (c.consensus.through >= 0) response.set_consensus_through(through.ids[c.consensus.through]);
    response.set_consensus_support(c.consensus.support);
    response.set_direct_support(c.consensus.direct_support);
  }
  response.set_match_ms(ms_since(start));
  set_match_response(result, *source, *target, request.dense(), response);
}

// Retrieve k = 10 (any chirality) by ids spread over the store, as a client's calls would run,
// before the service answers anyone: the heap and the block cache grow to a serving node's size
// here instead of on the first clients' calls (docs/scale.md, "Warm-up at start").
void ShapeService::warm_up(int queries) {
  const auto start = Clock::now();
  for (const std::string& id : index_.spread_ids(queries)) {
    v1::RetrieveRequest request;
    request.mutable_query()->set_id(id);
    request.set_k(std::min(10, options_.max_k));
    request.set_chirality(v1::CHIRALITY_ANY);
    v1::RetrieveResponse response;
    try {
      retrieve(request, response);
    } catch (const Error&) {  // a record that does not read: its own call will say so
    }
  }
  warmup_ms_ = queries > 0 ? ms_since(start) : 0;
}

void ShapeService::stats(v1::StatsResponse& response) const {
  response.set_stored_shapes(index_.size());
  *response.mutable_parameters() = to_proto(parameters_);
}

// Inline features (srd-router: a shape stored on another shard).
std::shared_ptr<const ShapeFeatures> ShapeService::inline_features(const v1::ShapeFeatures& proto, const char* role,
                                                                   bool dense) const {
  std::shared_ptr<const ShapeFeatures> features;
  try {
    features = std::make_shared<const ShapeFeatures>(from_proto(proto));
  } catch (const Error& e) {  // from_proto reports a stored record's inconsistency as internal
    throw invalid_argument(std::string(role) + ": inconsistent inline features: " + e.what());
  }
  if (!(features->parameters == parameters_))
    throw Error(ErrorKind::kFailedPrecondition,
                std::string(role) + ": the inline features were computed with other feature parameters");
  if (dense) throw Error(ErrorKind::kFailedPrecondition, std::string(role) + ": inline features carry no dense data");
  return features;
}

std::shared_ptr<const ShapeFeatures> ShapeService::resolve(const v1::ShapeRef& ref, const char* role, bool dense,
                                                          std::vector<float>* stored_vector) const {
  if (ref.has_mesh()) {
    const PreparedMesh prepared = prepare_mesh(decode_mesh(ref.mesh(), limits_.max_vertices, role));
    FeatureOptions options = options_.features;
    options.dense_data = dense;
    return std::make_shared<const ShapeFeatures>(compute_features(prepared, options));
  }
  if (ref.has_features()) return inline_features(ref.features(), role, dense);
  validate_shape_ref(ref, role);
  const EntryPtr entry = index_.find(ref.id());
  if (!entry) throw Error(ErrorKind::kNotFound, std::string(role) + ": no shape '" + ref.id() + "'");
  if (!entry->compatible)
    throw Error(ErrorKind::kFailedPrecondition,
                std::string(role) + " '" + ref.id() + "' was computed with other feature parameters");
  std::shared_ptr<ShapeFeatures> features = stored_features(ref.id(), role, stored_vector);
  if (!dense) return features;
  std::optional<v1::DenseData> data = store_.get_dense(ref.id());
  if (!data) throw Error(ErrorKind::kNotFound, std::string(role) + ": no dense data for '" + ref.id() + "'");
  dense_distances_.attach(ref.id(), *data, *features);  // recomputed from the stored mesh (§6.7)
  return features;
}

std::shared_ptr<ShapeFeatures> ShapeService::stored_features(const std::string& id, const char* role,
                                                            std::vector<float>* stored_vector) const {
  // Deleted since the index answered: as if the index had not had it.
  auto absent = [&] { return Error(ErrorKind::kNotFound, std::string(role) + ": no shape '" + id + "'"); };
  if (stored_vector == nullptr) {
    std::optional<v1::ShapeRecord> record = store_.get(id);
    if (!record) throw absent();
    return std::make_shared<ShapeFeatures>(from_proto(record->features()));
  }
  std::optional<ShapeStore::Stored> stored = store_.get_with_index(id);
  if (!stored) throw absent();
  auto features = std::make_shared<ShapeFeatures>(from_proto(stored->record.features()));
  const auto& v = stored->index.retrieval_vector();
  if (v.size() == retrieval_vector_size(features->parameters)) stored_vector->assign(v.begin(), v.end());
  return features;
}

int heap_reserve_for(int requested, int64_t features_bytes, int64_t block_cache_bytes) {
  if (requested != kHeapReserveAuto) return requested;
  if (block_cache_bytes <= 0 || features_bytes < block_cache_bytes) return 0;
  constexpr int64_t kMb = int64_t{1} << 20;
  return static_cast<int>(std::min<int64_t>((block_cache_bytes + kMb - 1) / kMb + kServingHeapMb, 65536));
}

double reserve_heap(int mb) {
  if (mb <= 0) return 0;
  const auto start = Clock::now();
  if (&MallocExtension_SetMemoryReleaseRate != nullptr) MallocExtension_SetMemoryReleaseRate(0);
  constexpr size_t kBlock = size_t{1} << 20;
  std::vector<std::unique_ptr<char[]>> blocks;
  for (int i = 0; i < mb; ++i) {
    blocks.emplace_back(new char[kBlock]);
    std::memset(blocks.back().get(), 1, kBlock);
    asm volatile("" : : "r"(blocks.back().get()) : "memory");  // the writes stay
  }
  blocks.clear();
  return ms_since(start);
}

bool tcmalloc_linked() { return &MallocExtension_ReleaseFreeMemory != nullptr; }

void release_free_memory() {
  if (tcmalloc_linked())
    MallocExtension_ReleaseFreeMemory();  // tcmalloc (srd_allocator)
  else
    malloc_trim(0);  // glibc
}

}  // namespace srd::server
