#include "core/retrieval.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd {
namespace {

// The median distance of each signature between two of the 110 SHREC'07 meshes 1-10 of each class
// (docs/retrieval.md): the scales that make the weights comparable.
constexpr double kShapeDnaScale = 5.987, kHksScale = 23.59, kGeodesicHistogramScale = 0.1608;
constexpr double kKernelSpectrumScale = 2.523, kHksQuantileScale = 3.557;
constexpr double kGeodesicHistogramRange = 3.0;  // d / mean d
constexpr double kKernelSpectrumFloor = 1e-9;    // of μ / n, before the log (and the padding)

// The largest kKernelSpectrumSize eigenvalues μ of the Gaussian affinity exp(−(d / median d)²)
// of the sparse points' geodesics, as log(μ / n), descending; log(floor) past n. All floor when
// the distances are degenerate (fewer than 2 points, or a median of 0).
std::vector<double> kernel_spectrum(const Eigen::MatrixXd& d) {
  std::vector<double> out(kKernelSpectrumSize, std::log(kKernelSpectrumFloor));
  const int n = static_cast<int>(d.rows());
  std::vector<double> upper;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b) upper.push_back(d(a, b));
  if (upper.empty()) return out;
  // The median: the middle element (and for an even count the largest below it), without sorting.
  const size_t m = upper.size();
  const auto middle = upper.begin() + static_cast<std::ptrdiff_t>(m / 2);
  std::nth_element(upper.begin(), middle, upper.end());
  const double median = m % 2 ? *middle : (*std::max_element(upper.begin(), middle) + *middle) / 2;
  if (!(median > 0)) return out;
  const Eigen::MatrixXd affinity = (-(d / median).array().square()).exp().matrix();
  const Eigen::VectorXd mu =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(affinity, Eigen::EigenvaluesOnly).eigenvalues();  // ascending
  for (int i = 0; i < std::min(n, kKernelSpectrumSize); ++i)
    out[i] = std::log(std::max(mu[n - 1 - i] / n, kKernelSpectrumFloor));
  return out;
}

// log HKS of every sparse point at the levels (j + ½) / kHksQuantiles, linear between the sorted
// values (the position q · (n − 1)); zeros without sparse points.
std::vector<double> hks_quantiles(const Eigen::VectorXd& hks) {
  std::vector<double> x(hks.size()), out(kHksQuantiles, 0.0);
  for (int i = 0; i < hks.size(); ++i) x[i] = std::log(std::max(hks[i], 1e-12));
  if (x.empty()) return out;
  std::sort(x.begin(), x.end());
  for (int j = 0; j < kHksQuantiles; ++j) {
    const double at = (j + 0.5) / kHksQuantiles * static_cast<double>(x.size() - 1);
    const size_t lo = static_cast<size_t>(at);
    const size_t hi = std::min(lo + 1, x.size() - 1);
    out[j] = x[lo] + (at - static_cast<double>(lo)) * (x[hi] - x[lo]);
  }
  return out;
}

}  // namespace

int retrieval_vector_size(const FeatureParameters& parameters) {
  return (parameters.num_eigenpairs - 1) + parameters.max_extreme_points + kGeodesicHistogramBins +
         kKernelSpectrumSize + kHksQuantiles;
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
  for (double x : kernel_spectrum(d)) v.push_back(static_cast<float>(weights.kernel_spectrum / kKernelSpectrumScale * x));
  for (double x : hks_quantiles(f.sparse_hks))
    v.push_back(static_cast<float>(weights.hks_quantiles / kHksQuantileScale * x));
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

std::vector<double> expanded_prefix(const std::vector<double>& raw, const std::vector<const std::vector<float>*>& vectors,
                                    const std::vector<const std::vector<float>*>& neighbours,
                                    const std::vector<double>& neighbour_raw, int count) {
  if (raw.size() != vectors.size() || neighbours.size() != neighbour_raw.size())
    throw invalid_argument("expanded_prefix: raw and vectors, or neighbours and neighbour_raw, of different sizes");
  if (!std::is_sorted(raw.begin(), raw.end())) throw invalid_argument("expanded_prefix: raw distances not ascending");
  const size_t n = raw.size(), wanted = static_cast<size_t>(std::max(count, 1));
  // |fl(a − b)| is within 2⁻²⁴ of |a − b| per element, so each computed L1 distance is within
  // about 6e-8 of the true one, relatively: 1e-6 keeps the bound below every computed value.
  constexpr double kSlack = 1e-6;
  auto lower_bound = [&](double r) {
    double sum = r;
    for (double q : neighbour_raw) sum += std::max(0.0, r * (1 - kSlack) - q * (1 + kSlack));
    return sum * (1 - kSlack) / static_cast<double>(neighbours.size() + 1);
  };
  std::vector<double> out;
  std::vector<double> smallest;
  for (size_t block = std::max<size_t>(2 * wanted, 64); out.size() < n; block *= 2) {
    const size_t begin = out.size(), end = std::min(n, begin + block);
    std::vector<double> base(raw.begin() + static_cast<std::ptrdiff_t>(begin), raw.begin() + static_cast<std::ptrdiff_t>(end));
    std::vector<std::vector<double>> rows(neighbours.size(), std::vector<double>(end - begin));
    for (size_t m = 0; m < neighbours.size(); ++m)
      for (size_t x = begin; x < end; ++x) rows[m][x - begin] = retrieval_distance(*neighbours[m], *vectors[x]);
    const std::vector<double> expanded = expanded_distances(base, rows);
    out.insert(out.end(), expanded.begin(), expanded.end());
    if (end == n || out.size() < wanted) continue;
    smallest = out;
    std::nth_element(smallest.begin(), smallest.begin() + static_cast<std::ptrdiff_t>(wanted - 1), smallest.end());
    if (lower_bound(raw[end]) > smallest[wanted - 1]) break;
  }
  return out;
}

namespace {

// Each member's other members by ascending distance, ties by index (the member itself left out).
std::vector<std::vector<int>> pool_order(const Eigen::MatrixXd& d) {
  const int m = static_cast<int>(d.rows());
  std::vector<std::vector<int>> order(m);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < m; ++j)
      if (j != i) order[i].push_back(j);
    std::stable_sort(order[i].begin(), order[i].end(), [&](int a, int b) { return d(i, a) < d(i, b); });
  }
  return order;
}

// N(i, k) of Zhong et al.: i itself and its k nearest.
std::vector<int> nearest_with_self(const std::vector<std::vector<int>>& order, int i, int k) {
  std::vector<int> n{i};
  n.insert(n.end(), order[i].begin(), order[i].begin() + std::min<size_t>(k, order[i].size()));
  return n;
}

// R(i, k): the members j of N(i, k) with i in N(j, k).
std::vector<int> reciprocal(const std::vector<std::vector<int>>& order, int i, int k) {
  std::vector<int> out;
  for (int j : nearest_with_self(order, i, k)) {
    const std::vector<int> back = nearest_with_self(order, j, k);
    if (std::find(back.begin(), back.end(), i) != back.end()) out.push_back(j);
  }
  return out;
}

std::vector<double> k_reciprocal(const Eigen::MatrixXd& d, const std::vector<std::vector<int>>& order,
                                 const CollectionRerankOptions& o) {
  const int m = static_cast<int>(d.rows());
  Eigen::MatrixXd scaled = d;  // each row by its largest distance, as Zhong et al.'s code
  for (int i = 0; i < m; ++i) {
    const double top = d.row(i).maxCoeff();
    if (top > 0) scaled.row(i) /= top;
  }
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(m, m);
  const int half = static_cast<int>(std::lround(o.k / 2.0));
  // Every member's R(·, k) and R(·, k/2), once: each i reads the half-size sets of its members.
  std::vector<std::vector<int>> r_k(m), r_half(m);
  for (int i = 0; i < m; ++i) r_k[i] = reciprocal(order, i, o.k), r_half[i] = reciprocal(order, i, half);
  for (int i = 0; i < m; ++i) {
    const std::vector<int>& r = r_k[i];
    std::vector<char> in(m, 0);
    for (int j : r) in[j] = 1;
    std::vector<char> expanded = in;
    for (int j : r) {
      const std::vector<int>& rj = r_half[j];
      const long shared = std::count_if(rj.begin(), rj.end(), [&](int x) { return in[x] != 0; });
      if (3 * shared > 2 * static_cast<long>(rj.size()))
        for (int x : rj) expanded[x] = 1;
    }
    double sum = 0;
    for (int j = 0; j < m; ++j)
      if (expanded[j]) sum += v(i, j) = std::exp(-scaled(i, j));
    v.row(i) /= sum;  // sum ≥ exp(0): i is in its own set
  }
  if (o.k2 > 1) {  // local query expansion over the k2 nearest, the member itself first
    Eigen::MatrixXd w(m, m);
    for (int i = 0; i < m; ++i) {
      const std::vector<int> n = nearest_with_self(order, i, o.k2 - 1);
      w.row(i).setZero();
      for (int j : n) w.row(i) += v.row(j);
      w.row(i) /= static_cast<double>(n.size());
    }
    v = w;
  }
  std::vector<double> out(m - 1);
  for (int x = 1; x < m; ++x) {
    const double shared = v.row(0).cwiseMin(v.row(x)).sum();
    const double jaccard = 1 - shared / (2 - shared);  // both rows sum to 1: Σ max = 2 − Σ min
    out[x - 1] = (1 - o.lambda) * jaccard + o.lambda * scaled(0, x);
  }
  return out;
}

std::vector<double> diffusion(const Eigen::MatrixXd& d, const std::vector<std::vector<int>>& order,
                              const CollectionRerankOptions& o) {
  const int m = static_cast<int>(d.rows());
  const int k = std::min(o.k, m - 1);
  std::vector<double> sigma(m);
  for (int i = 0; i < m; ++i) sigma[i] = d(i, order[i][k - 1]);
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(m, m);
  for (int i = 0; i < m; ++i)
    for (int r = 0; r < k; ++r) {
      const int j = order[i][r];
      const double s = sigma[i] * sigma[j];
      w(i, j) = w(j, i) = s > 0 ? std::exp(-d(i, j) * d(i, j) / s) : (d(i, j) == 0 ? 1.0 : 0.0);
    }
  const Eigen::VectorXd degree = w.rowwise().sum();
  Eigen::VectorXd inv_sqrt(m);
  for (int i = 0; i < m; ++i) inv_sqrt[i] = degree[i] > 0 ? 1 / std::sqrt(degree[i]) : 0.0;
  const Eigen::MatrixXd s = inv_sqrt.asDiagonal() * w * inv_sqrt.asDiagonal();
  const Eigen::MatrixXd a = Eigen::MatrixXd::Identity(m, m) - o.alpha * s;
  const Eigen::VectorXd f = a.partialPivLu().solve(Eigen::VectorXd::Unit(m, 0));
  const double top = f.tail(m - 1).maxCoeff();
  std::vector<double> out(m - 1);
  for (int x = 1; x < m; ++x) out[x - 1] = top > 0 ? 1 - f[x] / top : 1.0;
  return out;
}

std::vector<double> contextual(const Eigen::MatrixXd& d, const std::vector<std::vector<int>>& order,
                               const CollectionRerankOptions& o) {
  const int m = static_cast<int>(d.rows());
  const int k = std::min(o.k, m - 1);
  std::vector<double> r(m, 0.0);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < k; ++j) r[i] += d(i, order[i][j]) / k;
    r[i] = std::max(r[i], 1e-12);
  }
  std::vector<double> out(m - 1);
  for (int x = 1; x < m; ++x) out[x - 1] = d(0, x) / std::sqrt(r[0] * r[x]);
  return out;
}

}  // namespace

std::vector<double> collection_rerank(const Eigen::MatrixXd& d, const CollectionRerankOptions& o) {
  if (d.rows() != d.cols() || d.rows() < 2)
    throw invalid_argument("collection_rerank: the pool's distances must be a square matrix of the query and at "
                           "least one candidate, got " + std::to_string(d.rows()) + " x " + std::to_string(d.cols()));
  if (o.k < 1 || o.k2 < 1 || !(o.lambda >= 0 && o.lambda <= 1) || !(o.alpha >= 0 && o.alpha < 1))
    throw invalid_argument("collection_rerank: k and k2 must be at least 1, lambda in [0, 1] and alpha in [0, 1)");
  const std::vector<std::vector<int>> order = pool_order(d);
  switch (o.method) {
    case CollectionRerank::kKReciprocal: return k_reciprocal(d, order, o);
    case CollectionRerank::kDiffusion: return diffusion(d, order, o);
    case CollectionRerank::kContextual: return contextual(d, order, o);
    case CollectionRerank::kNone: break;
  }
  std::vector<double> out(d.rows() - 1);
  for (int x = 1; x < d.rows(); ++x) out[x - 1] = d(0, x);
  return out;
}

std::vector<double> collection_reranked_distances(const std::vector<double>& raw,
                                                  const std::vector<const std::vector<float>*>& vectors,
                                                  const CollectionRerankOptions& options) {
  if (raw.size() != vectors.size())
    throw invalid_argument("collection_reranked_distances: " + std::to_string(raw.size()) + " distances but " +
                           std::to_string(vectors.size()) + " vectors");
  if (options.method == CollectionRerank::kNone || raw.empty()) return raw;
  if (options.pool < 1) throw invalid_argument("collection_reranked_distances: the pool must hold at least 1 candidate");
  std::vector<int> order(raw.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return raw[a] < raw[b]; });
  const int r = std::min<int>(options.pool, static_cast<int>(raw.size()));
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(r + 1, r + 1);
  for (int a = 0; a < r; ++a) {
    d(0, a + 1) = d(a + 1, 0) = raw[order[a]];
    for (int b = a + 1; b < r; ++b)
      d(a + 1, b + 1) = d(b + 1, a + 1) = retrieval_distance(*vectors[order[a]], *vectors[order[b]]);
  }
  std::vector<double> pool = collection_rerank(d, options);
  // Ties (a Jaccard distance of 1 is common) are parted by one ulp each in the pool's order, so
  // any sort by the distance alone keeps the raw order among them.
  std::vector<int> by_value(r);
  std::iota(by_value.begin(), by_value.end(), 0);
  std::stable_sort(by_value.begin(), by_value.end(), [&](int a, int b) { return pool[a] < pool[b]; });
  for (int i = 1; i < r; ++i)
    if (pool[by_value[i]] <= pool[by_value[i - 1]])
      pool[by_value[i]] = std::nextafter(pool[by_value[i - 1]], std::numeric_limits<double>::infinity());
  const double top = *std::max_element(pool.begin(), pool.end());
  std::vector<double> out(raw.size());
  for (int a = 0; a < r; ++a) out[order[a]] = pool[a];
  for (size_t a = r; a < order.size(); ++a) out[order[a]] = top + 1 + raw[order[a]];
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
