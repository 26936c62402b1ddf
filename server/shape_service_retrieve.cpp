// ShapeService::retrieve, docs/design.md §3 retrieval: every compatible stored shape's retrieval
// vector distance to the query (core/retrieval.hpp), re-ranked by the collection (below) or
// expanded by the query's nearest stored shapes; then, in that order and in batches, one kAny
// match per candidate (core rerank: the handedness decision, the matcher's own, and the rerank
// score of the fused score), until the next candidate's distance cannot beat the k-th answer; the
// answer in handedness order (core/handedness.hpp): with SAME (MIRROR) the shapes decided to have
// the query's (the opposite) handedness first, each group by fused score. The scores are
// core/retrieval.hpp's; this file picks the candidates and encodes the answer.
//
// With a collection re-rank (ServerOptions::retrieval.collection, the default; docs/design.md
// §6.10) the expansion is replaced: the first candidates by raw distance are re-ranked by their
// own neighbours among them (core collection_reranked_distances), the rest follow in raw order.
//
// srd-router's stages (RetrieveRequest.stage, docs/design.md §6.2) are the same steps cut apart:
// NEIGHBOURS finds the query's nearest (the expansion's neighbours), CANDIDATES ranks by the
// distance expanded with the collection's neighbours (expansion_vectors) without rerank, RERANK
// matches named candidates. Each shares the code of the whole Retrieve, so a shard computes the
// very numbers one server would.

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

struct Candidate {
  EntryPtr entry;
  double raw = 0;       // retrieval distance to the query
  double distance = 0;  // expanded retrieval distance
  RerankScore rerank;
  double fused = 0;
};

bool by_distance(const Candidate& a, const Candidate& b) {
  return a.distance != b.distance ? a.distance < b.distance : a.entry->summary.id() < b.entry->summary.id();
}
bool by_raw(const Candidate& a, const Candidate& b) {
  return a.raw != b.raw ? a.raw < b.raw : a.entry->summary.id() < b.entry->summary.id();
}

// Every candidate's distance expanded by `neighbours` (core expanded_distances; none: the raw).
void expand(std::vector<Candidate>& candidates, const std::vector<const std::vector<float>*>& neighbours) {
  const int n = static_cast<int>(candidates.size());
  std::vector<double> base(n);
  for (int x = 0; x < n; ++x) base[x] = candidates[x].raw;
  std::vector<std::vector<double>> rows(neighbours.size(), std::vector<double>(n));
  for (size_t m = 0; m < neighbours.size(); ++m)
    for (int x = 0; x < n; ++x) rows[m][x] = retrieval_distance(*neighbours[m], candidates[x].entry->descriptor);
  const std::vector<double> expanded = expanded_distances(base, rows);
  for (int x = 0; x < n; ++x) candidates[x].distance = expanded[x];
}

// The candidates (in raw order) expanded by `neighbours` (core expanded_prefix: the values of
// expanded_distances), as far as the first `wanted` by expanded distance need: the rest, each
// strictly farther than those, are dropped unexpanded.
void expand_nearest(std::vector<Candidate>& candidates, const std::vector<float>& query,
                    const std::vector<const std::vector<float>*>& neighbours, int wanted) {
  std::vector<double> raw, neighbour_raw;
  std::vector<const std::vector<float>*> vectors;
  for (const Candidate& c : candidates) raw.push_back(c.raw), vectors.push_back(&c.entry->descriptor);
  for (const std::vector<float>* v : neighbours) neighbour_raw.push_back(retrieval_distance(query, *v));
  const std::vector<double> expanded = expanded_prefix(raw, vectors, neighbours, neighbour_raw, wanted);
  candidates.resize(expanded.size());
  for (size_t x = 0; x < expanded.size(); ++x) candidates[x].distance = expanded[x];
}

// The first `keep` candidates (in raw order) re-ranked by the collection (core
// collection_reranked_distances, docs/design.md §6.10; the pool is the first by (raw distance,
// id)), the rest dropped: every candidate after the pool follows it in raw order, so with keep =
// max(pool, wanted) the first `wanted` by re-ranked distance are among those kept.
void collection_rerank(std::vector<Candidate>& candidates, const CollectionRerankOptions& options, int keep) {
  candidates.resize(std::min(candidates.size(), static_cast<size_t>(keep)));
  std::vector<double> raw;
  std::vector<const std::vector<float>*> vectors;
  for (const Candidate& c : candidates) raw.push_back(c.raw), vectors.push_back(&c.entry->descriptor);
  const std::vector<double> d = collection_reranked_distances(raw, vectors, options);
  for (size_t x = 0; x < candidates.size(); ++x) candidates[x].distance = d[x];
}

void add_hit(const Candidate& c, v1::RetrieveResponse& response) {
  v1::RetrieveHit* hit = response.add_hits();
  hit->set_id(c.entry->summary.id());
  hit->set_score(c.fused);
  hit->set_prefilter_distance(c.distance);
  hit->set_retrieval_distance(c.raw);
  hit->set_mirrored(c.rerank.mirrored);
  if (std::isfinite(c.rerank.chirality_margin)) hit->set_chirality_margin(c.rerank.chirality_margin);
  if (std::isfinite(c.rerank.chirality_frame)) hit->set_chirality_frame(c.rerank.chirality_frame);
  hit->set_srd_cost(c.rerank.srd_cost);
  hit->set_distortion(c.rerank.distortion);
}

}  // namespace

void ShapeService::retrieve(const v1::RetrieveRequest& request, v1::RetrieveResponse& response) const {
  validate_retrieve(request, limits_);
  const double weight =
      request.has_rerank_distortion_weight() ? request.rerank_distortion_weight() : options_.rerank_distortion_weight;
  const RetrieveQuery query = retrieve_query(request.query(), request.query().has_mesh()       ? std::string()
                                                             : request.query().has_features() ? request.exclude_id()
                                                                                              : request.query().id());
  std::vector<std::vector<float>> expansion;
  for (const v1::RetrievalVector& v : request.expansion_vectors()) expansion.emplace_back(v.values().begin(), v.values().end());
  switch (request.stage()) {
    case v1::RETRIEVE_STAGE_NEIGHBOURS:
      if (request.query().has_mesh()) *response.mutable_query_features() = to_proto(*query.features);
      return nearest_neighbours(query, response);
    case v1::RETRIEVE_STAGE_RERANK: return rerank_ids(query, request, expansion, weight, response);
    case v1::RETRIEVE_STAGE_CANDIDATES:
      return ranked_hits(query, request.k(), from_proto(request.chirality()), weight, 0, response, &expansion,
                         /*candidates_only=*/true);
    default:
      return ranked_hits(query, request.k(), from_proto(request.chirality()), weight, request.rerank(), response,
                         expansion.empty() ? nullptr : &expansion);
  }
}

ShapeService::RetrieveQuery ShapeService::retrieve_query(const v1::ShapeRef& ref, std::string id) const {
  RetrieveQuery query;
  query.id = std::move(id);
  // The index records' vectors are computed with the default weights: a stored query's own is
  // one of them exactly when the server's weights are those.
  const bool stored = options_.retrieval.weights == RetrievalVectorWeights{};
  query.features = resolve(ref, "query", false, stored ? &query.vector : nullptr);
  if (query.vector.empty()) query.vector = retrieval_vector(*query.features, options_.retrieval.weights);
  return query;
}

// The index's prefilter (server/shape_index.hpp): the compatible shapes by retrieval distance (an
// exact scan: all of them, or the first `scan_count` when positive), or beyond the HNSW threshold
// the graph's nearest pool of them; the query expansion and the collection re-rank work within it.
static std::vector<Candidate> prefiltered(const ShapeIndex& index, const ServerOptions& options,
                                          const std::vector<float>& query, const std::string& query_id,
                                          v1::RetrieveResponse& response, int scan_count = 0) {
  const int pool = index.ann_active() ? retrieve_graph_pool(options) : scan_count;
  ShapeIndex::Prefiltered found = index.prefilter(query, query_id, pool);
  std::vector<Candidate> candidates;
  for (auto& [entry, d] : found.candidates) candidates.push_back({std::move(entry), d, d, {}, 0});
  response.set_considered(found.considered);
  response.set_incompatible(found.incompatible);
  return candidates;
}

void ShapeService::nearest_neighbours(const RetrieveQuery& query, v1::RetrieveResponse& response) const {
  std::vector<Candidate> candidates = prefiltered(index_, options_, query.vector, query.id, response);
  const RetrievalOptions& ro = options_.retrieval;
  // With a collection re-rank, its pool (srd-router re-ranks it as one server would), else the
  // query expansion's neighbours.
  const int wanted = ro.collection.method != CollectionRerank::kNone ? ro.collection.pool : ro.query_expansion;
  const int e = std::min(wanted, static_cast<int>(candidates.size()));
  std::partial_sort(candidates.begin(), candidates.begin() + e, candidates.end(), by_raw);
  for (int m = 0; m < e; ++m) {
    add_hit(candidates[m], response);
    v1::RetrieveHit& hit = *response.mutable_hits(m);
    hit.clear_srd_cost();
    hit.clear_distortion();
    const std::vector<float>& v = candidates[m].entry->descriptor;
    hit.mutable_retrieval_vector()->Assign(v.begin(), v.end());
  }
  response.set_query_expansion(ro.effective_query_expansion());
  response.set_max_rerank(options_.max_rerank);
  *response.mutable_collection_rerank() = to_proto(ro.collection);
}

void ShapeService::ranked_hits(const RetrieveQuery& query, int k, Chirality chirality, double distortion_weight,
                               int rerank_limit, v1::RetrieveResponse& response,
                               const std::vector<std::vector<float>>* given, bool candidates_only) const {
  const RetrievalOptions& ro = options_.retrieval;
  // The rerank's most, and of the candidates in ranked order those it can read: the first
  // most + 1 (the one after the last reranked bounds the rest), or the k the router asks for.
  const int most = std::min(rerank_limit > 0 ? rerank_limit : options_.max_rerank, options_.max_rerank);
  const int wanted = candidates_only ? k : most + 1;
  // The collection re-rank reads only the first max(pool, wanted) by raw distance
  // (collection_rerank), so the exact scan keeps only those.
  const bool collection = !given && ro.collection.method != CollectionRerank::kNone;
  const int keep = collection ? std::max(ro.collection.pool, wanted) : 0;
  std::vector<Candidate> candidates = prefiltered(index_, options_, query.vector, query.id, response, keep);
  const int n = static_cast<int>(candidates.size());
  const int limit = std::min(most, n);
  // Query expansion: the query's nearest stored shapes (or the given ones) vote on each
  // candidate's distance. The prefilter's candidates are in raw order (by_raw).
  std::vector<const std::vector<float>*> neighbours;
  if (given) {
    for (const std::vector<float>& v : *given) neighbours.push_back(&v);
  } else {
    const int e = std::min(ro.effective_query_expansion(), n);
    for (int m = 0; m < e; ++m) neighbours.push_back(&candidates[m].entry->descriptor);
  }
  if (!neighbours.empty()) {
    expand_nearest(candidates, query.vector, neighbours, wanted);
  } else if (collection) {
    // The whole Retrieve of one server: the collection re-rank. (srd-router's CANDIDATES stage
    // asks for the raw order: the router re-ranks the collection's pool itself.)
    collection_rerank(candidates, ro.collection, keep);
  }
  std::sort(candidates.begin(), candidates.end(), by_distance);
  if (candidates_only) {
    for (int i = 0; i < std::min(k, static_cast<int>(candidates.size())); ++i) {
      v1::RetrieveHit* hit = response.add_hits();
      hit->set_id(candidates[i].entry->summary.id());
      hit->set_prefilter_distance(candidates[i].distance);
      hit->set_retrieval_distance(candidates[i].raw);
    }
    return;
  }

  // The rerank, in batches, until the fused scores decide the first k (docs/design.md §3).
  int reranked = 0;
  std::vector<Candidate> done;
  std::vector<bool> mirrored;  // of `done`, for rerank_decided and handedness_order
  std::vector<double> fused, margin;
  while (reranked < limit) {
    // An explicit count: all at once; else what is still missing (rerank_batch, docs/design.md §6.8).
    const int batch = rerank_limit > 0
                          ? limit - reranked
                          : rerank_batch(mirrored, fused, k, chirality, candidates[reranked].distance, limit - reranked);
    std::vector<const ShapeFeatures*> features;
    std::vector<std::shared_ptr<const ShapeFeatures>> loaded(batch);
    std::vector<int> positions;
    // Their features from the store (block cache), in parallel. A candidate deleted since the
    // prefilter, or whose stored features are damaged (DATA_LOSS when asked by id), is left out.
    tbb::parallel_for(0, batch, [&](int i) {
      const std::string& id = candidates[reranked + i].entry->summary.id();
      try {
        loaded[i] = stored_features(id, "candidate");
      } catch (const Error& e) {
        if (e.kind() != ErrorKind::kNotFound && e.kind() != ErrorKind::kDataLoss) throw;
        std::fprintf(stderr, "srd-server: retrieve leaves out %s: %s\n", id.c_str(), e.what());
      }
    });
    for (int i = 0; i < batch; ++i)
      if (loaded[i]) features.push_back(loaded[i].get()), positions.push_back(reranked + i);
    const std::vector<RerankScore> scores = rerank(*query.features, features, distortion_weight);
    for (size_t i = 0; i < positions.size(); ++i) {
      Candidate& c = candidates[positions[i]];
      c.rerank = scores[i];
      c.fused = fused_score(c.distance, c.rerank, ro.rerank_weight);
      done.push_back(c);
      mirrored.push_back(c.rerank.mirrored);
      fused.push_back(c.fused);
      margin.push_back(c.rerank.chirality_margin);
    }
    reranked += batch;
    if (rerank_limit > 0) continue;  // an explicit count: rerank that many
    if (reranked >= n || rerank_decided(mirrored, fused, k, chirality, candidates[reranked].distance)) break;
  }

  response.set_reranked(reranked);
  const std::vector<int> order = handedness_order(mirrored, fused, margin, chirality);
  for (int i = 0; i < std::min(k, static_cast<int>(done.size())); ++i) add_hit(done[order[i]], response);  // left-out candidates have no hit
}

void ShapeService::rerank_ids(const RetrieveQuery& query, const v1::RetrieveRequest& request,
                              const std::vector<std::vector<float>>& expansion, double distortion_weight,
                              v1::RetrieveResponse& response) const {
  const std::vector<float>& q = query.vector;
  const int asked = request.rerank_ids_size();
  std::vector<Candidate> candidates(asked);
  std::vector<std::shared_ptr<const ShapeFeatures>> loaded(asked);
  tbb::parallel_for(0, asked, [&](int i) {
    const std::string& id = request.rerank_ids(i);
    candidates[i].entry = index_.find(id);
    if (!candidates[i].entry || !candidates[i].entry->compatible) return;
    try {
      loaded[i] = stored_features(id, "candidate");
    } catch (const Error& e) {
      if (e.kind() != ErrorKind::kNotFound && e.kind() != ErrorKind::kDataLoss) throw;
    }
    if (!loaded[i]) std::fprintf(stderr, "srd-server: retrieve leaves out %s: not stored, or damaged\n", id.c_str());
  });
  std::vector<Candidate> kept;
  std::vector<const ShapeFeatures*> features;
  for (int i = 0; i < asked; ++i)
    if (loaded[i]) {
      candidates[i].raw = retrieval_distance(q, candidates[i].entry->descriptor);
      kept.push_back(candidates[i]);
      features.push_back(loaded[i].get());
    }
  if (request.rerank_distances_size() > 0) {  // srd-router's collection re-rank: one server's distances
    for (int i = 0, kept_i = 0; i < asked; ++i)
      if (loaded[i]) kept[kept_i++].distance = request.rerank_distances(i);
  } else {
    std::vector<const std::vector<float>*> neighbours;
    for (const std::vector<float>& v : expansion) neighbours.push_back(&v);
    expand(kept, neighbours);
  }
  const std::vector<RerankScore> scores = rerank(*query.features, features, distortion_weight);
  for (size_t i = 0; i < kept.size(); ++i) {
    kept[i].rerank = scores[i];
    kept[i].fused = fused_score(kept[i].distance, kept[i].rerank, options_.retrieval.rerank_weight);
    add_hit(kept[i], response);
  }
  response.set_reranked(asked);
}

}  // namespace srd::server
