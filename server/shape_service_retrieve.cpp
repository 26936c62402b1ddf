// ShapeService::retrieve, docs/design.md §3 retrieval: every compatible stored shape's retrieval
// vector distance to the query (core/retrieval.hpp), expanded by the query's nearest stored
// shapes; then, in that order and in batches, kAny matches that add the rerank score (the fused
// score), until the next candidate's distance cannot beat the k-th answer; the answer in
// handedness order (core/handedness.hpp): with SAME (MIRROR) the shapes decided to have the
// query's (the opposite) handedness first, each group by fused score. The scores are
// core/retrieval.hpp's; this file picks the candidates and encodes the answer.

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <tbb/parallel_for.h>

#include "core/consensus_auto.hpp"
#include "core/error.hpp"
#include "core/handedness.hpp"
#include "core/retrieval.hpp"
#include "server/convert.hpp"
#include "server/shape_service.hpp"

namespace srd::server {
namespace {

// Matched per step: enough to keep the cores busy, few enough that a clear answer stops early.
constexpr int kRerankBatch = 8;

struct Candidate {
  EntryPtr entry;
  double distance = 0;  // expanded retrieval distance
  RerankScore rerank;
  double fused = 0;
};

// Whether the candidates reranked so far decide the first k answers: `next` is the distance of
// the first candidate not matched yet, below every fused score it could reach.
bool decided(const std::vector<Candidate>& reranked, int k, Chirality chirality, double next) {
  int below = 0;
  for (const Candidate& c : reranked) {
    const bool wanted = chirality == Chirality::kAny || c.rerank.mirrored == (chirality == Chirality::kMirror);
    below += wanted && c.fused <= next;
  }
  return below >= k;
}

}  // namespace

void ShapeService::retrieve(const v1::RetrieveRequest& request, v1::RetrieveResponse& response) const {
  validate_retrieve(request, limits_);
  const double weight =
      request.has_rerank_distortion_weight() ? request.rerank_distortion_weight() : options_.rerank_distortion_weight;
  std::shared_ptr<const ShapeFeatures> query = resolve(request.query(), "query", false);
  const std::string query_id = request.query().has_mesh() ? std::string() : request.query().id();
  ranked_hits(*query, query_id, request.k(), from_proto(request.chirality()), weight, request.rerank(), response);
}

void ShapeService::ranked_hits(const ShapeFeatures& query, const std::string& query_id, int k, Chirality chirality,
                               double distortion_weight, int rerank_limit, v1::RetrieveResponse& response) const {
  const RetrievalOptions& ro = options_.retrieval;
  const std::vector<float> q = retrieval_vector(query, ro.weights);
  // The index's prefilter (server/shape_index.hpp): every compatible shape by retrieval distance
  // (an exact scan), or beyond the HNSW threshold the graph's nearest pool of them; the query
  // expansion below works within that pool.
  const int pool = index_.ann_active() ? std::max(4 * options_.max_rerank, 1024) : 0;
  ShapeIndex::Prefiltered prefiltered = index_.prefilter(q, query_id, pool);
  std::vector<Candidate> candidates;
  for (auto& [entry, d] : prefiltered.candidates) candidates.push_back({std::move(entry), d, {}, 0});
  const int n = static_cast<int>(candidates.size());
  response.set_considered(prefiltered.considered);
  response.set_incompatible(prefiltered.incompatible);
  auto by_distance = [](const Candidate& a, const Candidate& b) {
    return a.distance != b.distance ? a.distance < b.distance : a.entry->summary.id() < b.entry->summary.id();
  };
  // Query expansion: the query's nearest stored shapes vote on every candidate's distance
  // (core/consensus_auto.hpp, the evaluation's order too). Sorted first, so that its ties to the
  // lower position are ties by id.
  std::sort(candidates.begin(), candidates.end(), by_distance);
  if (ro.query_expansion > 0 && n > 0) {
    std::vector<double> base(n);
    std::vector<const std::vector<float>*> vectors(n);
    for (int x = 0; x < n; ++x) base[x] = candidates[x].distance, vectors[x] = &candidates[x].entry->descriptor;
    const std::vector<double> expanded = query_expanded_distances(base, vectors, ro.query_expansion);
    for (int x = 0; x < n; ++x) candidates[x].distance = expanded[x];
    std::sort(candidates.begin(), candidates.end(), by_distance);
  }

  // The rerank, in batches, until the fused scores decide the first k (docs/design.md §3).
  const int limit = std::min({rerank_limit > 0 ? rerank_limit : options_.max_rerank, options_.max_rerank, n});
  const double rerank_weight = ro.rerank_weight;
  int reranked = 0;
  std::vector<Candidate> done;
  while (reranked < limit) {
    const int batch = std::min(kRerankBatch, limit - reranked);
    // Their features from the store (block cache), in parallel. A candidate deleted since the
    // prefilter, or whose stored features are damaged (DATA_LOSS when asked by id), is left out.
    std::vector<std::shared_ptr<const ShapeFeatures>> loaded(batch);
    tbb::parallel_for(0, batch, [&](int i) {
      const std::string& id = candidates[reranked + i].entry->summary.id();
      try {
        loaded[i] = stored_features(id, "candidate");
      } catch (const Error& e) {
        if (e.kind() != ErrorKind::kNotFound && e.kind() != ErrorKind::kDataLoss) throw;
        std::fprintf(stderr, "srd-server: retrieve leaves out %s: %s\n", id.c_str(), e.what());
      }
    });
    std::vector<const ShapeFeatures*> features;
    std::vector<int> positions;
    for (int i = 0; i < batch; ++i)
      if (loaded[i]) features.push_back(loaded[i].get()), positions.push_back(reranked + i);
    const std::vector<RerankScore> scores = rerank(query, features, Chirality::kAny, distortion_weight);
    for (size_t i = 0; i < positions.size(); ++i) {
      Candidate& c = candidates[positions[i]];
      c.rerank = scores[i];
      c.fused = fused_score(c.distance, c.rerank, rerank_weight);
      done.push_back(c);
    }
    reranked += batch;
    if (rerank_limit > 0) continue;  // an explicit count: rerank that many
    if (reranked >= n || decided(done, k, chirality, candidates[reranked].distance)) break;
  }

  std::vector<bool> mirrored;
  std::vector<double> fused;
  for (const Candidate& c : done) mirrored.push_back(c.rerank.mirrored), fused.push_back(c.fused);
  response.set_reranked(reranked);
  const std::vector<int> order = handedness_order(mirrored, fused, chirality);
  for (int i = 0; i < std::min(k, static_cast<int>(done.size())); ++i) {  // left-out candidates have no hit
    const Candidate& c = done[order[i]];
    v1::RetrieveHit* hit = response.add_hits();
    hit->set_id(c.entry->summary.id());
    hit->set_score(c.fused);
    hit->set_prefilter_distance(c.distance);
    hit->set_mirrored(c.rerank.mirrored);
    if (std::isfinite(c.rerank.chirality_margin)) hit->set_chirality_margin(c.rerank.chirality_margin);
    hit->set_srd_cost(c.rerank.srd_cost);
    hit->set_distortion(c.rerank.distortion);
  }
}

}  // namespace srd::server
