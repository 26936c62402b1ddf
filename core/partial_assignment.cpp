#include "core/partial_assignment.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd {

namespace {

// best_partial_assignment's search. Every distance it can need is tabled first: for each source
// 4-subset (a < b < c < d) and each of its three tuples (a,b,c,d), (a,b,d,c), (a,c,d,b) (the
// kAll tuples, in tuple_set's order), against
// each ordered tuple of distinct target points, the same (and with kAny the mirrored) distance.
// The depth-first visit then decides source points in order, each unmatched or sent to a free
// target point, adding the tuples it completes with three earlier matched points.
class PartialSearch {
 public:
  PartialSearch(const ShapeFeatures& source, const ShapeFeatures& target, SrdMetric metric, Chirality chirality,
                const PartialAssignmentOptions& options)
      : source_(source), target_(target), chirality_(chirality), options_(options), ns_(source.num_extreme()),
        nt_(target.num_extreme()), full_(std::min(ns_, nt_)), source_log_hks_(log_hks(source)),
        target_log_hks_(log_hks(target)) {
    // TupleSet::kAll: per 4-subset, in order, its three tuples, the first the sorted subset.
    const SourceTuples tuples(source.tuple_srds, ns_, TupleSet::kAll);
    const std::vector<Eigen::MatrixXd>& hs = tuples.histograms;
    const std::vector<Eigen::MatrixXd>& hm = tuples.mirrored;
    subset_.assign(static_cast<size_t>(ns_) * ns_ * ns_ * ns_, -1);
    for (size_t j = 0; j < tuples.tuples.size(); j += 3) {
      const std::array<int, 4>& q = tuples.tuples[j];
      subset_[((q[0] * ns_ + q[1]) * ns_ + q[2]) * ns_ + q[3]] = static_cast<int>(j / 3);
    }
    const bool same = chirality != Chirality::kMirror, mirror = chirality != Chirality::kSame;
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
            if (same) same_[i * ordered + column] = static_cast<float>(descriptor_distance(hs[i], h, metric));
            if (mirror) mirror_[i * ordered + column] = static_cast<float>(descriptor_distance(hm[i], h, metric));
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
  PartialAssignment run() const {
    std::vector<PartialAssignment> best(nt_ + 1);
    tbb::parallel_for(-1, nt_, [&](int first) {
      State state(ns_, nt_);
      Sums sums;
      if (first >= 0) {
        sums = added(state, sums, 0, first);
        state.assign(0, first);
      }
      visit(1, state, sums, best[first + 1]);
    });
    const PartialAssignment* winner = &best[0];
    for (const PartialAssignment& b : best)
      if (b.score < winner->score) winner = &b;
    return *winner;
  }

 private:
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

  void visit(int i, State& s, const Sums& sums, PartialAssignment& best) const {
    const int r = static_cast<int>(s.matched.size());
    if (r + (ns_ - i) < 4) return;  // too few points left for a tuple
    if (i == ns_) {
      const bool use_mirror =
          chirality_ == Chirality::kMirror || (chirality_ == Chirality::kAny && sums.mirror < sums.same);
      const double score = (use_mirror ? sums.mirror : sums.same) / sums.tuples +
                           (sums.length > 0 ? options_.distortion_weight * sums.difference / sums.length : 0) +
                           options_.unmatched_cost * (full_ - r) + options_.hks_weight * sums.hks / r;
      if (score < best.score) best = {s.sigma, score, use_mirror};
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
  Chirality chirality_;
  PartialAssignmentOptions options_;
  int ns_, nt_, full_;
  std::vector<double> source_log_hks_, target_log_hks_;  // per extreme point
  std::vector<int> subset_;          // sorted 4-subset of source points → its index
  std::vector<float> same_, mirror_;  // (subset · 3 + tuple) × ordered target tuple
};

void require_weight(double value, const char* name) {
  if (!(std::isfinite(value) && value >= 0))
    throw invalid_argument(std::string("partial assignment option ") + name + " is " + std::to_string(value) +
                           "; it must be finite and ≥ 0");
}

}  // namespace

void PartialAssignmentOptions::validate() const {
  require_weight(distortion_weight, "distortion_weight");
  require_weight(unmatched_cost, "unmatched_cost");
  require_weight(hks_weight, "hks_weight");
  if (max_points < 4 || max_points > kMaxPartialPoints)
    throw invalid_argument("partial assignment option max_points is " + std::to_string(max_points) + "; it must be 4 to " +
                           std::to_string(kMaxPartialPoints) + " (a tuple needs 4 points)");
}

PartialAssignment best_partial_assignment(const ShapeFeatures& source, const ShapeFeatures& target, SrdMetric metric,
                                          Chirality chirality, const PartialAssignmentOptions& options) {
  options.validate();
  const int ns = source.num_extreme(), nt = target.num_extreme();
  if (std::min(ns, nt) < 4 || std::max(ns, nt) > options.max_points)
    throw Error(ErrorKind::kFailedPrecondition, "the partial extreme search needs 4 to " +
                                                    std::to_string(options.max_points) +
                                                    " extreme points on each side (" + std::to_string(ns) + ", " +
                                                    std::to_string(nt) + ")");
  if (source.tuple_srds.num_points() != ns || target.tuple_srds.num_points() != nt)
    throw Error(ErrorKind::kFailedPrecondition, "the partial extreme search needs the SRDs of every extreme tuple");
  return PartialSearch(source, target, metric, chirality, options).run();
}

}  // namespace srd
