#include "core/retrieval.hpp"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

namespace srd {

GlobalDescriptor global_descriptor(const ShapeFeatures& f, const FeatureParameters& parameters) {
  GlobalDescriptor d;
  d.bins = parameters.bins;
  const int slots = std::max(parameters.max_extreme_points, f.num_extreme());
  d.hks = Eigen::VectorXd::Zero(slots);
  for (int i = 0; i < f.num_extreme(); ++i) d.hks[i] = f.sparse_hks[f.extreme[i]];
  const int k = parameters.bins, cells = k * k;
  d.srd_mean = Eigen::VectorXd::Zero(cells);
  const std::vector<float>& h = f.tuple_srds.histograms();
  if (f.tuple_srds.bins() == k && !h.empty()) {
    const size_t count = h.size() / cells;
    for (size_t i = 0; i < h.size(); ++i) d.srd_mean[static_cast<int>(i % cells)] += h[i];
    d.srd_mean /= static_cast<double>(count);
  }
  return d;
}

double prefilter_distance(const GlobalDescriptor& q, const GlobalDescriptor& c, Chirality chirality) {
  const int slots = static_cast<int>(std::min(q.hks.size(), c.hks.size()));
  double hks = (q.hks.head(slots) - c.hks.head(slots)).cwiseAbs().sum() + q.hks.tail(q.hks.size() - slots).cwiseAbs().sum() +
               c.hks.tail(c.hks.size() - slots).cwiseAbs().sum();
  const int k = q.bins;
  double same = 0, mirror = 0;  // mirror: bin (i, j) ↔ (k−1−i, k−1−j), docs/design.md §3
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      same += std::abs(q.srd_mean[i * k + j] - c.srd_mean[i * k + j]);
      mirror += std::abs(q.srd_mean[i * k + j] - c.srd_mean[(k - 1 - i) * k + (k - 1 - j)]);
    }
  const double srd = chirality == Chirality::kSame ? same : chirality == Chirality::kMirror ? mirror : std::min(same, mirror);
  return hks + srd;
}

std::vector<RerankScore> rerank(const ShapeFeatures& query, const std::vector<const ShapeFeatures*>& candidates,
                                Chirality chirality, double rerank_distortion_weight) {
  MatchOptions options;
  options.chirality = chirality;
  const Matcher matcher(options);
  std::vector<RerankScore> scores(candidates.size());
  tbb::parallel_for(0, static_cast<int>(candidates.size()), [&](int i) {
    const ShapeFeatures& candidate = *candidates[i];
    const MatchResult r = matcher.match(query, candidate);
    RerankScore& s = scores[i];
    const int tuples = std::min(query.num_extreme(), candidate.num_extreme());
    if (r.srd_decided) s.srd_cost = r.cost / tuples;
    s.distortion = r.distortion;
    s.score = s.srd_cost + rerank_distortion_weight * s.distortion;
    s.mirrored = r.chosen_candidate().mirrored;
    s.chirality_margin = r.chirality_margin;
  });
  return scores;
}

}  // namespace srd
