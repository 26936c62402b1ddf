#include "server/server.hpp"

#include <algorithm>
#include <cmath>
#include <atomic>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <shared_mutex>
#include <thread>
#include <vector>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "core/consensus.hpp"
#include "core/error.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/stopwatch.hpp"
#include "server/convert.hpp"
#include "server/shape_store.hpp"
#include "server/status.hpp"
#include "srd/v1/srd.grpc.pb.h"

namespace srd::server {
namespace {

constexpr double kBucketUpperMs[] = {0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000,
                                     std::numeric_limits<double>::infinity()};
constexpr int kNumBuckets = sizeof(kBucketUpperMs) / sizeof(kBucketUpperMs[0]);

// Request counts and latency histograms per method (the Stats RPC).
class RequestStats {
 public:
  void record(const std::string& method, bool ok, double ms) {
    std::lock_guard lock(mutex_);
    Method& m = methods_[method];
    ++m.count;
    if (!ok) ++m.errors;
    m.total_ms += ms;
    int b = 0;
    while (ms > kBucketUpperMs[b]) ++b;
    ++m.buckets[b];
  }
  void fill(v1::StatsResponse& out) const {
    std::lock_guard lock(mutex_);
    for (const auto& [name, m] : methods_) {
      v1::MethodStats* s = out.add_methods();
      s->set_method(name);
      s->set_count(m.count);
      s->set_errors(m.errors);
      s->set_total_ms(m.total_ms);
      for (int b = 0; b < kNumBuckets; ++b) {
        s->add_bucket_upper_ms(kBucketUpperMs[b]);
        s->add_bucket_count(m.buckets[b]);
      }
    }
  }

 private:
  struct Method {
    int64_t count = 0, errors = 0;
    double total_ms = 0;
    std::array<int64_t, kNumBuckets> buckets{};
  };
  mutable std::mutex mutex_;
  std::map<std::string, Method> methods_;
};

// The feature computations (DESIGN §6: one shape's pipeline in one task, many shapes in
// parallel): `workers` threads, each running its shapes inside its own one-slot task arena, so
// a shape's TBB loops run on its thread (no oversubscription, and ingestion never takes the
// threads of queries); a bounded count of computations running or queued (back-pressure).
class FeaturePool {
 public:
  FeaturePool(int workers, int limit) : limit_(limit) {
    for (int i = 0; i < std::max(1, workers); ++i)
      threads_.emplace_back([this] {
        tbb::task_arena arena(1);
        for (;;) {
          std::function<void()> work;
          {
            std::unique_lock lock(mutex_);
            ready_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
            if (queue_.empty()) return;  // stopping, and drained
            work = std::move(queue_.front());
            queue_.pop_front();
          }
          arena.execute([&] { work(); });
          std::lock_guard lock(mutex_);
          if (--in_flight_ == 0) idle_.notify_all();
        }
      });
  }
  ~FeaturePool() {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    ready_.notify_all();
    for (auto& t : threads_) t.join();
  }
  // False when `limit` computations are already running or queued.
  bool try_submit(std::function<void()> work) { return push(std::move(work), true); }
  // For streams, which bound themselves by their window.
  void submit(std::function<void()> work) { push(std::move(work), false); }
  void wait_idle() {
    std::unique_lock lock(mutex_);
    idle_.wait(lock, [&] { return in_flight_ == 0; });
  }
  int in_flight() const {
    std::lock_guard lock(mutex_);
    return in_flight_;
  }
  int workers() const { return static_cast<int>(threads_.size()); }

 private:
  bool push(std::function<void()> work, bool bounded) {
    {
      std::lock_guard lock(mutex_);
      if (bounded && in_flight_ >= limit_) return false;
      ++in_flight_;
      queue_.push_back(std::move(work));
    }
    ready_.notify_one();
    return true;
  }
  const int limit_;
  mutable std::mutex mutex_;
  std::condition_variable ready_, idle_;
  std::deque<std::function<void()>> queue_;
  int in_flight_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

// One stored shape in memory: what List, Match and Retrieve read (features without dense data).
struct IndexEntry {
  v1::ShapeSummary summary;
  ShapeFeatures features;
  bool compatible = false;     // computed with the server's parameters
  Eigen::VectorXd hks;         // global descriptor, part 1: extreme-point HKS, padded
  Eigen::VectorXd srd_mean;    // global descriptor, part 2: mean tuple SRD (k²)
};
using EntryPtr = std::shared_ptr<const IndexEntry>;

void validate_id(const std::string& id) {
  if (id.empty() || id.size() > 200) throw invalid_argument("a shape id has 1 to 200 bytes");
  for (unsigned char c : id)
    if (c < 0x20 || c == 0x7f) throw invalid_argument("shape id '" + id + "' has a control character");
}

// The service logic, free of gRPC plumbing: each call returns or throws srd::Error.
class ShapeService {
 public:
  explicit ShapeService(const ServerOptions& options)
      : options_(options), parameters_(feature_parameters(options.features)),
        store_(options.db_path, parameters_) {
    store_.for_each([&](const v1::ShapeRecord& record) {
      index_[record.summary().id()] = make_entry(record.summary(), from_proto(record.features()));
    });
    if (store_.previous_parameters() && !(*store_.previous_parameters() == parameters_))
      std::fprintf(stderr, "srd-server: the store's shapes were computed with other feature parameters; "
                           "they are reported FAILED_PRECONDITION until re-ingested\n");
  }

  const ServerOptions& options() const { return options_; }

  // The cheap part of Ingest, before any mesh work: true when answered (already stored).
  bool ingest_precheck(const v1::IngestRequest& request, v1::IngestResponse& response) const {
    validate_id(request.id());
    if (request.mesh().source_case() == v1::Mesh::SOURCE_NOT_SET)
      throw invalid_argument(request.id() + ": no mesh given");
    const EntryPtr entry = find(request.id());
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

  // Validate, compute, store as one synced batch, index. A bad mesh throws before the store.
  void ingest(const v1::IngestRequest& request, v1::IngestResponse& response) {
    if (ingest_precheck(request, response)) return;
    const auto start = Clock::now();
    const PreparedMesh prepared = prepare_mesh(decode_mesh(request.mesh(), options_.max_vertices, request.id()));
    ShapeFeatures features = compute_features(prepared, options_.features);
    v1::ShapeRecord record;
    v1::ShapeSummary& s = *record.mutable_summary();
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
    s.set_features_ms(ms_since(start));
    s.set_parameters_match(true);
    *record.mutable_features() = to_proto(features);
    store_.put(record, dense_to_proto(features, prepared.mesh));
    for (const auto& w : features.warnings) response.add_warnings(w);
    features.drop_dense_data();  // the index keeps no dense data
    EntryPtr entry = make_entry(s, std::move(features));
    *response.mutable_summary() = entry->summary;
    std::unique_lock lock(mutex_);
    index_[request.id()] = std::move(entry);
  }

  void get(const v1::GetRequest& request, v1::GetResponse& response) const {
    validate_id(request.id());
    std::optional<v1::ShapeRecord> record = store_.get(request.id());
    if (!record) throw Error(ErrorKind::kNotFound, "no shape '" + request.id() + "'");
    record->mutable_summary()->set_parameters_match(from_proto(record->features().parameters()) == parameters_);
    if (!request.include_features()) record->clear_features();
    *response.mutable_record() = std::move(*record);
  }

  void list(const v1::ListRequest& request, v1::ListResponse& response) const {
    if (request.page_size() < 0) throw invalid_argument("page_size must not be negative");
    const int size = request.page_size() == 0 ? 100 : std::min(request.page_size(), 1000);
    std::shared_lock lock(mutex_);
    auto it = request.page_token().empty() ? index_.begin() : index_.upper_bound(request.page_token());
    for (; it != index_.end() && response.shapes_size() < size; ++it) *response.add_shapes() = it->second->summary;
    if (it != index_.end() && response.shapes_size() > 0)
      response.set_next_page_token(response.shapes(response.shapes_size() - 1).id());
    response.set_total(static_cast<int64_t>(index_.size()));
  }

  void remove(const v1::DeleteRequest& request, v1::DeleteResponse& response) {
    validate_id(request.id());
    if (!store_.remove(request.id())) throw Error(ErrorKind::kNotFound, "no shape '" + request.id() + "'");
    std::unique_lock lock(mutex_);
    index_.erase(request.id());
    response.set_deleted(true);
  }

  // The stored shapes of a Match's consensus_ids (features without dense data), checked first.
  std::vector<std::shared_ptr<const ShapeFeatures>> consensus_shapes(const v1::MatchRequest& request) const {
    if (request.consensus_ids_size() > options_.max_consensus_ids)
      throw invalid_argument("at most " + std::to_string(options_.max_consensus_ids) + " consensus_ids, got " +
                             std::to_string(request.consensus_ids_size()));
    std::set<std::string> seen;
    std::vector<std::shared_ptr<const ShapeFeatures>> out;
    for (const std::string& id : request.consensus_ids()) {
      if ((request.source().has_id() && id == request.source().id()) ||
          (request.target().has_id() && id == request.target().id()))
        throw invalid_argument("consensus_ids must not name the source or the target ('" + id + "')");
      if (!seen.insert(id).second) throw invalid_argument("consensus_ids names '" + id + "' twice");
      v1::ShapeRef ref;
      ref.set_id(id);
      out.push_back(resolve(ref, "consensus shape", false));
    }
    return out;
  }

  // True when the request names an inline mesh (features computed here: pool work).
  static bool needs_features(const v1::MatchRequest& r) { return r.source().has_mesh() || r.target().has_mesh(); }
  static bool needs_features(const v1::RetrieveRequest& r) { return r.query().has_mesh(); }

  void match(const v1::MatchRequest& request, v1::MatchResponse& response) const {
    std::shared_ptr<const ShapeFeatures> source = resolve(request.source(), "source", request.dense());
    std::shared_ptr<const ShapeFeatures> target = resolve(request.target(), "target", request.dense());
    const MatchOptions options = match_options_from_proto(request);
    const std::vector<std::shared_ptr<const ShapeFeatures>> through = consensus_shapes(request);
    const auto start = Clock::now();
    MatchResult result;
    if (through.empty()) {
      result = Matcher(options).match(*source, *target);
    } else {
      std::vector<const ShapeFeatures*> collection;
      for (const auto& x : through) collection.push_back(x.get());
      ConsensusMatch c = consensus_match(*source, *target, collection, options);
      result = std::move(c.match);
      if (c.consensus.through >= 0) response.set_consensus_through(request.consensus_ids(c.consensus.through));
      response.set_consensus_support(c.consensus.support);
      response.set_direct_support(c.consensus.direct_support);
    }
    response.set_match_ms(ms_since(start));
    for (const auto& [s, t] : input_vertex_pairs(*source, *target, result.extreme)) {
      v1::Correspondence* c = response.add_extreme();
      c->set_source(s);
      c->set_target(t);
    }
    for (const auto& [s, t] : input_vertex_pairs(*source, *target, result.sparse)) {
      v1::Correspondence* c = response.add_sparse();
      c->set_source(s);
      c->set_target(t);
    }
    if (request.dense()) {  // per source INPUT vertex, −1 for vertices the preparation dropped
      const std::vector<int> dense = input_vertex_dense_map(*source, *target, result.dense);
      response.mutable_dense()->Add(dense.begin(), dense.end());
    }
    response.set_cost(result.cost);
    response.set_distortion(result.distortion);
    response.set_srd_decided(result.srd_decided);
    response.set_zoomout_start(result.zoomout_start);
    response.set_mirrored(result.chosen_candidate().mirrored);
    for (const auto& w : result.warnings) response.add_warnings(w);
  }

  // DESIGN §3 retrieval: prefilter by the global descriptor (sorted extreme-point HKS, padded to
  // max_extreme_points, plus the mean tuple SRD, L1 each, the SRD part reflected for MIRROR and
  // the smaller of both for ANY), then rerank the best candidates by the matcher's SRD cost per
  // cyclic tuple plus w times its extreme distortion, in parallel into their own slots; ties by
  // prefilter distance, then id. The SRD alone decides orientation but hardly sees limb
  // lengths, so with it alone an orientation-preserving but non-isometric map (a chiral body's
  // mirror with its left and right limbs swapped) can score like a pose (ServerOptions).
  void retrieve(const v1::RetrieveRequest& request, v1::RetrieveResponse& response) const {
    if (request.k() < 1 || request.k() > options_.max_k)
      throw invalid_argument("k must be in [1, " + std::to_string(options_.max_k) + "], got " + std::to_string(request.k()));
    if (request.rerank() < 0) throw invalid_argument("rerank must not be negative");
    const double weight = request.has_distortion_weight() ? request.distortion_weight() : options_.distortion_weight;
    if (!(weight >= 0 && std::isfinite(weight))) throw invalid_argument("distortion_weight must be finite and not negative");
    const Chirality chirality = from_proto(request.chirality());
    std::shared_ptr<const ShapeFeatures> query = resolve(request.query(), "query", false);
    const std::string query_id = request.query().has_mesh() ? std::string() : request.query().id();
    const IndexEntry query_entry = descriptor_of(*query);

    struct Candidate {
      EntryPtr entry;
      double prefilter = 0;
      double score = std::numeric_limits<double>::infinity();
      double srd_cost = std::numeric_limits<double>::infinity();
      double distortion = 0;
      bool mirrored = false;
    };
    std::vector<Candidate> candidates;
    int incompatible = 0;
    {
      std::shared_lock lock(mutex_);
      for (const auto& [id, entry] : index_) {
        if (id == query_id) continue;
        if (!entry->compatible) { ++incompatible; continue; }
        candidates.push_back({entry, prefilter_distance(query_entry, *entry, chirality)});
      }
    }
    response.set_considered(static_cast<int>(candidates.size()));
    response.set_incompatible(incompatible);
    auto by_prefilter = [](const Candidate& a, const Candidate& b) {
      return a.prefilter != b.prefilter ? a.prefilter < b.prefilter : a.entry->summary.id() < b.entry->summary.id();
    };
    std::sort(candidates.begin(), candidates.end(), by_prefilter);
    const int wanted = request.rerank() > 0 ? request.rerank() : std::max(4 * request.k(), 32);
    const int rerank = std::min({wanted, options_.max_rerank, static_cast<int>(candidates.size())});
    candidates.resize(rerank);
    MatchOptions options;
    options.chirality = chirality;
    const Matcher matcher(options);
    tbb::parallel_for(0, rerank, [&](int i) {
      Candidate& c = candidates[i];
      const MatchResult r = matcher.match(*query, c.entry->features);
      const int tuples = std::min(query->num_extreme(), c.entry->features.num_extreme());
      if (r.srd_decided) c.srd_cost = r.cost / tuples;
      c.distortion = r.distortion;
      c.score = c.srd_cost + weight * c.distortion;
      c.mirrored = r.chosen_candidate().mirrored;
    });
    std::sort(candidates.begin(), candidates.end(), [&](const Candidate& a, const Candidate& b) {
      return a.score != b.score ? a.score < b.score : by_prefilter(a, b);
    });
    response.set_reranked(rerank);
    for (int i = 0; i < std::min(request.k(), rerank); ++i) {
      v1::RetrieveHit* hit = response.add_hits();
      hit->set_id(candidates[i].entry->summary.id());
      hit->set_score(candidates[i].score);
      hit->set_prefilter_distance(candidates[i].prefilter);
      hit->set_mirrored(candidates[i].mirrored);
      hit->set_srd_cost(candidates[i].srd_cost);
      hit->set_distortion(candidates[i].distortion);
    }
  }

  void stats(v1::StatsResponse& response, const RequestStats& stats, const FeaturePool& pool) const {
    stats.fill(response);
    {
      std::shared_lock lock(mutex_);
      response.set_stored_shapes(static_cast<int64_t>(index_.size()));
    }
    response.set_ingest_in_flight(pool.in_flight());
    response.set_ingest_workers(pool.workers());
    *response.mutable_parameters() = to_proto(parameters_);
  }

 private:
  EntryPtr find(const std::string& id) const {
    std::shared_lock lock(mutex_);
    auto it = index_.find(id);
    return it == index_.end() ? nullptr : it->second;
  }

  IndexEntry descriptor_of(const ShapeFeatures& f) const {
    IndexEntry e;
    const int slots = std::max(parameters_.max_extreme_points, f.num_extreme());
    e.hks = Eigen::VectorXd::Zero(slots);
    for (int i = 0; i < f.num_extreme(); ++i) e.hks[i] = f.sparse_hks[f.extreme[i]];
    const int k = parameters_.bins, cells = k * k;
    e.srd_mean = Eigen::VectorXd::Zero(cells);
    const std::vector<float>& h = f.tuple_srds.histograms();
    if (f.tuple_srds.bins() == k && !h.empty()) {
      const size_t count = h.size() / cells;
      for (size_t i = 0; i < h.size(); ++i) e.srd_mean[static_cast<int>(i % cells)] += h[i];
      e.srd_mean /= static_cast<double>(count);
    }
    return e;
  }

  EntryPtr make_entry(v1::ShapeSummary summary, ShapeFeatures features) const {
    auto entry = std::make_shared<IndexEntry>(descriptor_of(features));
    entry->compatible = features.parameters == parameters_;
    summary.set_parameters_match(entry->compatible);
    entry->summary = std::move(summary);
    entry->features = std::move(features);
    return entry;
  }

  double prefilter_distance(const IndexEntry& q, const IndexEntry& c, Chirality chirality) const {
    const int slots = static_cast<int>(std::min(q.hks.size(), c.hks.size()));
    double hks = (q.hks.head(slots) - c.hks.head(slots)).cwiseAbs().sum() + q.hks.tail(q.hks.size() - slots).cwiseAbs().sum() +
                 c.hks.tail(c.hks.size() - slots).cwiseAbs().sum();
    const int k = parameters_.bins;
    double same = 0, mirror = 0;  // mirror: bin (i, j) ↔ (k−1−i, k−1−j), DESIGN §3
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j) {
        same += std::abs(q.srd_mean[i * k + j] - c.srd_mean[i * k + j]);
        mirror += std::abs(q.srd_mean[i * k + j] - c.srd_mean[(k - 1 - i) * k + (k - 1 - j)]);
      }
    const double srd = chirality == Chirality::kSame ? same : chirality == Chirality::kMirror ? mirror : std::min(same, mirror);
    return hks + srd;
  }

  // A stored shape's features (FAILED_PRECONDITION for other parameters), with its dense data
  // when asked; or an inline mesh's, computed for this request.
  std::shared_ptr<const ShapeFeatures> resolve(const v1::ShapeRef& ref, const char* role, bool dense) const {
    if (ref.has_mesh()) {
      const PreparedMesh prepared = prepare_mesh(decode_mesh(ref.mesh(), options_.max_vertices, role));
      FeatureOptions options = options_.features;
      options.dense_data = dense;
      return std::make_shared<const ShapeFeatures>(compute_features(prepared, options));
    }
    if (ref.ref_case() != v1::ShapeRef::kId) throw invalid_argument(std::string("no ") + role + " given");
    validate_id(ref.id());
    const EntryPtr entry = find(ref.id());
    if (!entry) throw Error(ErrorKind::kNotFound, std::string(role) + ": no shape '" + ref.id() + "'");
    if (!entry->compatible)
      throw Error(ErrorKind::kFailedPrecondition,
                  std::string(role) + " '" + ref.id() + "' was computed with other feature parameters");
    if (!dense) return std::shared_ptr<const ShapeFeatures>(entry, &entry->features);
    std::optional<v1::DenseData> data = store_.get_dense(ref.id());
    if (!data) throw Error(ErrorKind::kNotFound, std::string(role) + ": no dense data for '" + ref.id() + "'");
    auto features = std::make_shared<ShapeFeatures>(entry->features);
    attach_dense(*data, *features);
    return features;
  }

  ServerOptions options_;
  FeatureParameters parameters_;
  ShapeStore store_;
  mutable std::shared_mutex mutex_;
  std::map<std::string, EntryPtr> index_;
};

// The gRPC surface: thin handlers that decode nothing themselves, call ShapeService, map errors
// once (mapped_status) and log one line per request.
class SrdCallbackService final : public v1::Srd::CallbackService {
 public:
  SrdCallbackService(ShapeService& service, FeaturePool& pool, RequestStats& stats)
      : service_(service), pool_(pool), stats_(stats) {}

  void log(const char* method, const std::string& id, const grpc::Status& status, double ms,
           const std::string& extra = {}) {
    stats_.record(method, status.ok(), ms);
    if (!service_.options().log_requests) return;
    std::fprintf(stderr, "srd-server: %s id=%s status=%s ms=%.2f%s%s\n", method, id.c_str(),
                 status.ok() ? "OK" : code_name(status.error_code()), ms, extra.c_str(),
                 status.ok() ? "" : (" error=\"" + status.error_message() + "\"").c_str());
  }

  static const char* code_name(grpc::StatusCode code) {
    switch (code) {
      case grpc::OK: return "OK";
      case grpc::CANCELLED: return "CANCELLED";
      case grpc::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
      case grpc::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
      case grpc::NOT_FOUND: return "NOT_FOUND";
      case grpc::ALREADY_EXISTS: return "ALREADY_EXISTS";
      case grpc::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
      case grpc::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
      case grpc::INTERNAL: return "INTERNAL";
      case grpc::UNAVAILABLE: return "UNAVAILABLE";
      default: return "ERROR";
    }
  }

  // Runs `work` now (cheap calls: the store, the index, stored-feature matching).
  template <class Work>
  grpc::ServerUnaryReactor* now(grpc::CallbackServerContext* ctx, const char* method, const std::string& id, Work&& work) {
    const auto start = Clock::now();
    auto* reactor = ctx->DefaultReactor();
    const grpc::Status status = mapped_status(work);
    log(method, id, status, ms_since(start));
    reactor->Finish(status);
    return reactor;
  }

  // Runs `work` on the feature pool (mesh work), or answers RESOURCE_EXHAUSTED when it is full.
  template <class Work>
  grpc::ServerUnaryReactor* pooled(grpc::CallbackServerContext* ctx, const char* method, std::string id, Work work) {
    const auto start = Clock::now();
    auto* reactor = ctx->DefaultReactor();
    const bool queued = pool_.try_submit([this, ctx, reactor, method, id, start, work = std::move(work)] {
      const grpc::Status status = ctx->IsCancelled()
                                      ? grpc::Status(grpc::StatusCode::CANCELLED, "cancelled before the work started")
                                      : mapped_status(work);
      log(method, id, status, ms_since(start));
      reactor->Finish(status);
    });
    if (!queued) {
      const grpc::Status status(grpc::StatusCode::RESOURCE_EXHAUSTED, "feature computations at their limit; retry later");
      log(method, id, status, ms_since(start));
      reactor->Finish(status);
    }
    return reactor;
  }

  grpc::ServerUnaryReactor* Ingest(grpc::CallbackServerContext* ctx, const v1::IngestRequest* request,
                                   v1::IngestResponse* response) override {
    bool answered = false;
    const auto start = Clock::now();
    const grpc::Status pre = mapped_status([&] { answered = service_.ingest_precheck(*request, *response); });
    if (!pre.ok() || answered) {
      auto* reactor = ctx->DefaultReactor();
      log("Ingest", request->id(), pre, ms_since(start), answered ? " skipped" : "");
      reactor->Finish(pre);
      return reactor;
    }
    return pooled(ctx, "Ingest", request->id(), [this, request, response] { service_.ingest(*request, *response); });
  }

  class IngestStreamReactor;
  grpc::ServerBidiReactor<v1::IngestRequest, v1::IngestStreamResponse>* IngestStream(
      grpc::CallbackServerContext* ctx) override;

  grpc::ServerUnaryReactor* Get(grpc::CallbackServerContext* ctx, const v1::GetRequest* request,
                                v1::GetResponse* response) override {
    return now(ctx, "Get", request->id(), [&] { service_.get(*request, *response); });
  }
  grpc::ServerUnaryReactor* List(grpc::CallbackServerContext* ctx, const v1::ListRequest* request,
                                 v1::ListResponse* response) override {
    return now(ctx, "List", request->page_token(), [&] { service_.list(*request, *response); });
  }
  grpc::ServerUnaryReactor* Delete(grpc::CallbackServerContext* ctx, const v1::DeleteRequest* request,
                                   v1::DeleteResponse* response) override {
    return now(ctx, "Delete", request->id(), [&] { service_.remove(*request, *response); });
  }
  static std::string ref_name(const v1::ShapeRef& ref) { return ref.has_mesh() ? "<mesh>" : ref.id(); }
  grpc::ServerUnaryReactor* Match(grpc::CallbackServerContext* ctx, const v1::MatchRequest* request,
                                  v1::MatchResponse* response) override {
    const std::string id = ref_name(request->source()) + "->" + ref_name(request->target());
    auto work = [this, request, response] { service_.match(*request, *response); };
    // Inline meshes and consensus (2·|consensus_ids| + 1 matches) are pool work.
    const bool heavy = ShapeService::needs_features(*request) || request->consensus_ids_size() > 0;
    return heavy ? pooled(ctx, "Match", id, work) : now(ctx, "Match", id, work);
  }
  grpc::ServerUnaryReactor* Retrieve(grpc::CallbackServerContext* ctx, const v1::RetrieveRequest* request,
                                     v1::RetrieveResponse* response) override {
    auto work = [this, request, response] { service_.retrieve(*request, *response); };
    const std::string id = ref_name(request->query());
    return ShapeService::needs_features(*request) ? pooled(ctx, "Retrieve", id, work) : now(ctx, "Retrieve", id, work);
  }
  grpc::ServerUnaryReactor* Stats(grpc::CallbackServerContext* ctx, const v1::StatsRequest*,
                                  v1::StatsResponse* response) override {
    return now(ctx, "Stats", "", [&] { service_.stats(*response, stats_, pool_); });
  }

  ShapeService& service_;
  FeaturePool& pool_;
  RequestStats& stats_;
};

// Bulk ingestion: up to `stream_window` items computed at once; answers are written one at a
// time in completion order, each with its own status; no item is read while the window is full
// (back-pressure reaches the client through flow control).
class SrdCallbackService::IngestStreamReactor final
    : public grpc::ServerBidiReactor<v1::IngestRequest, v1::IngestStreamResponse> {
 public:
  IngestStreamReactor(SrdCallbackService& owner) : owner_(owner), start_(Clock::now()) {
    reading_ = true;
    StartRead(&incoming_);
  }

  void OnReadDone(bool ok) override {
    Actions actions;
    {
      std::lock_guard lock(mutex_);
      reading_ = false;
      if (!ok) {
        read_done_ = true;
      } else {
        auto request = std::make_shared<v1::IngestRequest>(std::move(incoming_));
        incoming_.Clear();
        const uint64_t sequence = next_sequence_++;
        ++in_flight_;
        owner_.pool_.submit([this, request, sequence] { process(*request, sequence); });
      }
      actions = next_actions();
    }
    run(actions);
  }

  void OnWriteDone(bool ok) override {
    Actions actions;
    {
      std::lock_guard lock(mutex_);
      writing_ = false;
      if (!ok) broken_ = true;  // the client is gone: the remaining answers are dropped
      actions = next_actions();
    }
    run(actions);
  }

  void OnDone() override {
    owner_.log("IngestStream", "", grpc::Status::OK, ms_since(start_),
               " items=" + std::to_string(next_sequence_) + " stored=" + std::to_string(stored_) +
                   " skipped=" + std::to_string(skipped_) + " failed=" + std::to_string(failed_));
    delete this;
  }

 private:
  struct Actions {
    bool read = false, write = false, finish = false;
  };

  void process(const v1::IngestRequest& request, uint64_t sequence) {
    v1::IngestStreamResponse answer;
    answer.set_sequence(sequence);
    answer.set_id(request.id());
    const auto start = Clock::now();
    const grpc::Status status = mapped_status([&] { owner_.service_.ingest(request, *answer.mutable_result()); });
    answer.set_code(status.error_code());
    answer.set_message(status.error_message());
    if (!status.ok()) answer.clear_result();
    if (owner_.service_.options().log_requests)
      std::fprintf(stderr, "srd-server: IngestStream.item id=%s status=%s ms=%.2f\n", request.id().c_str(),
                   code_name(status.error_code()), ms_since(start));
    Actions actions;
    {
      std::lock_guard lock(mutex_);
      --in_flight_;
      if (!status.ok()) ++failed_;
      else if (answer.result().skipped()) ++skipped_;
      else ++stored_;
      pending_.push_back(std::move(answer));
      actions = next_actions();
    }
    run(actions);
  }

  // Under mutex_: what to start next, with the flags set before the lock is released.
  Actions next_actions() {
    Actions a;
    if (broken_) pending_.clear();
    if (!writing_ && !pending_.empty()) {
      writing_ = true;
      outgoing_ = std::move(pending_.front());
      pending_.pop_front();
      a.write = true;
    }
    const int held = in_flight_ + static_cast<int>(pending_.size()) + (writing_ ? 1 : 0);
    if (!reading_ && !read_done_ && held < owner_.service_.options().stream_window) {
      reading_ = true;
      a.read = true;
    }
    if (read_done_ && in_flight_ == 0 && pending_.empty() && !writing_ && !finished_) {
      finished_ = true;
      a.finish = true;
    }
    return a;
  }

  void run(const Actions& a) {
    if (a.write) StartWrite(&outgoing_);
    if (a.read) StartRead(&incoming_);
    if (a.finish) Finish(grpc::Status::OK);
  }

  SrdCallbackService& owner_;
  const Clock::time_point start_;
  std::mutex mutex_;
  v1::IngestRequest incoming_;
  v1::IngestStreamResponse outgoing_;
  std::deque<v1::IngestStreamResponse> pending_;
  bool reading_ = false, read_done_ = false, writing_ = false, broken_ = false, finished_ = false;
  int in_flight_ = 0;
  uint64_t next_sequence_ = 0;
  int stored_ = 0, skipped_ = 0, failed_ = 0;
};

grpc::ServerBidiReactor<v1::IngestRequest, v1::IngestStreamResponse>* SrdCallbackService::IngestStream(
    grpc::CallbackServerContext*) {
  return new IngestStreamReactor(*this);
}

}  // namespace

struct Server::Impl {
  explicit Impl(ServerOptions o)
      : options(std::move(o)), service(options), pool(options.ingest_workers, options.max_in_flight),
        callbacks(service, pool, stats) {
    if (options.stream_window < 1 || options.max_in_flight < 1)
      throw invalid_argument("stream_window and max_in_flight must be at least 1");
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    grpc::ServerBuilder builder;
    builder.AddListeningPort(options.listen, grpc::InsecureServerCredentials(), &port);
    builder.SetMaxReceiveMessageSize(options.max_message_bytes);
    builder.SetMaxSendMessageSize(options.max_message_bytes);
    builder.RegisterService(&callbacks);
    server = builder.BuildAndStart();
    if (!server || port == 0) throw Error(ErrorKind::kFailedPrecondition, "cannot listen on " + options.listen);
  }

  ServerOptions options;
  ShapeService service;
  FeaturePool pool;
  RequestStats stats;
  SrdCallbackService callbacks;
  int port = 0;
  std::unique_ptr<grpc::Server> server;
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

Server::~Server() {
  // No new calls; running ones get the grace period, then are cancelled; queued feature
  // computations still finish (they own their reactors), then the store closes.
  impl_->server->Shutdown(std::chrono::system_clock::now() + impl_->options.shutdown_grace);
  impl_->pool.wait_idle();
  impl_->server->Wait();
}

int Server::port() const { return impl_->port; }

std::string Server::address() const {
  const std::string& listen = impl_->options.listen;
  return listen.substr(0, listen.rfind(':')) + ":" + std::to_string(impl_->port);
}

}  // namespace srd::server
