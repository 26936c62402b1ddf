#pragma once
// The extreme assignment of MatchMethod::kPartial: the best partial injective assignment of two
// shapes' extreme points, where points one shape has and the other lacks may stay unmatched.
// Apart from the matcher because it is a search of its own (exact, with tables of every tuple
// distance it can need) that callers also run alone.

#include <limits>
#include <vector>

#include "core/assignment_cost.hpp"
#include "core/features.hpp"
#include "core/srd.hpp"

namespace srd {

// The most extreme points on a side PartialAssignmentOptions::max_points may allow: the search's
// tables hold 3·C(n, 4)·n⁴ distances per comparison (2.5 M at n = 9, 31 M at 12).
constexpr int kMaxPartialPoints = 12;

// The weights of best_partial_assignment's score (below), in units of the mean SRD distance per
// tuple, and its size limit. The metric and the chirality are not options here: they are the
// match's (MatchOptions::metric, ::chirality), passed as arguments.
struct PartialAssignmentOptions {
  double distortion_weight = 0.2;  // w: the weight of the assignment's geodesic distortion
  double unmatched_cost = 0.14;    // λ: the cost of each extreme point left unmatched
  double hks_weight = 0.5;         // u: the weight of the matched extremes' HKS difference
  int max_points = 9;              // the most extreme points on a side it searches (4 to kMaxPartialPoints)

  // Throws kInvalidArgument naming the field: a weight negative or not finite, max_points out of range.
  void validate() const;
};

struct PartialAssignment {
  std::vector<int> assignment;  // per source extreme its target extreme or −1
  double score = std::numeric_limits<double>::infinity();
  bool mirrored = false;        // kAny: the mirrored comparison was the smaller
};

// Two shapes' extreme sets need not be the same protrusions (SHREC'07 armadillos: 5-9 per mesh,
// ears, snout and tail on some meshes only), and a full assignment must send the protrusions one
// shape lacks somewhere, spoiling every tuple they enter. Here any source extreme may stay
// unmatched: over every partial injective assignment σ of r ≥ 4 source extremes (all of them, not
// only the first min(n_s, n_t)),
//   score(σ) = mean over the 4-subsets of σ's points, all three tuples each (TupleSet::kAll), of
//              d(SRD_s, SRD_t(σ))  +  w · extreme_distortion(σ)  +  λ · (min(n_s, n_t) − r)
//              +  u · mean over σ's points of |log HKS_s(e) − log HKS_t(σ(e))|,
// d by `metric`, the mean with kAny the smaller of the same and mirrored comparisons. The mean
// alone would favour small sets (the fewer the points the more assignments to choose from, so the
// cheapest is cheaper by chance); λ charges for each point left out, and the distortion, blind to
// orientation, keeps the SRD from choosing among assignments that no isometry makes. The HKS
// (ShapeFeatures::sparse_hks, the extreme points' own) tells protrusions of different size apart
// where a half turn about a body's axis is as isometric as the truth and its SRDs are closer: an
// armadillo's mouth and tail, a hand's thumb and little finger. Returns the best, which is exact
// (every assignment is visited; the first in enumeration order wins ties), with its score.
// Throws kInvalidArgument for bad options (PartialAssignmentOptions::validate) and
// kFailedPrecondition unless both shapes have 4 to `max_points` extreme points and the SRDs of
// every extreme tuple.
PartialAssignment best_partial_assignment(const ShapeFeatures& source, const ShapeFeatures& target, SrdMetric metric,
                                          Chirality chirality, const PartialAssignmentOptions& options = {});

}  // namespace srd
