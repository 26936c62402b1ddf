#include "core/matcher.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <string>

#include <nanoflann.hpp>
#include <tbb/parallel_for.h>

#include "core/assignment.hpp"
#include "core/error.hpp"
#include "core/orientation_consistency.hpp"
#include "core/protrusion_frame.hpp"
#include "core/stopwatch.hpp"
#include "core/zoomout.hpp"

namespace srd {

// parse_match_method and match_method_name: core/enum_names.cpp, from its name tables.

namespace {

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
  // (a.row(i) − b.row(j)).norm() as Eigen sums a row of a column-major matrix, dimension by
  // dimension in order: the same doubles, without the expression's overhead (the sign search
  // calls it m · n_t times per candidate).
  double sum = 0;
  for (Eigen::Index k = 0; k < a.cols(); ++k) {
    const double d = a(i, k) - b(j, k);
    sum += d * d;  // 0 + d₀² is d₀²: Eigen's sum starts from its first term
  }
  return std::sqrt(sum);
}

// Nearest target row for each source row. The rows are read as contiguous columns of the
// transposes, and each squared distance summed dimension by dimension in order, as Eigen sums a
// row of a column-major matrix: the same numbers, so the same ties (docs/design.md §6.8).
std::vector<int> nearest_rows(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y) {
  const Eigen::MatrixXd xt = x.transpose(), yt = y.transpose();
  const Eigen::Index d = x.cols();
  std::vector<int> nearest(x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    const double* a = xt.col(i).data();
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index j = 0; j < y.rows(); ++j) {
      const double* b = yt.col(j).data();
      double dist = 0;  // 0 + e₀ = e₀: squares are never −0
      for (Eigen::Index k = 0; k < d; ++k) dist += (a[k] - b[k]) * (a[k] - b[k]);
      if (dist < best) best = dist, nearest[i] = static_cast<int>(j);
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

// Jain-Zhang's criterion for every candidate: Σ_i min_j |x_i − S P y_j|. With
// |x − S y|² = |x|² + |y|² − 2 Σ_d s_d x_d y_d, one order's 2^d sign vectors are visited in Gray-code
// order, so each candidate changes the cross term by one dimension's product matrix: O(n²) per
// candidate instead of O(n² d), and the same sums whatever the thread count. The cross term is
// held target × source, so each source point's minimum runs down a contiguous column (the same
// products and sums element by element as source × target, so the same bits; docs/design.md §6.8).
void embedding_costs(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y, std::vector<MatchCandidate>& candidates) {
  const int d = static_cast<int>(y.cols());
  const Eigen::VectorXd xx = x.rowwise().squaredNorm(), yy = y.rowwise().squaredNorm();
  std::vector<Eigen::MatrixXd> products(d);  // products[k](j, i) = y_j,k' · x_i,k for column k' of y
  const int per_order = 1 << d;
  Eigen::MatrixXd cross(y.rows(), x.rows());
  for (size_t first = 0; first < candidates.size(); first += per_order) {
    const std::vector<int>& order = candidates[first].order;
    for (int k = 0; k < d; ++k) products[k] = y.col(order[k]) * x.col(k).transpose();
    cross.setZero();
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
        const double best = ((-2.0 * cross.col(i)).array() + yy.array()).minCoeff() + xx[i];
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

// Landmark geodesic coordinates (docs/design.md §4): each vertex is described by its geodesic distances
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


// The mean over the assigned source extremes of |log HKS_s(e) − log HKS_t(π(e))|: the
// protrusions' sizes (best_partial_assignment's HKS term).
double hks_difference(const ShapeFeatures& source, const ShapeFeatures& target, const std::vector<int>& assignment) {
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < assignment.size(); ++i) {
    if (assignment[i] < 0) continue;
    const double hs = source.sparse_hks[source.extreme[i]], ht = target.sparse_hks[target.extreme[assignment[i]]];
    if (hs > 0 && ht > 0) sum += std::abs(std::log(hs) - std::log(ht)), ++n;
  }
  return n > 0 ? sum / n : 0.0;
}

// ---- The stages of a match: each returns what it decided; Matcher::run strings them together.

// Stage 1, the sign search (docs/design.md §4): every candidate embedding (each near-degenerate order,
// each sign vector), its extreme assignment by Hungarian on embedding distances and that
// assignment's C(π); the candidate with the lowest C(π), or Jain-Zhang's when the SRD cannot
// decide (fewer than 4 extremes a side: `tuples` then holds none).
struct SignSearch {
  std::vector<MatchCandidate> candidates;
  int jain_zhang_choice = -1;
  int chosen = -1;
};

// A candidate's C(π) (and with kAny its decision scores) from its extreme assignment alone.
void score_assignment(const ShapeFeatures& source, const ShapeFeatures& target, const SourceTuples& tuples,
                      const MatchOptions& options, MatchCandidate& c) {
  if (options.chirality == Chirality::kAny) {
    int counted = 0;
    const ChiralCosts both = chiral_tuple_costs(tuples, target.tuple_srds, c.extreme_target, options.metric, &counted);
    const double shared = options.chirality_distortion_weight * extreme_distortion(source, target, c.extreme_target) +
                          options.chirality_hks_weight * hks_difference(source, target, c.extreme_target);
    c.same_cost = both.same, c.mirror_cost = both.mirror;
    c.same_score = both.same / std::max(counted, 1) + shared;
    c.mirror_score = both.mirror / std::max(counted, 1) + shared;
    c.mirrored = c.mirror_score < c.same_score;
    c.srd_cost = c.mirrored ? both.mirror : both.same;
  } else {
    c.srd_cost = tuple_cost(tuples, target.tuple_srds, c.extreme_target, options.metric, options.chirality, &c.mirrored);
  }
}

// Every candidate scored by score_assignment. Many candidates share an assignment (they differ in
// signs the extremes do not see), and the score is a function of the assignment: each distinct
// one is scored once, in parallel, and copied to the others — the same numbers (docs/design.md §6.8).
void score_candidates(const ShapeFeatures& source, const ShapeFeatures& target, const SourceTuples& tuples,
                      const MatchOptions& options, std::vector<MatchCandidate>& candidates) {
  std::map<std::vector<int>, int> first;  // assignment → the first candidate giving it
  std::vector<int> owner(candidates.size()), distinct;
  for (size_t i = 0; i < candidates.size(); ++i) {
    const auto [at, added] = first.emplace(candidates[i].extreme_target, static_cast<int>(i));
    if (added) distinct.push_back(static_cast<int>(i));
    owner[i] = at->second;
  }
  tbb::parallel_for(0, static_cast<int>(distinct.size()),
                    [&](int u) { score_assignment(source, target, tuples, options, candidates[distinct[u]]); });
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (owner[i] == static_cast<int>(i)) continue;
    MatchCandidate& c = candidates[i];
    const MatchCandidate& o = candidates[owner[i]];
    c.srd_cost = o.srd_cost, c.mirrored = o.mirrored;
    c.same_cost = o.same_cost, c.mirror_cost = o.mirror_cost, c.same_score = o.same_score, c.mirror_score = o.mirror_score;
  }
}

// `jain_zhang_wanted`: compute Jain-Zhang's criterion (MatchCandidate::embedding_cost,
// jain_zhang_choice) even where the SRD decides; where it cannot, the criterion chooses and is
// always computed. Without it jain_zhang_choice stays −1.
SignSearch sign_search(const ShapeFeatures& source, const ShapeFeatures& target, const SourceTuples& tuples, int m,
                       bool srd_decided, const MatchOptions& options, bool jain_zhang_wanted) {
  const bool jain_zhang = jain_zhang_wanted || !srd_decided;
  SignSearch out;
  std::vector<MatchCandidate>& candidates = out.candidates;
  const int nt = target.num_extreme();
  const int d = static_cast<int>(target.embedding.cols());
  for (const auto& order : candidate_orders(source.embedding_eigenvalues, target.embedding_eigenvalues,
                                            options.degenerate_gap))
    for (int mask = 0; mask < (1 << d); ++mask) {
      MatchCandidate c;
      c.order = order;
      for (int j = 0; j < d; ++j) c.signs.push_back((mask >> j) & 1 ? -1 : 1);
      candidates.push_back(std::move(c));
    }

  const Eigen::MatrixXd& xs = source.embedding;
  // Only the extremes' rows enter the assignment: copied once, each candidate transforms those
  // (the same doubles, so the same costs as transforming the whole embedding).
  Eigen::MatrixXd source_extremes(m, xs.cols()), target_extremes(nt, target.embedding.cols());
  for (int i = 0; i < m; ++i) source_extremes.row(i) = xs.row(source.extreme[i]);
  for (int j = 0; j < nt; ++j) target_extremes.row(j) = target.embedding.row(target.extreme[j]);
  tbb::parallel_for(0, static_cast<int>(candidates.size()), [&](int index) {
    MatchCandidate& c = candidates[index];
    const Eigen::MatrixXd yt = transformed(target_extremes, c);
    Eigen::MatrixXd cost(m, nt);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < nt; ++j) cost(i, j) = row_distance(source_extremes, i, yt, j);
    c.extreme_target = m > 0 ? min_cost_assignment(cost) : std::vector<int>{};
  });
  if (srd_decided) score_candidates(source, target, tuples, options, candidates);
  if (jain_zhang) embedding_costs(xs, target.embedding, candidates);
  auto argmin = [&](auto key) {  // ties: the lower index
    int best = 0;
    for (int i = 1; i < static_cast<int>(candidates.size()); ++i)
      if (key(candidates[i]) < key(candidates[best])) best = i;
    return best;
  };
  out.jain_zhang_choice = jain_zhang ? argmin([](const MatchCandidate& c) { return c.embedding_cost; }) : -1;
  if (!srd_decided) out.chosen = out.jain_zhang_choice;
  else if (options.chirality == Chirality::kAny)  // the decision score of the comparison it won
    out.chosen = argmin([](const MatchCandidate& c) { return std::min(c.same_score, c.mirror_score); });
  else out.chosen = argmin([](const MatchCandidate& c) { return c.srd_cost; });
  return out;
}

// Stage 2, the extreme assignment: the sign search's own, the exhaustive or partial search's, or
// a given one; with the candidate the sparse map starts from and the candidates that agree with
// the assignment (among which orient_embedding chooses; the chosen one is among them).
struct AssignmentDecision {
  std::vector<int> assignment;  // per source extreme its target or −1 (the sign search's: the first m)
  double cost = 0;              // MatchResult::cost
  int chosen = -1;
  std::vector<int> winners;
  std::vector<std::string> warnings;
  // Chirality kAny: the decision and the best cost under each comparison (MatchResult::chirality_margin).
  bool mirrored = false;
  double best_same = std::numeric_limits<double>::quiet_NaN();
  double best_mirror = std::numeric_limits<double>::quiet_NaN();
};

// The sign search's answer; the winners are the candidates that give its assignment.
AssignmentDecision sign_search_assignment(const SignSearch& search) {
  const MatchCandidate& chosen = search.candidates[search.chosen];
  AssignmentDecision out{chosen.extreme_target, chosen.srd_cost, search.chosen, {}, {}};
  for (size_t i = 0; i < search.candidates.size(); ++i)
    if (search.candidates[i].extreme_target == out.assignment) out.winners.push_back(static_cast<int>(i));
  out.mirrored = chosen.mirrored;
  for (const MatchCandidate& c : search.candidates) {  // NaN unless kAny: fmin keeps the number
    out.best_same = std::fmin(out.best_same, c.same_score);
    out.best_mirror = std::fmin(out.best_mirror, c.mirror_score);
  }
  return out;
}

// For an assignment found without the embeddings (exhaustive, partial, given): the candidates
// with the most agreeing extremes among the first m (in index order: the ties orient_embedding
// chooses among) as winners; chosen is the one with the smallest embedding distance of the
// assignment's pairs, then the lower index.
AssignmentDecision most_consistent(const ShapeFeatures& source, const ShapeFeatures& target,
                                   const std::vector<MatchCandidate>& candidates, int m, std::vector<int> assignment,
                                   double cost) {
  std::vector<std::pair<int, double>> score(candidates.size());
  const Eigen::MatrixXd& xs = source.embedding;
  tbb::parallel_for(0, static_cast<int>(candidates.size()), [&](int index) {
    const MatchCandidate& c = candidates[index];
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
  AssignmentDecision out{std::move(assignment), cost, -1, {}, {}};
  out.chosen = static_cast<int>(std::min_element(score.begin(), score.end()) - score.begin());
  for (size_t i = 0; i < score.size(); ++i)
    if (score[i].first == score[out.chosen].first) out.winners.push_back(static_cast<int>(i));
  return out;
}

// A given assignment (Matcher::match checked it), its cost the mean SRD distance over every tuple
// (TupleSet::kAll) of its assigned points.
AssignmentDecision given_assignment(const ShapeFeatures& source, const ShapeFeatures& target,
                                    const SignSearch& search, int m, const std::vector<int>& given,
                                    const MatchOptions& options) {
  const int assigned = static_cast<int>(std::count_if(given.begin(), given.end(), [](int t) { return t >= 0; }));
  const SourceTuples all(source.tuple_srds, source.num_extreme(), TupleSet::kAll);
  const double tuples = assigned * (assigned - 1) * (assigned - 2) * (assigned - 3) / 8.0;  // 3 · C(r, 4)
  bool mirrored = false;
  const double cost = tuple_cost(all, target.tuple_srds, given, options.metric, options.chirality, &mirrored) / tuples;
  AssignmentDecision out = most_consistent(source, target, search.candidates, m, given, cost);
  if (options.chirality == Chirality::kAny) {
    const ChiralCosts both = chiral_tuple_costs(all, target.tuple_srds, given, options.metric);
    out.mirrored = mirrored, out.best_same = both.same / tuples, out.best_mirror = both.mirror / tuples;
  }
  return out;
}

// MatchMethod::kExhaustive: the injective assignment of the first m source extremes with the
// lowest C(π) (4 to max_exhaustive_points a side; else the sign search's, with a warning).
AssignmentDecision exhaustive_assignment(const ShapeFeatures& source, const ShapeFeatures& target,
                                         const SignSearch& search, const SourceTuples& tuples, int m,
                                         bool srd_decided, const MatchOptions& options) {
  const int nt = target.num_extreme();
  if (!srd_decided || std::max(source.num_extreme(), nt) > options.max_exhaustive_points) {
    AssignmentDecision out = sign_search_assignment(search);
    out.warnings.push_back("exhaustive extreme search needs 4 to " + std::to_string(options.max_exhaustive_points) +
                           " extreme points; the sign search's answer is used");
    return out;
  }
  auto best = [&](Chirality chirality) {
    ExhaustiveSearch exhaustive{tuples, target.tuple_srds, options.metric, chirality, m, nt,
                                std::vector<int>(m, -1), {}, std::vector<char>(nt, 0)};
    exhaustive.run(0);
    return exhaustive;
  };
  if (options.chirality != Chirality::kAny) {
    ExhaustiveSearch found = best(options.chirality);
    return most_consistent(source, target, search.candidates, m, std::move(found.best), found.best_cost);
  }
  // kAny: each comparison searched on its own (each prunes by its own bound), the better kept.
  ExhaustiveSearch same = best(Chirality::kSame), mirror = best(Chirality::kMirror);
  const bool mirrored = mirror.best_cost < same.best_cost;
  ExhaustiveSearch& won = mirrored ? mirror : same;
  AssignmentDecision out = most_consistent(source, target, search.candidates, m, std::move(won.best), won.best_cost);
  out.mirrored = mirrored, out.best_same = same.best_cost, out.best_mirror = mirror.best_cost;
  return out;
}

// Whether MatchMethod::kPartial's search runs (4 to partial.max_points extremes a side); the
// other methods drop the lowest-HKS source extremes instead.
bool partial_search_runs(const ShapeFeatures& source, const ShapeFeatures& target, bool srd_decided,
                         const MatchOptions& options) {
  return options.method == MatchMethod::kPartial && srd_decided &&
         std::max(source.num_extreme(), target.num_extreme()) <= options.partial.max_points;
}

// MatchMethod::kPartial: best_partial_assignment with the match's metric and chirality (else the
// sign search's, with a warning).
AssignmentDecision partial_assignment(const ShapeFeatures& source, const ShapeFeatures& target,
                                      const SignSearch& search, int m, bool srd_decided, const MatchOptions& options) {
  if (!partial_search_runs(source, target, srd_decided, options)) {
    AssignmentDecision out = sign_search_assignment(search);
    out.warnings.push_back("partial extreme search needs 4 to " + std::to_string(options.partial.max_points) +
                           " extreme points; the sign search's answer is used");
    return out;
  }
  // kAny: each comparison searched on its own, the better kept.
  const bool any = options.chirality == Chirality::kAny;
  const PartialAssignment first = best_partial_assignment(source, target, options.metric,
                                                          any ? Chirality::kSame : options.chirality, options.partial);
  PartialAssignment mirror;
  if (any) mirror = best_partial_assignment(source, target, options.metric, Chirality::kMirror, options.partial);
  const bool mirrored = any && mirror.score < first.score;
  const PartialAssignment& best = mirrored ? mirror : first;
  AssignmentDecision out = most_consistent(source, target, search.candidates, m, best.assignment, best.score);
  if (any) out.mirrored = mirrored, out.best_same = first.score, out.best_mirror = mirror.score;
  const int left_out = static_cast<int>(std::count(best.assignment.begin(), best.assignment.end(), -1));
  if (left_out > 0) out.warnings.push_back(std::to_string(left_out) + " source extreme points left unmatched");
  return out;
}

// The given assignment, else the method's.
AssignmentDecision decide_assignment(const ShapeFeatures& source, const ShapeFeatures& target,
                                     const SignSearch& search, const SourceTuples& tuples, int m, bool srd_decided,
                                     const std::vector<int>* given, const MatchOptions& options) {
  if (given != nullptr) return given_assignment(source, target, search, m, *given, options);
  switch (options.method) {
    case MatchMethod::kExhaustive: return exhaustive_assignment(source, target, search, tuples, m, srd_decided, options);
    case MatchMethod::kPartial: return partial_assignment(source, target, search, m, srd_decided, options);
    case MatchMethod::kPaper: break;
  }
  return sign_search_assignment(search);
}

// The angle fields of the tuples of the assignment's matched source extremes (a partial
// assignment leaves some out), on both sides: what orient_embedding and orient_zoomout compare.
SparseAngleFields assignment_fields(const ShapeFeatures& source, const ShapeFeatures& target,
                                    const std::vector<int>& assignment, TupleSet set) {
  std::vector<int> matched;
  for (size_t i = 0; i < assignment.size(); ++i)
    if (assignment[i] >= 0) matched.push_back(static_cast<int>(i));
  std::vector<std::array<int, 4>> tuples = tuple_set(static_cast<int>(matched.size()), set);
  for (auto& t : tuples)
    for (int& p : t) p = matched[p];
  return SparseAngleFields(source, target, tuples, assignment);
}

// Stage 3, orient the embedding: among the winners (which C(π) cannot tell apart), the candidate
// whose sparse map carries the angle fields best (ties: the lower index), with that sparse map and
// every winner's agreement.
struct EmbeddingChoice {
  int chosen = -1;
  std::vector<int> sparse_target;  // the chosen candidate's sparse map
  std::vector<double> orientation;  // per winner, MatchCandidate::orientation
};

EmbeddingChoice orient_embedding(const ShapeFeatures& source, const ShapeFeatures& target,
                                 const std::vector<MatchCandidate>& candidates, const AssignmentDecision& decision,
                                 const SparseAngleFields& fields, bool one_to_one) {
  const std::vector<int>& winners = decision.winners;
  std::vector<std::vector<int>> maps(winners.size());
  EmbeddingChoice out;
  out.orientation.resize(winners.size());
  tbb::parallel_for(0, static_cast<int>(winners.size()), [&](int w) {
    maps[w] = sparse_map(source, target, candidates[winners[w]], decision.assignment, one_to_one);
    out.orientation[w] = fields.agreement(maps[w]);
  });
  const auto best = std::max_element(out.orientation.begin(), out.orientation.end()) - out.orientation.begin();
  out.chosen = winners[best];
  out.sparse_target = std::move(maps[best]);
  return out;
}

// Stage 4's output: a sparse map (target sparse position per source sparse point) and an extreme
// assignment as vertex pairs (MatchResult::sparse, ::extreme), and the sparse map as position
// pairs for the dense map.
struct Correspondences {
  std::vector<std::pair<int, int>> sparse, extreme, sparse_positions;
};

Correspondences correspondences(const ShapeFeatures& source, const ShapeFeatures& target,
                                const std::vector<int>& sparse_target, const std::vector<int>& assignment) {
  Correspondences out;
  for (size_t i = 0; i < sparse_target.size(); ++i) {
    out.sparse_positions.emplace_back(static_cast<int>(i), sparse_target[i]);
    out.sparse.emplace_back(source.sparse[i], target.sparse[sparse_target[i]]);
  }
  for (size_t i = 0; i < assignment.size(); ++i)
    if (assignment[i] >= 0)
      out.extreme.emplace_back(source.extreme_vertex(static_cast<int>(i)), target.extreme_vertex(assignment[i]));
  return out;
}

// Stage 6, refinement by ZoomOut up to `basis` pairs, from 4 pairs; with `fields` (orient_zoomout)
// also from basis/4 and basis/2, keeping the run whose images of the source's sparse points carry
// the angle fields best (ties: the smaller start). Only the kept run's functional map is
// converted for every vertex.
struct ZoomOutRun {
  std::vector<int> dense;
  int start = 0;
};

ZoomOutRun refine_by_zoomout(const ShapeFeatures& source, const ShapeFeatures& target, const std::vector<int>& dense,
                             int basis, const SparseAngleFields* fields) {
  const Eigen::MatrixXd source_basis = source.dense_basis.cast<double>(), target_basis = target.dense_basis.cast<double>();
  const Eigen::VectorXd source_mass = source.vertex_mass.cast<double>();
  std::vector<int> starts = {4};
  if (fields != nullptr)
    for (int k : {basis / 4, basis / 2})
      if (k > starts.back()) starts.push_back(k);
  std::vector<Eigen::MatrixXd> maps(starts.size());
  std::vector<double> agreement(starts.size(), 0);
  tbb::parallel_for(0, static_cast<int>(starts.size()), [&](int i) {
    ZoomOutOptions zoomout;
    zoomout.k_start = starts[i];
    zoomout.k_end = basis;
    maps[i] = zoomout_functional_map(source_basis, source_mass, target_basis, dense, zoomout);
    if (starts.size() > 1) {
      const std::vector<int> images = functional_to_pointwise(maps[i], source_basis, target_basis, source.sparse);
      agreement[i] = fields->agreement(nearest_sparse(target, images));
    }
  });
  const auto best = std::max_element(agreement.begin(), agreement.end()) - agreement.begin();
  return {functional_to_pointwise(maps[best], source_basis, target_basis), starts[best]};
}

// MatchResult::chirality_margin from the best orientation-preserving and orientation-reversing costs.
double chirality_margin(double same, double mirror) {
  const double sum = same + mirror;
  return sum > 0 ? std::abs(same - mirror) / sum : 0.0;
}

void require(bool ok, const std::string& message) {
  if (!ok) throw invalid_argument("match option " + message);
}

// The assignment the protrusion frame is read on (MatchOptions::chirality_frame_cyclic,
// docs/design.md §4.6): among the cyclic-order assignments of the extremes the match's assignment
// pairs, the lowest
// min(same, mirror) / tuples + chirality_distortion_weight · distortion + chirality_hks_weight · HKS
// difference over every tuple (TupleSet::kAll) of the assigned extremes, ties to the first; the
// match's own assignment without them (no sparse positions, no SRDs of every extreme tuple) or with
// the option off.
std::vector<int> frame_assignment(const ShapeFeatures& source, const ShapeFeatures& target,
                                  const std::vector<int>& assignment, const MatchOptions& options) {
  if (!options.chirality_frame_cyclic || source.tuple_srds.num_points() != source.num_extreme() ||
      target.tuple_srds.num_points() != target.num_extreme())
    return assignment;
  const std::vector<CyclicAssignment> cyclic =
      cyclic_order_assignments(source, target, assignment, options.chirality_frame_base);
  if (cyclic.empty()) return assignment;
  const SourceTuples all(source.tuple_srds, source.num_extreme(), TupleSet::kAll);
  int best = 0;
  double lowest = std::numeric_limits<double>::infinity();
  // Every cyclic-order assignment assigns the same extremes, so the same tuples count for each:
  // the first's count. A later one is given up once its partial score (the same expression over
  // the partial sums, never above its whole score) reaches the lowest: it could not be below it.
  int tuples = 0;
  for (int i = 0; i < static_cast<int>(cyclic.size()); ++i) {  // 2m of them: no parallel loop
    const std::vector<int>& a = cyclic[i].assignment;
    const double distortion = options.chirality_distortion_weight * extreme_distortion(source, target, a),
                 hks = options.chirality_hks_weight * hks_difference(source, target, a);
    auto score = [&](const ChiralCosts& c, int counted) {
      return std::min(c.same, c.mirror) / std::max(counted, 1) + distortion + hks;
    };
    int counted = 0;
    const ChiralCosts both = chiral_tuple_costs_until(
        all, target.tuple_srds, a, options.metric,
        [&](const ChiralCosts& partial) { return i > 0 && score(partial, tuples) >= lowest; }, &counted);
    if (counted < 0) continue;  // given up: not below the lowest
    if (i == 0) tuples = counted;
    if (const double whole = score(both, counted); whole < lowest) lowest = whole, best = i;
  }
  return cyclic[best].assignment;
}

// Chirality kAny: below MatchOptions::chirality_frame_margin the SRD cannot tell, and the protrusion
// frame decides (docs/design.md §4.4, §4.6): its agreement ρ on frame_assignment, mirrored when
// ρ < 0; NaN where it does not decide (a larger margin, no sparse positions, ρ undefined or 0).
// `used` gets the assignment it was read on where it decides.
double frame_decision(const ShapeFeatures& source, const ShapeFeatures& target, const MatchResult& result,
                      const MatchOptions& options, std::vector<int>& used) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (!(result.chirality_margin < options.chirality_frame_margin)) return kNaN;
  std::vector<int> assignment = frame_assignment(source, target, result.extreme_assignment, options);
  const double rho = protrusion_frame_agreement(source, target, assignment, options.chirality_frame_base);
  if (!std::isfinite(rho) || rho == 0) return kNaN;
  used = std::move(assignment);
  return rho;
}

// The limbs' frame (MatchOptions::limb_frame_side, docs/design.md §4.7): for a kSame / kMirror sign
// search, when the chosen assignment's frame ρ has the sign opposite to the one the chirality asks
// for, the candidate giving the lowest-C(π) assignment whose ρ has that sign, if its C(π) is within
// chirality_frame_margin of the chosen one's; else the chosen candidate. `rho` gets ρ of the
// returned candidate's assignment (NaN: not measurable, no sparse positions).
int limb_frame_choice(const ShapeFeatures& source, const ShapeFeatures& target, const SignSearch& search,
                      const MatchOptions& options, double& rho) {
  const int ns = source.num_extreme();
  const double wanted = options.chirality == Chirality::kMirror ? -1.0 : 1.0;
  auto frame = [&](const std::vector<int>& first_m) {
    std::vector<int> a = first_m;
    a.resize(ns, -1);
    return protrusion_frame_agreement(source, target, a, options.chirality_frame_base, options.limb_frame_side);
  };
  const MatchCandidate& chosen = search.candidates[search.chosen];
  rho = frame(chosen.extreme_target);
  if (!(rho * wanted < 0)) return search.chosen;  // the wanted sign, 0 or NaN: kept
  // The distinct assignments by ascending C(π), ties to the first candidate giving them.
  std::map<std::vector<int>, int> first;
  for (int i = 0; i < static_cast<int>(search.candidates.size()); ++i)
    first.emplace(search.candidates[i].extreme_target, i);
  std::vector<std::pair<double, int>> order;
  for (const auto& [assignment, i] : first)
    if (i != search.chosen && assignment != chosen.extreme_target) order.emplace_back(search.candidates[i].srd_cost, i);
  std::sort(order.begin(), order.end());
  for (const auto& [cost, i] : order) {
    const double sum = cost + chosen.srd_cost;
    if (!(sum > 0) || (cost - chosen.srd_cost) / sum >= options.chirality_frame_margin) break;
    const double r = frame(search.candidates[i].extreme_target);
    if (r * wanted > 0) {
      rho = r;
      return i;
    }
  }
  return search.chosen;
}

}  // namespace

void MatchOptions::validate() const {
  require(method == MatchMethod::kPaper || method == MatchMethod::kExhaustive || method == MatchMethod::kPartial,
          "method is " + std::to_string(static_cast<int>(method)) + ", not a MatchMethod");
  require(metric == SrdMetric::kL1 || metric == SrdMetric::kL2 || metric == SrdMetric::kChiSquared,
          "metric is " + std::to_string(static_cast<int>(metric)) + ", not an SrdMetric");
  require(chirality == Chirality::kSame || chirality == Chirality::kMirror || chirality == Chirality::kAny,
          "chirality is " + std::to_string(static_cast<int>(chirality)) + ", not a Chirality");
  require(tuples == TupleSet::kCyclic || tuples == TupleSet::kAll,
          "tuples is " + std::to_string(static_cast<int>(tuples)) + ", not a TupleSet");
  require(std::isfinite(degenerate_gap) && degenerate_gap >= 0,
          "degenerate_gap is " + std::to_string(degenerate_gap) + "; it must be finite and ≥ 0");
  require(std::isfinite(chirality_distortion_weight) && chirality_distortion_weight >= 0,
          "chirality_distortion_weight is " + std::to_string(chirality_distortion_weight) + "; it must be finite and ≥ 0");
  require(std::isfinite(chirality_hks_weight) && chirality_hks_weight >= 0,
          "chirality_hks_weight is " + std::to_string(chirality_hks_weight) + "; it must be finite and ≥ 0");
  require(std::isfinite(chirality_frame_margin) && chirality_frame_margin >= 0 && chirality_frame_margin <= 1,
          "chirality_frame_margin is " + std::to_string(chirality_frame_margin) + "; it must be in [0, 1]");
  require(std::isfinite(chirality_frame_base) && chirality_frame_base > 0 && chirality_frame_base < 1,
          "chirality_frame_base is " + std::to_string(chirality_frame_base) + "; it must be in (0, 1)");
  require(std::isfinite(limb_frame_side) && limb_frame_side >= 0 && limb_frame_side < 1,
          "limb_frame_side is " + std::to_string(limb_frame_side) + "; it must be in [0, 1) (0: off)");
  require(limb_frame_extremes >= 0, "limb_frame_extremes is " + std::to_string(limb_frame_extremes) + "; it must be ≥ 0 (0: any)");
  require(dense_landmarks >= 1, "dense_landmarks is " + std::to_string(dense_landmarks) + "; it must be ≥ 1");
  require(max_exhaustive_points >= 4 && max_exhaustive_points <= kMaxExhaustivePoints,
          "max_exhaustive_points is " + std::to_string(max_exhaustive_points) + "; it must be 4 to " +
              std::to_string(kMaxExhaustivePoints) + " (a tuple needs 4 points)");
  partial.validate();
}

Matcher::Matcher(MatchOptions options) : options_(options) { options_.validate(); }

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
    throw Error(ErrorKind::kFailedPrecondition,
                "a match with a given extreme assignment needs the SRDs of every extreme tuple");
  return run(source, target, &extreme_assignment);
}

namespace {

// What decided_stages returns.
struct DecidedStages {
  SignSearch search;
  AssignmentDecision decision;
  bool mirrored = false;
};

// The limbs' frame (MatchOptions::limb_frame_side and ::limb_frame_extremes, docs/design.md §4.7):
// chirality kSame / kMirror, both shapes with the body's extreme count, the sign search's or the
// partial search's decided assignment when it is the sign search's lowest (the partial search may
// find another, which the frame does not review). When limb_frame_choice replaces it, the decision
// becomes the replacing candidate's, with a warning naming both costs.
void review_by_limb_frame(const ShapeFeatures& source, const ShapeFeatures& target, const MatchOptions& options,
                          DecidedStages& out, MatchResult& result) {
  const int count = options.limb_frame_extremes;
  const bool body = count == 0 || (source.num_extreme() == count && target.num_extreme() == count);
  if (!body || options.limb_frame_side <= 0 || options.chirality == Chirality::kAny ||
      options.method == MatchMethod::kExhaustive)
    return;
  const int lowest = out.search.chosen;
  if (out.decision.assignment != out.search.candidates[lowest].extreme_target) return;
  out.search.chosen = limb_frame_choice(source, target, out.search, options, result.limb_frame);
  result.limb_frame_replaced = out.search.chosen != lowest;
  if (!result.limb_frame_replaced) return;
  result.warnings.push_back("the limbs' frame reversed the lowest-cost extreme assignment (cost " +
                            std::to_string(out.search.candidates[lowest].srd_cost) +
                            "): the lowest-cost one that keeps it is used (cost " +
                            std::to_string(out.search.candidates[out.search.chosen].srd_cost) + ")");
  out.decision = sign_search_assignment(out.search);
}

// Stages 1 and 2 and the handedness decision, shared by Matcher::run and Matcher::decide: fills
// `result`'s srd_decided, warnings, jain_zhang_choice, cost, chosen, distortion,
// extreme_assignment, chirality_margin, chirality_frame and the "sign_search" (and method)
// timings; returns the sign search, the assignment decision and `mirrored`, the decision the
// chosen candidate carries (MatchResult::chosen_candidate().mirrored).
DecidedStages decided_stages(const ShapeFeatures& source, const ShapeFeatures& target, const std::vector<int>* given,
                             const MatchOptions& options, bool jain_zhang_wanted, Clock::time_point start,
                             MatchResult& result) {
  if (!(source.parameters == target.parameters))
    throw Error(ErrorKind::kFailedPrecondition, "the two shapes' features were computed with different parameters");
  if (options.dense && (!source.has_dense_data() || !target.has_dense_data()))
    throw Error(ErrorKind::kFailedPrecondition, "a dense map needs features computed with dense data");
  const int ns = source.num_extreme(), nt = target.num_extreme();
  const int m = std::min(ns, nt);  // the n_s − m lowest-HKS source extremes are left out
  result.srd_decided = m >= 4;
  if (!result.srd_decided)
    result.warnings.push_back("fewer than 4 extreme points (" + std::to_string(ns) + ", " +
                              std::to_string(nt) + "): SRD cannot decide; Jain-Zhang's criterion used");
  // The partial search chooses which extremes to leave out, a given assignment decides itself.
  if (ns > nt && !partial_search_runs(source, target, result.srd_decided, options) && given == nullptr)
    result.warnings.push_back(std::to_string(ns - nt) + " lowest-HKS source extreme points left out");

  // 1. Sign search.
  const SourceTuples tuples(source.tuple_srds, result.srd_decided ? m : 0, options.tuples);
  DecidedStages out;
  out.search = sign_search(source, target, tuples, m, result.srd_decided, options, jain_zhang_wanted);
  result.jain_zhang_choice = out.search.jain_zhang_choice;
  result.timings_ms["sign_search"] = ms_since(start);

  // 2. The extreme assignment.
  const auto t0 = Clock::now();
  out.decision = decide_assignment(source, target, out.search, tuples, m, result.srd_decided, given, options);
  if (given == nullptr && options.method != MatchMethod::kPaper)
    result.timings_ms[match_method_name(options.method)] = ms_since(t0);  // "exhaustive", "partial"
  if (result.srd_decided && given == nullptr) review_by_limb_frame(source, target, options, out, result);
  result.warnings.insert(result.warnings.end(), out.decision.warnings.begin(), out.decision.warnings.end());
  const std::vector<int>& assignment = out.decision.assignment;
  result.cost = out.decision.cost;
  result.chosen = out.decision.chosen;
  result.distortion = extreme_distortion(source, target, assignment);
  result.extreme_assignment = assignment;
  result.extreme_assignment.resize(ns, -1);  // the sign search's covers the first m

  // The handedness: kAny, the assignment search's decision, overridden by the protrusion frame
  // below its margin. Otherwise every candidate carries the same `mirrored` (the comparison
  // asked; false when the SRD cannot decide), so the orientation stage cannot change it.
  out.mirrored = out.search.candidates[out.decision.chosen].mirrored;
  if (options.chirality == Chirality::kAny && result.srd_decided) {
    out.mirrored = out.decision.mirrored;
    result.chirality_margin = chirality_margin(out.decision.best_same, out.decision.best_mirror);
    result.chirality_frame = frame_decision(source, target, result, options, result.chirality_frame_assignment);
    if (!std::isnan(result.chirality_frame)) out.mirrored = result.chirality_frame < 0;
  }
  return out;
}

}  // namespace

MatchDecision Matcher::decide(const ShapeFeatures& source, const ShapeFeatures& target) const {
  MatchResult result;
  // Jain-Zhang's criterion only where it chooses: when the SRD cannot decide (sign_search).
  const DecidedStages stages = decided_stages(source, target, nullptr, options_, false, Clock::now(), result);
  MatchDecision out;
  out.srd_decided = result.srd_decided;
  out.extreme_assignment = std::move(result.extreme_assignment);
  out.cost = result.cost;
  out.distortion = result.distortion;
  out.mirrored = stages.mirrored;
  out.chirality_margin = result.chirality_margin;
  out.chirality_frame = result.chirality_frame;
  out.warnings = std::move(result.warnings);
  return out;
}

MatchResult Matcher::run(const ShapeFeatures& source, const ShapeFeatures& target, const std::vector<int>* given) const {
  const auto start = Clock::now();
  MatchResult result;
  DecidedStages stages = decided_stages(source, target, given, options_, options_.jain_zhang, start, result);
  SignSearch& search = stages.search;
  const AssignmentDecision& decision = stages.decision;
  const std::vector<int>& assignment = decision.assignment;

  // 3. Orient the embedding among the winners, by the tuples' angle fields (also orient_zoomout's).
  const int basis = static_cast<int>(std::min(source.dense_basis.cols(), target.dense_basis.cols()));
  const bool refine = options_.dense && options_.zoomout && basis >= 8;  // by ZoomOut
  const bool orient_sparse = options_.orient_embedding && decision.winners.size() > 1;
  std::optional<SparseAngleFields> fields;
  if (result.srd_decided && !source.sparse_gradients.empty() && !target.sparse_gradients.empty() &&
      (orient_sparse || (refine && options_.orient_zoomout)))
    fields.emplace(assignment_fields(source, target, assignment, options_.tuples));
  std::vector<int> sparse_target;
  if (orient_sparse && fields) {
    const auto t1 = Clock::now();
    EmbeddingChoice choice =
        orient_embedding(source, target, search.candidates, decision, *fields, options_.one_to_one_sparse);
    for (size_t w = 0; w < decision.winners.size(); ++w)
      search.candidates[decision.winners[w]].orientation = choice.orientation[w];
    result.chosen = choice.chosen;
    sparse_target = std::move(choice.sparse_target);
    result.timings_ms["orient_embedding"] = ms_since(t1);
  }
  result.candidates = std::move(search.candidates);
  // The decision is the assignment search's (and the frame's); the chosen embedding carries it.
  if (options_.chirality == Chirality::kAny && result.srd_decided) result.candidates[result.chosen].mirrored = stages.mirrored;

  // 4. The sparse map in the chosen embedding (already made when orient_embedding chose it); the
  // extreme points keep their assignment.
  const auto t2 = Clock::now();
  if (sparse_target.empty())
    sparse_target = sparse_map(source, target, result.chosen_candidate(), assignment, options_.one_to_one_sparse);
  Correspondences pairs = correspondences(source, target, sparse_target, assignment);
  result.sparse = std::move(pairs.sparse);
  result.extreme = std::move(pairs.extreme);
  result.timings_ms["sparse_map"] = ms_since(t2);

  // 5. The dense map; 6. its refinement by ZoomOut.
  if (options_.dense) {
    const auto t3 = Clock::now();
    result.dense = dense_map(source, target, pairs.sparse_positions, options_.dense_landmarks);
    result.timings_ms["dense_map"] = ms_since(t3);
    if (refine) {
      const auto t4 = Clock::now();
      ZoomOutRun refined = refine_by_zoomout(source, target, result.dense, basis,
                                             options_.orient_zoomout && fields ? &*fields : nullptr);
      result.dense = std::move(refined.dense);
      result.zoomout_start = refined.start;
      result.timings_ms["zoomout"] = ms_since(t4);
    }
  }
  const auto t5 = Clock::now();  // 7. The flip detector on the final map.
  result.orientation_consistency = match_orientation_consistency(source, target, result, options_.chirality).consistency;
  result.timings_ms["orientation_consistency"] = ms_since(t5);
  result.timings_ms["total"] = ms_since(start);
  return result;
}

}  // namespace srd
