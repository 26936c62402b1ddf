#include "core/retrieval.hpp"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd {
namespace {

// The median distance of each signature between two of the 110 SHREC'07 meshes 1-10 of each class
// (docs/retrieval.md): the scales that make the weights comparable.
constexpr double kShapeDnaScale = 5.987, kHksScale = 23.59, kGeodesicHistogramScale = 0.1608;
constexpr double kGeodesicHistogramRange = 3.0;  // d / mean d

}  // namespace

int retrieval_vector_size(const FeatureParameters& parameters) {
  return (parameters.num_eigenpairs - 1) + parameters.max_extreme_points + kGeodesicHistogramBins;
}

std::vector<float> retrieval_vector(const ShapeFeatures& f, const RetrievalVectorWeights& weights) {
  const FeatureParameters& p = f.parameters;
  if (f.eigenvalues.size() != p.num_eigenpairs || f.num_extreme() > p.max_extreme_points)
    throw invalid_argument("retrieval_vector: the features do not have their parameters' sizes");
  std::vector<float> v;
  v.reserve(retrieval_vector_size(p));
  for (int i = 1; i < p.num_eigenpairs; ++i)
    v.push_back(static_cast<float>(weights.shape_dna / kShapeDnaScale * std::log(std::max(f.eigenvalues[i], 1e-12))));
  for (int i = 0; i < p.max_extreme_points; ++i)
    v.push_back(i < f.num_extreme() ? static_cast<float>(weights.hks / kHksScale * f.sparse_hks[f.extreme[i]]) : 0.f);
  std::vector<double> h(kGeodesicHistogramBins, 0.0);
  const Eigen::MatrixXd& d = f.sparse_distances;
  double sum = 0;
  int pairs = 0;
  for (int a = 0; a < d.rows(); ++a)
    for (int b = a + 1; b < d.cols(); ++b) sum += d(a, b), ++pairs;
  if (pairs > 0 && sum > 0) {
    const double mean = sum / pairs;
    for (int a = 0; a < d.rows(); ++a)
      for (int b = a + 1; b < d.cols(); ++b) {
        const int bin = static_cast<int>(d(a, b) / mean / kGeodesicHistogramRange * kGeodesicHistogramBins);
        h[std::clamp(bin, 0, kGeodesicHistogramBins - 1)] += 1.0 / pairs;
      }
  }
  for (double x : h) v.push_back(static_cast<float>(weights.geodesic_histogram / kGeodesicHistogramScale * x));
  return v;
}

double retrieval_distance(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) throw invalid_argument("retrieval_distance: vectors of different sizes");
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d += std::abs(a[i] - b[i]);
  return d;
}

std::vector<double> expanded_distances(const std::vector<double>& query_distances,
                                       const std::vector<std::vector<double>>& neighbour_distances) {
  std::vector<double> out = query_distances;
  for (const std::vector<double>& n : neighbour_distances) {
    if (n.size() != out.size()) throw invalid_argument("expanded_distances: rows of different sizes");
    for (size_t x = 0; x < out.size(); ++x) out[x] += n[x];
  }
  for (double& x : out) x /= static_cast<double>(neighbour_distances.size() + 1);
  return out;
}

double shape_dna_distance(const ShapeFeatures& a, const ShapeFeatures& b, ShapeDna variant) {
  const int m = static_cast<int>(std::min(a.eigenvalues.size(), b.eigenvalues.size()));
  double d = 0;
  for (int i = 1; i < m; ++i) {
    const double x = variant == ShapeDna::kLog ? std::log(a.eigenvalues[i]) : a.eigenvalues[i] / i;
    const double y = variant == ShapeDna::kLog ? std::log(b.eigenvalues[i]) : b.eigenvalues[i] / i;
    d += (x - y) * (x - y);
  }
  return std::sqrt(d);
}

double fused_score(double distance, const RerankScore& rerank, double rerank_weight) {
  return rerank_weight == 0 ? distance : distance + rerank_weight * rerank.score;
}

int rerank_missing(const std::vector<bool>& mirrored, const std::vector<double>& fused, int k, Chirality chirality,
                   double next) {
  if (mirrored.size() != fused.size()) throw invalid_argument("rerank_missing: mirrored and fused differ in size");
  int below = 0;
  for (size_t i = 0; i < fused.size(); ++i) {
    const bool wanted = chirality == Chirality::kAny || mirrored[i] == (chirality == Chirality::kMirror);
    below += wanted && fused[i] <= next;
  }
  return std::max(0, k - below);
}

bool rerank_decided(const std::vector<bool>& mirrored, const std::vector<double>& fused, int k, Chirality chirality,
                    double next) {
  return rerank_missing(mirrored, fused, k, chirality, next) == 0;
}

int rerank_batch(const std::vector<bool>& mirrored, const std::vector<double>& fused, int k, Chirality chirality,
                 double next, int remaining) {
  return std::min(std::max(1, rerank_missing(mirrored, fused, k, chirality, next)), remaining);
}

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

MatchOptions rerank_match_options() {
  MatchOptions options;
  options.chirality = Chirality::kAny;
  return options;
}

std::vector<RerankScore> rerank(const ShapeFeatures& query, const std::vector<const ShapeFeatures*>& candidates,
                                double rerank_distortion_weight) {
  const Matcher matcher(rerank_match_options());
  std::vector<RerankScore> scores(candidates.size());
  tbb::parallel_for(0, static_cast<int>(candidates.size()), [&](int i) {
    const ShapeFeatures& candidate = *candidates[i];
    // The match's decision alone: its fields are match()'s, bit for bit (docs/design.md §6.8).
    const MatchDecision r = matcher.decide(query, candidate);
    RerankScore& s = scores[i];
    if (r.srd_decided) s.srd_cost = r.cost / std::min(query.num_extreme(), candidate.num_extreme());
    s.distortion = r.distortion;
    s.score = s.srd_cost + rerank_distortion_weight * s.distortion;
    s.mirrored = r.mirrored;  // false when SRD cannot decide (the Match RPC's `mirrored`)
    s.chirality_margin = r.chirality_margin;
    s.chirality_frame = r.chirality_frame;
  });
  return scores;
}

}  // namespace srd
