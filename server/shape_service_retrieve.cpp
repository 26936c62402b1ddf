// ShapeService::retrieve, docs/design.md §3 retrieval: prefilter every compatible stored shape by the
// global descriptor, rerank the best candidates by the matcher's answer, ties by prefilter
// distance, then id. The scores are core/retrieval.hpp's; this file picks the candidates and
// encodes the answer.

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <tbb/parallel_for.h>

#include "core/error.hpp"
#include "server/convert.hpp"
#include "core/retrieval.hpp"
#include "server/shape_service.hpp"

namespace srd::server {

void ShapeService::retrieve(const v1::RetrieveRequest& request, v1::RetrieveResponse& response) const {
  validate_retrieve(request, limits_);
  const double weight =
      request.has_rerank_distortion_weight() ? request.rerank_distortion_weight() : options_.rerank_distortion_weight;
  const Chirality chirality = from_proto(request.chirality());
  std::shared_ptr<const ShapeFeatures> query = resolve(request.query(), "query", false);
  const std::string query_id = request.query().has_mesh() ? std::string() : request.query().id();
  const GlobalDescriptor query_descriptor = global_descriptor(*query, parameters_);

  struct Candidate {
    EntryPtr entry;
    double prefilter = 0;
    RerankScore rerank;
  };
  auto by_prefilter = [](const Candidate& a, const Candidate& b) {
    return a.prefilter != b.prefilter ? a.prefilter < b.prefilter : a.entry->summary.id() < b.entry->summary.id();
  };
  // The index's prefilter: the best candidates by prefilter distance, ties by id (an exact scan,
  // or the HNSW graph's candidates beyond its threshold: server/shape_index.hpp).
  const int wanted = request.rerank() > 0 ? request.rerank() : std::max(4 * request.k(), 32);
  ShapeIndex::Prefiltered prefiltered =
      index_.prefilter(query_descriptor, chirality, query_id, std::min(wanted, options_.max_rerank));
  std::vector<Candidate> candidates;
  for (auto& [entry, distance] : prefiltered.candidates) candidates.push_back({std::move(entry), distance, {}});
  response.set_considered(prefiltered.considered);
  response.set_incompatible(prefiltered.incompatible);

  // Their features from the store (block cache), in parallel. A candidate deleted since the
  // prefilter, or whose stored features are damaged (DATA_LOSS when asked by id), is left out.
  std::vector<std::shared_ptr<const ShapeFeatures>> loaded(candidates.size());
  tbb::parallel_for(0, static_cast<int>(candidates.size()), [&](int i) {
    try {
      loaded[i] = stored_features(candidates[i].entry->summary.id(), "candidate");
    } catch (const Error& e) {
      if (e.kind() != ErrorKind::kNotFound && e.kind() != ErrorKind::kDataLoss) throw;
      std::fprintf(stderr, "srd-server: retrieve leaves out %s: %s\n", candidates[i].entry->summary.id().c_str(),
                   e.what());
    }
  });
  std::vector<const ShapeFeatures*> features;
  size_t kept = 0;
  for (size_t i = 0; i < candidates.size(); ++i)
    if (loaded[i]) {
      candidates[kept++] = std::move(candidates[i]);
      features.push_back(loaded[i].get());
    }
  candidates.resize(kept);
  const int reranked = static_cast<int>(kept);
  const std::vector<RerankScore> scores = rerank(*query, features, chirality, weight);
  for (int i = 0; i < reranked; ++i) candidates[i].rerank = scores[i];
  std::sort(candidates.begin(), candidates.end(), [&](const Candidate& a, const Candidate& b) {
    return a.rerank.score != b.rerank.score ? a.rerank.score < b.rerank.score : by_prefilter(a, b);
  });

  response.set_reranked(reranked);
  for (int i = 0; i < std::min(request.k(), reranked); ++i) {
    const Candidate& c = candidates[i];
    v1::RetrieveHit* hit = response.add_hits();
    hit->set_id(c.entry->summary.id());
    hit->set_score(c.rerank.score);
    hit->set_prefilter_distance(c.prefilter);
    hit->set_mirrored(c.rerank.mirrored);
    if (std::isfinite(c.rerank.chirality_margin)) hit->set_chirality_margin(c.rerank.chirality_margin);
    hit->set_srd_cost(c.rerank.srd_cost);
    hit->set_distortion(c.rerank.distortion);
  }
}

}  // namespace srd::server
