#include "core/matcher.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <limits>
#include <numeric>
#include <optional>

#include <Eigen/Geometry>
#include <nanoflann.hpp>
#include <tbb/parallel_for.h>

#include "core/assignment.hpp"
#include "core/error.hpp"
#include "core/stopwatch.hpp"
#include "core/zoomout.hpp"

namespace srd {

// parse_match_method, match_method_name, parse_chirality, parse_tuple_set, tuple_set_name:
// core/enum_names.cpp, from its name tables.

std::vector<std::array<int, 4>> cyclic_tuples(int m) {
  std::vector<std::array<int, 4>> tuples;
  if (m < 4) return tuples;
  for (int i = 0; i < m; ++i) tuples.push_back({i, (i + 1) % m, (i + 2) % m, (i + 3) % m});
  return tuples;
}

std::vector<std::array<int, 4>> tuple_set(int m, TupleSet set) {
  if (set == TupleSet::kCyclic) return cyclic_tuples(m);
  std::vector<std::array<int, 4>> tuples;
  for (int a = 0; a < m; ++a)
    for (int b = a + 1; b < m; ++b)
      for (int c = b + 1; c < m; ++c)
        for (int d = c + 1; d < m; ++d) {
          tuples.push_back({a, b, c, d});
          tuples.push_back({a, b, d, c});
          tuples.push_back({a, c, d, b});
        }
  return tuples;
}

namespace {

// The source side of C(π), computed once per match: its tuples and their SRDs.
struct SourceTuples {
  std::vector<std::array<int, 4>> tuples;
  std::vector<Eigen::MatrixXd> histograms;
  std::vector<Eigen::MatrixXd> mirrored;

  SourceTuples(const TupleDescriptors& source, int m, TupleSet set) : tuples(tuple_set(m, set)) {
    for (const auto& t : tuples) {
      histograms.push_back(source.descriptor(t[0], t[1], t[2], t[3]));
      mirrored.push_back(mirrored_descriptor(histograms.back()));
    }
  }
};

// Σ over the cyclic tuples whose points are all assigned (assignment[i] ≥ 0) — the whole C(π)
// when every point is assigned. With kAny, the smaller of the same and mirrored totals.
double tuple_cost(const SourceTuples& source, const TupleDescriptors& target,
                  const std::vector<int>& assignment, SrdMetric metric, Chirality chirality,
                  bool* mirrored) {
  double same = 0, mirror = 0;
  Eigen::MatrixXd h;
  for (size_t i = 0; i < source.tuples.size(); ++i) {
    const auto& t = source.tuples[i];
    const std::array<int, 4> image = {assignment[t[0]], assignment[t[1]], assignment[t[2]], assignment[t[3]]};
    if (std::min({image[0], image[1], image[2], image[3]}) < 0) continue;
    target.descriptor_into(image, h);
    // Comparing H_s with mirror(H_t) is comparing mirror(H_s) with H_t: reflection is an
    // isometry of every metric here.
    if (chirality != Chirality::kMirror) same += descriptor_distance(source.histograms[i], h, metric);
    if (chirality != Chirality::kSame) mirror += descriptor_distance(source.mirrored[i], h, metric);
  }
  const bool use_mirror = chirality == Chirality::kMirror || (chirality == Chirality::kAny && mirror < same);
  if (mirrored != nullptr) *mirrored = use_mirror;
  return use_mirror ? mirror : same;
}

// The target's embedding coordinates as one candidate sees them.
Eigen::MatrixXd transformed(const Eigen::MatrixXd& y, const MatchCandidate& c) {
  Eigen::MatrixXd out(y.rows(), y.cols());
  for (Eigen::Index j = 0; j < y.cols(); ++j) out.col(j) = c.signs[j] * y.col(c.order[j]);
  return out;
}

// Orders to try: the identity and each swap of adjacent near-degenerate eigenvectors.
std::vector<std::vector<int>> candidate_orders(const Eigen::VectorXd& ls, const Eigen::VectorXd& lt,
                                               double gap) {
  const int d = static_cast<int>(lt.size());
  std::vector<int> identity(d);
  std::iota(identity.begin(), identity.end(), 0);
  std::vector<std::vector<int>> orders = {identity};
  auto close = [gap](const Eigen::VectorXd& l, int j) {
    return std::abs(l[j] - l[j + 1]) <= gap * std::max(std::abs(l[j]), std::abs(l[j + 1]));
  };
  for (int j = 0; j + 1 < d; ++j)
    if (close(ls, j) || close(lt, j)) {
      std::vector<int> order = identity;
      std::swap(order[j], order[j + 1]);
      orders.push_back(order);
    }
  return orders;
}

double row_distance(const Eigen::MatrixXd& a, Eigen::Index i, const Eigen::MatrixXd& b, Eigen::Index j) {
  return (a.row(i) - b.row(j)).norm();
}

// Nearest target row for each source row.
std::vector<int> nearest_rows(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y) {
  std::vector<int> nearest(x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index j = 0; j < y.rows(); ++j) {
      const double d = (x.row(i) - y.row(j)).squaredNorm();
      if (d < best) best = d, nearest[i] = static_cast<int>(j);
    }
  }
  return nearest;
}

// A candidate's sparse map: each source sparse point to its nearest target row in the candidate's
// embedding (or one to one, by Hungarian), the assigned extreme points (entries ≥ 0) keeping
// their assignment.
std::vector<int> sparse_map(const ShapeFeatures& source, const ShapeFeatures& target, const MatchCandidate& c,
                            const std::vector<int>& assignment, bool one_to_one) {
  const Eigen::MatrixXd& xs = source.embedding;
  const Eigen::MatrixXd yt = transformed(target.embedding, c);
  std::vector<int> image;
  if (one_to_one && xs.rows() <= yt.rows()) {
    Eigen::MatrixXd cost(xs.rows(), yt.rows());
    for (Eigen::Index i = 0; i < xs.rows(); ++i)
      for (Eigen::Index j = 0; j < yt.rows(); ++j) cost(i, j) = row_distance(xs, i, yt, j);
    image = min_cost_assignment(cost);
  } else {
    image = nearest_rows(xs, yt);
  }
  for (size_t i = 0; i < assignment.size(); ++i)
    if (assignment[i] >= 0) image[source.extreme[i]] = target.extreme[assignment[i]];
  return image;
}

// Both angle fields of each tuple at every point, as z = (u·v, n·(u × v)) of the field's two
// gradients (orientation_agreement): the source's tuples, or their images under an assignment.
// Built once per side, so each candidate's agreement is a sum over its sparse map.
struct AngleFields {
  Eigen::MatrixXcd z;  // points × 2·tuples

  AngleFields(const PointGradients& g, const std::vector<std::array<int, 4>>& tuples, const std::vector<int>* assignment)
      : z(g.normals.rows(), 2 * static_cast<Eigen::Index>(tuples.size())) {
    auto at = [&](int p) { return assignment != nullptr ? (*assignment)[p] : p; };
    for (Eigen::Index i = 0; i < z.rows(); ++i)
      for (size_t t = 0; t < tuples.size(); ++t) {
        const int a = at(tuples[t][0]), b = at(tuples[t][1]), c = at(tuples[t][2]), d = at(tuples[t][3]);
        z(i, 2 * t) = field(g, static_cast<int>(i), a, b, c, d);
        z(i, 2 * t + 1) = field(g, static_cast<int>(i), a, c, b, d);
      }
  }
  static std::complex<double> field(const PointGradients& g, int i, int a, int b, int c, int d) {
    const Eigen::Vector3f u = g.gradient(i, a, b), v = g.gradient(i, c, d);
    return {u.dot(v), g.normals.row(i).dot(u.cross(v))};
  }
  // Σ Re(z_s z̄_t) / Σ |z_s| |z_t| over the source points and their images.
  double agreement(const AngleFields& target, const std::vector<int>& image) const {
    double num = 0, den = 0;
    for (Eigen::Index i = 0; i < z.rows(); ++i) {
      const auto s = z.row(i).array(), t = target.z.row(image[i]).array();
      num += (s * t.conjugate()).real().sum();
      den += (s.abs() * t.abs()).sum();
    }
    return den > 0 ? num / den : 0;
  }
};

// The target sparse point geodesically nearest each of the given target vertices (the features'
// vertex-to-sparse distances): how the angle fields, known at the sparse points, judge a dense map
// at the images of the source's sparse points.
std::vector<int> nearest_sparse(const ShapeFeatures& target, const std::vector<int>& vertices) {
  std::vector<int> out(vertices.size());
  for (size_t i = 0; i < out.size(); ++i) {
    Eigen::Index j = 0;
    target.vertex_sparse_distances.row(vertices[i]).minCoeff(&j);
    out[i] = static_cast<int>(j);
  }
  return out;
}

// Jain-Zhang's criterion for every candidate: Σ_i min_j |x_i − S P y_j|. With
// |x − S y|² = |x|² + |y|² − 2 Σ_d s_d x_d y_d, one order's 2^d sign vectors are visited in Gray-code
// order, so each candidate changes the cross term by one dimension's product matrix: O(n²) per
// candidate instead of O(n² d), and the same sums whatever the thread count.
void embedding_costs(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y, std::vector<MatchCandidate>& candidates) {
  const int d = static_cast<int>(y.cols());
  const Eigen::VectorXd xx = x.rowwise().squaredNorm(), yy = y.rowwise().squaredNorm();
  std::vector<Eigen::MatrixXd> products(d);  // products[k](i, j) = x_i,k · y_j,k' for column k' of y
  const int per_order = 1 << d;
  for (size_t first = 0; first < candidates.size(); first += per_order) {
    const std::vector<int>& order = candidates[first].order;
    for (int k = 0; k < d; ++k) products[k] = x.col(k) * y.col(order[k]).transpose();
    Eigen::MatrixXd cross = Eigen::MatrixXd::Zero(x.rows(), y.rows());
    for (int k = 0; k < d; ++k) cross += products[k];  // all signs +1: mask 0
    int mask = 0;
    for (int step = 0; step < per_order; ++step) {
      if (step > 0) {
        const int bit = __builtin_ctz(static_cast<unsigned>(step));  // Gray code: flip one sign
        mask ^= 1 << bit;
        if (mask & (1 << bit)) cross -= 2.0 * products[bit];
        else cross += 2.0 * products[bit];
      }
      double total = 0;
      for (Eigen::Index i = 0; i < x.rows(); ++i) {
        const double best = ((-2.0 * cross.row(i)).array() + yy.transpose().array()).minCoeff() + xx[i];
        total += std::sqrt(std::max(0.0, best));
      }
      candidates[first + mask].embedding_cost = total;
    }
  }
}

// Best injective assignment of m source points into the target's points by C(π): depth-first
// with the cost of completed tuples as a bound (exact: distances are non-negative).
struct ExhaustiveSearch {
  const SourceTuples& source;
  const TupleDescriptors& target;
  SrdMetric metric;
  Chirality chirality;
  int m, n_target;
  std::vector<int> assignment, best;
  std::vector<char> used;
  double best_cost = std::numeric_limits<double>::infinity();

  void run(int depth) {
    if (chirality == Chirality::kSame || chirality == Chirality::kMirror) {
      const double partial = tuple_cost(source, target, assignment, metric, chirality, nullptr);
      if (partial >= best_cost) return;
    }
    if (depth == m) {
      const double cost = tuple_cost(source, target, assignment, metric, chirality, nullptr);
      if (cost < best_cost) best_cost = cost, best = assignment;
      return;
    }
    for (int t = 0; t < n_target; ++t) {
      if (used[t]) continue;
      used[t] = 1;
      assignment[depth] = t;
      run(depth + 1);
      assignment[depth] = -1;
      used[t] = 0;
    }
  }
};

// best_partial_assignment's search. Every distance it can need is tabled first: for each source
// 4-subset (a < b < c < d) and each of its three tuples (a,b,c,d), (a,b,d,c), (a,c,d,b) (the
// kAll tuples, in tuple_set's order), against
// each ordered tuple of distinct target points, the same (and with kAny the mirrored) distance.
// The depth-first visit then decides source points in order, each unmatched or sent to a free
// target point, adding the tuples it completes with three earlier matched points.
class PartialSearch {
 public:
  PartialSearch(const ShapeFeatures& source, const ShapeFeatures& target, const PartialAssignmentOptions& options)
      : source_(source), target_(target), options_(options), ns_(source.num_extreme()), nt_(target.num_extreme()),
        full_(std::min(ns_, nt_)), source_log_hks_(log_hks(source)), target_log_hks_(log_hks(target)) {
    // TupleSet::kAll: per 4-subset, in order, its three tuples, the first the sorted subset.
    const SourceTuples tuples(source.tuple_srds, ns_, TupleSet::kAll);
    const std::vector<Eigen::MatrixXd>& hs = tuples.histograms;
    const std::vector<Eigen::MatrixXd>& hm = tuples.mirrored;
    subset_.assign(static_cast<size_t>(ns_) * ns_ * ns_ * ns_, -1);
    for (size_t j = 0; j < tuples.tuples.size(); j += 3) {
      const std::array<int, 4>& q = tuples.tuples[j];
      subset_[((q[0] * ns_ + q[1]) * ns_ + q[2]) * ns_ + q[3]] = static_cast<int>(j / 3);
    }
    const bool same = options.chirality != Chirality::kMirror, mirror = options.chirality != Chirality::kSame;
    const size_t ordered = static_cast<size_t>(nt_) * nt_ * nt_ * nt_;
    if (same) same_.assign(hs.size() * ordered, 0.f);
    if (mirror) mirror_.assign(hs.size() * ordered, 0.f);
    tbb::parallel_for(0, nt_ * nt_, [&](int ab) {  // the target tuples' first two points
      const int t0 = ab / nt_, t1 = ab % nt_;
      if (t0 == t1) return;
      Eigen::MatrixXd h;
      for (int t2 = 0; t2 < nt_; ++t2)
        for (int t3 = 0; t3 < nt_; ++t3) {
          if (t2 == t0 || t2 == t1 || t3 == t0 || t3 == t1 || t3 == t2) continue;
          target.tuple_srds.descriptor_into({t0, t1, t2, t3}, h);
          const size_t column = ((static_cast<size_t>(t0) * nt_ + t1) * nt_ + t2) * nt_ + t3;
          for (size_t i = 0; i < hs.size(); ++i) {
            if (same) same_[i * ordered + column] = static_cast<float>(descriptor_distance(hs[i], h, options.metric));
            if (mirror) mirror_[i * ordered + column] = static_cast<float>(descriptor_distance(hm[i], h, options.metric));
          }
        }
    });
  }

  static std::vector<double> log_hks(const ShapeFeatures& f) {
    std::vector<double> out(f.num_extreme());
    for (int i = 0; i < f.num_extreme(); ++i) out[i] = std::log(std::max(f.sparse_hks[f.extreme[i]], 1e-300));
    return out;
  }

  // The best assignment; the first source point's choices (unmatched, or each target point) are
  // searched in parallel and reduced in that order, so the answer does not depend on the threads.
  std::vector<int> run(double* score, bool* mirrored) const {
    std::vector<Best> best(nt_ + 1);
    tbb::parallel_for(-1, nt_, [&](int first) {
      State state(ns_, nt_);
      Sums sums;
      if (first >= 0) {
        sums = added(state, sums, 0, first);
        state.assign(0, first);
      }
      visit(1, state, sums, best[first + 1]);
    });
    const Best* winner = &best[0];
    for (const Best& b : best)
      if (b.score < winner->score) winner = &b;
    if (score != nullptr) *score = winner->score;
    if (mirrored != nullptr) *mirrored = winner->mirrored;
    return winner->assignment;
  }

 private:
  struct Best {
    double score = std::numeric_limits<double>::infinity();
    bool mirrored = false;
    std::vector<int> assignment;
  };
  // The sums of a partial assignment, passed down by value (no drift from adding and taking back).
  struct Sums {
    double same = 0, mirror = 0, difference = 0, length = 0, hks = 0;
    int tuples = 0;
  };
  struct State {
    std::vector<int> sigma, matched;  // per source point its target (−1), the matched in order
    std::vector<char> used;
    State(int ns, int nt) : sigma(ns, -1), used(nt, 0) {}
    void assign(int i, int t) { sigma[i] = t, used[t] = 1, matched.push_back(i); }
    void undo(int i, int t) { sigma[i] = -1, used[t] = 0, matched.pop_back(); }
  };

  // The sums after matching source point i to target point t: the SRD distances of the tuples it
  // completes (same, mirrored), the distortion terms, the tuple count, the HKS difference.
  Sums added(const State& s, Sums out, int i, int t) const {
    out.hks += std::abs(source_log_hks_[i] - target_log_hks_[t]);
    const size_t ordered = static_cast<size_t>(nt_) * nt_ * nt_ * nt_;
    auto column = [&](int a, int b, int c, int d) { return ((static_cast<size_t>(a) * nt_ + b) * nt_ + c) * nt_ + d; };
    const int r = static_cast<int>(s.matched.size());
    for (int x = 0; x < r; ++x) {
      const int p = s.matched[x];
      const double ds = source_.sparse_distances(source_.extreme[p], source_.extreme[i]);
      out.difference += std::abs(ds - target_.sparse_distances(target_.extreme[s.sigma[p]], target_.extreme[t]));
      out.length += ds;
    }
    for (int x = 0; x < r; ++x)
      for (int y = x + 1; y < r; ++y)
        for (int z = y + 1; z < r; ++z) {
          const int a = s.matched[x], b = s.matched[y], c = s.matched[z];  // a < b < c < i
          const int sa = s.sigma[a], sb = s.sigma[b], sc = s.sigma[c];
          const size_t row = static_cast<size_t>(subset_[((a * ns_ + b) * ns_ + c) * ns_ + i]) * 3;
          const size_t columns[3] = {column(sa, sb, sc, t), column(sa, sb, t, sc), column(sa, sc, t, sb)};
          for (int k = 0; k < 3; ++k) {
            if (!same_.empty()) out.same += same_[(row + k) * ordered + columns[k]];
            if (!mirror_.empty()) out.mirror += mirror_[(row + k) * ordered + columns[k]];
          }
          out.tuples += 3;
        }
    return out;
  }

  void visit(int i, State& s, const Sums& sums, Best& best) const {
    const int r = static_cast<int>(s.matched.size());
    if (r + (ns_ - i) < 4) return;  // too few points left for a tuple
    if (i == ns_) {
      const bool use_mirror = options_.chirality == Chirality::kMirror ||
                              (options_.chirality == Chirality::kAny && sums.mirror < sums.same);
      const double score = (use_mirror ? sums.mirror : sums.same) / sums.tuples +
                           (sums.length > 0 ? options_.distortion_weight * sums.difference / sums.length : 0) +
                           options_.unmatched_cost * (full_ - r) + options_.hks_weight * sums.hks / r;
      if (score < best.score) best = {score, use_mirror, s.sigma};
      return;
    }
    visit(i + 1, s, sums, best);  // i unmatched
    for (int t = 0; t < nt_; ++t) {
      if (s.used[t]) continue;
      const Sums next = added(s, sums, i, t);
      s.assign(i, t);
      visit(i + 1, s, next, best);
      s.undo(i, t);
    }
  }

  const ShapeFeatures& source_;
  const ShapeFeatures& target_;
  PartialAssignmentOptions options_;
  int ns_, nt_, full_;
  std::vector<double> source_log_hks_, target_log_hks_;  // per extreme point
  std::vector<int> subset_;          // sorted 4-subset of source points → its index
  std::vector<float> same_, mirror_;  // (subset · 3 + tuple) × ordered target tuple
};

// Landmark geodesic coordinates (DESIGN §4): each vertex is described by its geodesic distances
// to matched sparse points spread over the shape (farthest-point order from the first extreme);
// a source vertex maps to the target vertex nearest in that space.
std::vector<int> dense_map(const ShapeFeatures& source, const ShapeFeatures& target,
                           const std::vector<std::pair<int, int>>& sparse_positions, int landmarks) {
  const int n = static_cast<int>(sparse_positions.size());
  const int k = std::min(landmarks, n);
  std::vector<int> chosen;  // indices into sparse_positions
  Eigen::VectorXd nearest = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  int next = source.extreme.empty() ? 0 : source.extreme[0];
  while (static_cast<int>(chosen.size()) < k) {
    chosen.push_back(next);
    for (int i = 0; i < n; ++i) nearest[i] = std::min(nearest[i], source.sparse_distances(i, next));
    Eigen::Index far;
    nearest.maxCoeff(&far);
    next = static_cast<int>(far);
  }
  Eigen::MatrixXf xs(source.num_vertices, k), xt(target.num_vertices, k);
  for (int c = 0; c < k; ++c) {
    xs.col(c) = source.vertex_sparse_distances.col(sparse_positions[chosen[c]].first);
    xt.col(c) = target.vertex_sparse_distances.col(sparse_positions[chosen[c]].second);
  }
  using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixXf, -1, nanoflann::metric_L2_Simple>;
  const Tree tree(k, std::cref(xt), 16);
  std::vector<int> image(source.num_vertices);
  tbb::parallel_for(0, source.num_vertices, [&](int v) {
    const Eigen::VectorXf q = xs.row(v).transpose();
    Eigen::Index index = 0;
    float dist = 0;
    tree.query(q.data(), 1, &index, &dist);
    image[v] = static_cast<int>(index);
  });
  return image;
}

}  // namespace

double srd_assignment_cost(const TupleDescriptors& source, const TupleDescriptors& target,
                           const std::vector<int>& assignment, SrdMetric metric,
                           Chirality chirality, bool* mirrored, TupleSet set) {
  const SourceTuples tuples(source, static_cast<int>(assignment.size()), set);
  return tuple_cost(tuples, target, assignment, metric, chirality, mirrored);
}

std::vector<int> best_partial_assignment(const ShapeFeatures& source, const ShapeFeatures& target,
                                         const PartialAssignmentOptions& options, double* score, bool* mirrored) {
  const int ns = source.num_extreme(), nt = target.num_extreme();
  if (std::min(ns, nt) < 4 || std::max(ns, nt) > options.max_points)
    throw invalid_argument("the partial extreme search needs 4 to " + std::to_string(options.max_points) +
                           " extreme points on each side (" + std::to_string(ns) + ", " + std::to_string(nt) + ")");
  if (source.tuple_srds.num_points() != ns || target.tuple_srds.num_points() != nt)
    throw invalid_argument("the partial extreme search needs the SRDs of every extreme tuple");
  return PartialSearch(source, target, options).run(score, mirrored);
}

MatchResult Matcher::match(const ShapeFeatures& source, const ShapeFeatures& target) const {
  return run(source, target, nullptr);
}

MatchResult Matcher::match(const ShapeFeatures& source, const ShapeFeatures& target,
                           const std::vector<int>& extreme_assignment) const {
  const int ns = source.num_extreme(), nt = target.num_extreme();
  if (static_cast<int>(extreme_assignment.size()) != ns)
    throw invalid_argument("the extreme assignment has " + std::to_string(extreme_assignment.size()) +
                           " entries for " + std::to_string(ns) + " source extreme points");
  std::vector<char> used(nt, 0);
  int assigned = 0;
  for (size_t i = 0; i < extreme_assignment.size(); ++i) {
    const int t = extreme_assignment[i];
    if (t < -1 || t >= nt)
      throw invalid_argument("extreme assignment entry " + std::to_string(i) + " is " + std::to_string(t) +
                             ", not −1 or a target extreme below " + std::to_string(nt));
    if (t < 0) continue;
    if (used[t]) throw invalid_argument("the extreme assignment sends two source points to target extreme " + std::to_string(t));
    used[t] = 1, ++assigned;
  }
  if (assigned < 4) throw invalid_argument("the extreme assignment needs at least 4 assigned points, has " + std::to_string(assigned));
  if (source.tuple_srds.num_points() != ns || target.tuple_srds.num_points() != nt)
    throw invalid_argument("a match with a given extreme assignment needs the SRDs of every extreme tuple");
  return run(source, target, &extreme_assignment);
}

MatchResult Matcher::run(const ShapeFeatures& source, const ShapeFeatures& target, const std::vector<int>* given) const {
  if (!(source.parameters == target.parameters))
    throw invalid_argument("the two shapes' features were computed with different parameters");
  if (options_.dense && (!source.has_dense_data() || !target.has_dense_data()))
    throw invalid_argument("a dense map needs features computed with dense data");
  const auto start = Clock::now();
  MatchResult result;
  const int ns = source.num_extreme(), nt = target.num_extreme();
  const int m = std::min(ns, nt);  // the n_s − m lowest-HKS source extremes are left out
  result.srd_decided = m >= 4;
  if (!result.srd_decided)
    result.warnings.push_back("fewer than 4 extreme points (" + std::to_string(ns) + ", " +
                              std::to_string(nt) + "): SRD cannot decide; Jain-Zhang's criterion used");
  // The partial search chooses which extremes to leave out; the others drop the lowest-HKS ones.
  const bool partial_search = options_.method == MatchMethod::kPartial && result.srd_decided &&
                              std::max(ns, nt) <= options_.max_partial_points;
  if (ns > nt && !partial_search && given == nullptr)
    result.warnings.push_back(std::to_string(ns - nt) + " lowest-HKS source extreme points left out");
  const SourceTuples tuples(source.tuple_srds, result.srd_decided ? m : 0, options_.tuples);

  const int d = static_cast<int>(target.embedding.cols());
  for (const auto& order : candidate_orders(source.embedding_eigenvalues, target.embedding_eigenvalues,
                                            options_.degenerate_gap))
    for (int mask = 0; mask < (1 << d); ++mask) {
      MatchCandidate c;
      c.order = order;
      for (int j = 0; j < d; ++j) c.signs.push_back((mask >> j) & 1 ? -1 : 1);
      result.candidates.push_back(std::move(c));
    }

  const Eigen::MatrixXd& xs = source.embedding;
  tbb::parallel_for(0, static_cast<int>(result.candidates.size()), [&](int index) {
    MatchCandidate& c = result.candidates[index];
    const Eigen::MatrixXd yt = transformed(target.embedding, c);
    Eigen::MatrixXd cost(m, nt);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < nt; ++j) cost(i, j) = row_distance(xs, source.extreme[i], yt, target.extreme[j]);
    c.extreme_target = m > 0 ? min_cost_assignment(cost) : std::vector<int>{};
    if (result.srd_decided)
      c.srd_cost = tuple_cost(tuples, target.tuple_srds, c.extreme_target, options_.metric,
                              options_.chirality, &c.mirrored);
  });
  embedding_costs(xs, target.embedding, result.candidates);
  auto argmin = [&](auto key) {
    int best = 0;
    for (int i = 1; i < static_cast<int>(result.candidates.size()); ++i)
      if (key(result.candidates[i]) < key(result.candidates[best])) best = i;
    return best;
  };
  result.jain_zhang_choice = argmin([](const MatchCandidate& c) { return c.embedding_cost; });
  result.chosen = result.srd_decided ? argmin([](const MatchCandidate& c) { return c.srd_cost; })
                                     : result.jain_zhang_choice;
  std::vector<int> extreme_assignment = result.chosen_candidate().extreme_target;
  result.cost = result.chosen_candidate().srd_cost;
  result.timings_ms["sign_search"] = ms_since(start);

  // The embeddings most consistent with an assignment found without them (exhaustive, partial):
  // the candidates with the most agreeing extremes (in index order: the ties orient_embedding
  // chooses among); chosen is the one with the smallest embedding distance of the assignment's
  // pairs, then the lower index.
  auto most_consistent = [&](const std::vector<int>& assignment) {
    std::vector<std::pair<int, double>> score(result.candidates.size());
    tbb::parallel_for(0, static_cast<int>(result.candidates.size()), [&](int index) {
      const MatchCandidate& c = result.candidates[index];
      const Eigen::MatrixXd yt = transformed(target.embedding, c);
      int agree = 0;
      double dist = 0;
      for (size_t i = 0; i < assignment.size(); ++i) {
        if (assignment[i] < 0) continue;
        if (static_cast<int>(i) < m) agree += c.extreme_target[i] == assignment[i];
        dist += row_distance(xs, source.extreme[i], yt, target.extreme[assignment[i]]);
      }
      score[index] = {-agree, dist};
    });
    result.chosen = static_cast<int>(std::min_element(score.begin(), score.end()) - score.begin());
    std::vector<int> ties;
    for (size_t i = 0; i < score.size(); ++i)
      if (score[i].first == score[result.chosen].first) ties.push_back(static_cast<int>(i));
    return ties;
  };
  std::vector<int> winners;  // the candidates that give the winning assignment (exhaustive, partial: agree most)
  if (given != nullptr) {
    extreme_assignment = *given;
    const int assigned = static_cast<int>(std::count_if(given->begin(), given->end(), [](int t) { return t >= 0; }));
    result.cost = tuple_cost(SourceTuples(source.tuple_srds, ns, TupleSet::kAll), target.tuple_srds, *given,
                             options_.metric, options_.chirality, nullptr) /
                  (assigned * (assigned - 1) * (assigned - 2) * (assigned - 3) / 8.0);  // 3 · C(r, 4) tuples
    winners = most_consistent(extreme_assignment);
  } else if (options_.method == MatchMethod::kExhaustive) {
    const auto t0 = Clock::now();
    if (!result.srd_decided || std::max(ns, nt) > options_.max_exhaustive_points) {
      result.warnings.push_back("exhaustive extreme search needs 4 to " +
                                std::to_string(options_.max_exhaustive_points) +
                                " extreme points; the sign search's answer is used");
    } else {
      ExhaustiveSearch search{tuples, target.tuple_srds, options_.metric, options_.chirality, m, nt,
                              std::vector<int>(m, -1), {}, std::vector<char>(nt, 0)};
      search.run(0);
      extreme_assignment = search.best;
      result.cost = search.best_cost;
      winners = most_consistent(extreme_assignment);
    }
    result.timings_ms["exhaustive"] = ms_since(t0);
  } else if (options_.method == MatchMethod::kPartial) {
    const auto t0 = Clock::now();
    if (!partial_search) {
      result.warnings.push_back("partial extreme search needs 4 to " + std::to_string(options_.max_partial_points) +
                                " extreme points; the sign search's answer is used");
    } else {
      const PartialAssignmentOptions partial = {options_.metric, options_.chirality, options_.partial_distortion_weight,
                                                options_.partial_unmatched_cost, options_.partial_hks_weight,
                                                options_.max_partial_points};
      extreme_assignment = best_partial_assignment(source, target, partial, &result.cost);
      const int left_out = static_cast<int>(std::count(extreme_assignment.begin(), extreme_assignment.end(), -1));
      if (left_out > 0) result.warnings.push_back(std::to_string(left_out) + " source extreme points left unmatched");
      winners = most_consistent(extreme_assignment);
    }
    result.timings_ms["partial"] = ms_since(t0);
  }

  result.distortion = extreme_distortion(source, target, extreme_assignment);
  result.extreme_assignment = extreme_assignment;
  result.extreme_assignment.resize(ns, -1);  // the sign search's covers the first m

  std::vector<int> sparse_target;  // the chosen candidate's sparse map
  if (winners.empty())
    for (size_t i = 0; i < result.candidates.size(); ++i)
      if (result.candidates[i].extreme_target == extreme_assignment) winners.push_back(static_cast<int>(i));
  const int basis = static_cast<int>(std::min(source.dense_basis.cols(), target.dense_basis.cols()));
  const bool refine = options_.dense && options_.zoomout && basis >= 8;  // by ZoomOut
  const bool orient_sparse = options_.orient_embedding && winners.size() > 1;
  // The tuples' angle fields on both sides, for orient_embedding and orient_zoomout.
  std::optional<AngleFields> fields_s, fields_t;
  if (result.srd_decided && !source.sparse_gradients.empty() && !target.sparse_gradients.empty() &&
      (orient_sparse || (refine && options_.orient_zoomout))) {
    // The tuples of the matched source extremes (partial assignments leave some out).
    std::vector<int> matched;
    for (size_t i = 0; i < extreme_assignment.size(); ++i)
      if (extreme_assignment[i] >= 0) matched.push_back(static_cast<int>(i));
    std::vector<std::array<int, 4>> agreement_tuples = tuple_set(static_cast<int>(matched.size()), options_.tuples);
    for (auto& t : agreement_tuples)
      for (int& p : t) p = matched[p];
    fields_s.emplace(source.sparse_gradients, agreement_tuples, nullptr);
    fields_t.emplace(target.sparse_gradients, agreement_tuples, &extreme_assignment);
  }
  if (orient_sparse && fields_s) {
    const auto t0 = Clock::now();
    std::vector<std::vector<int>> maps(winners.size());
    tbb::parallel_for(0, static_cast<int>(winners.size()), [&](int w) {
      MatchCandidate& c = result.candidates[winners[w]];
      maps[w] = sparse_map(source, target, c, extreme_assignment, options_.one_to_one_sparse);
      c.orientation = fields_s->agreement(*fields_t, maps[w]);
    });
    const auto best = std::max_element(winners.begin(), winners.end(), [&](int a, int b) {
      return result.candidates[a].orientation < result.candidates[b].orientation;  // ties: lower index
    });
    result.chosen = *best;
    sparse_target = std::move(maps[best - winners.begin()]);
    result.timings_ms["orient_embedding"] = ms_since(t0);
  }

  // Sparse correspondence in the chosen embedding (already made when orient_embedding chose it);
  // the extreme points keep their assignment.
  const auto t1 = Clock::now();
  if (sparse_target.empty())
    sparse_target = sparse_map(source, target, result.chosen_candidate(), extreme_assignment, options_.one_to_one_sparse);
  std::vector<std::pair<int, int>> sparse_positions;
  for (size_t i = 0; i < sparse_target.size(); ++i) {
    sparse_positions.emplace_back(static_cast<int>(i), sparse_target[i]);
    result.sparse.emplace_back(source.sparse[i], target.sparse[sparse_target[i]]);
  }
  for (size_t i = 0; i < extreme_assignment.size(); ++i)
    if (extreme_assignment[i] >= 0)
      result.extreme.emplace_back(source.extreme_vertex(static_cast<int>(i)), target.extreme_vertex(extreme_assignment[i]));
  result.timings_ms["sparse_map"] = ms_since(t1);

  if (options_.dense) {
    const auto t2 = Clock::now();
    result.dense = dense_map(source, target, sparse_positions, options_.dense_landmarks);
    result.timings_ms["dense_map"] = ms_since(t2);
    if (refine) {
      const auto t3 = Clock::now();
      const Eigen::MatrixXd source_basis = source.dense_basis.cast<double>(), target_basis = target.dense_basis.cast<double>();
      const Eigen::VectorXd source_mass = source.vertex_mass.cast<double>();
      // From 4 pairs; with orient_zoomout also from k/4 and k/2, keeping the run whose images of
      // the source's sparse points carry the angle fields best (ties: the smaller start). Only
      // the kept run's functional map is converted for every vertex.
      std::vector<int> starts = {4};
      if (options_.orient_zoomout && fields_s)
        for (int k : {basis / 4, basis / 2})
          if (k > starts.back()) starts.push_back(k);
      std::vector<Eigen::MatrixXd> maps(starts.size());
      std::vector<double> agreement(starts.size(), 0);
      tbb::parallel_for(0, static_cast<int>(starts.size()), [&](int i) {
        ZoomOutOptions zoomout;
        zoomout.k_start = starts[i];
        zoomout.k_end = basis;
        maps[i] = zoomout_functional_map(source_basis, source_mass, target_basis, result.dense, zoomout);
        if (starts.size() > 1) {
          const std::vector<int> images = functional_to_pointwise(maps[i], source_basis, target_basis, source.sparse);
          agreement[i] = fields_s->agreement(*fields_t, nearest_sparse(target, images));
        }
      });
      const auto best = std::max_element(agreement.begin(), agreement.end()) - agreement.begin();
      result.dense = functional_to_pointwise(maps[best], source_basis, target_basis);
      result.zoomout_start = starts[best];
      result.timings_ms["zoomout"] = ms_since(t3);
    }
  }
  result.timings_ms["total"] = ms_since(start);
  return result;
}

double orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                             const std::vector<std::array<int, 4>>& tuples,
                             const std::vector<int>& assignment, const std::vector<int>& sparse_target) {
  if (source.sparse_gradients.empty() || target.sparse_gradients.empty()) return 0;
  return AngleFields(source.sparse_gradients, tuples, nullptr)
      .agreement(AngleFields(target.sparse_gradients, tuples, &assignment), sparse_target);
}

double dense_orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                                   const std::vector<std::array<int, 4>>& tuples,
                                   const std::vector<int>& assignment, const std::vector<int>& dense) {
  if (target.vertex_sparse_distances.rows() == 0) return 0;
  std::vector<int> images;
  for (int v : source.sparse) images.push_back(dense.at(v));
  return orientation_agreement(source, target, tuples, assignment, nearest_sparse(target, images));
}

double extreme_distortion(const ShapeFeatures& source, const ShapeFeatures& target,
                          const std::vector<int>& assignment) {
  double difference = 0, length = 0;
  for (size_t i = 0; i < assignment.size(); ++i)
    for (size_t j = i + 1; j < assignment.size(); ++j) {
      if (assignment[i] < 0 || assignment[j] < 0) continue;
      const double ds = source.sparse_distances(source.extreme[i], source.extreme[j]);
      difference += std::abs(ds - target.sparse_distances(target.extreme[assignment[i]], target.extreme[assignment[j]]));
      length += ds;
    }
  return length > 0 ? difference / length : 0;
}

}  // namespace srd
