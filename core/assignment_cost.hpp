#pragma once
// What an extreme assignment costs (docs/design.md §3): C(π), the summed SRD distances of the source's
// 4-tuples and their images, and the assignment's geodesic distortion. Both the matcher's searches
// (sign search, exhaustive, partial) and its callers score assignments with these, so they live
// apart from the searches.
//
// An assignment is a vector with, per source extreme point (by position in
// ShapeFeatures::extreme), its target extreme point (by position) or −1 for unassigned.

#include <array>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/features.hpp"
#include "core/srd.hpp"

namespace srd {

enum class Chirality {
  kSame,    // compare H_s with H_t: orientation-preserving maps (docs/design.md §3)
  kMirror,  // compare H_s with mirror(H_t): find the mirrored shape
  kAny,     // the smaller of the two, per candidate
};
Chirality parse_chirality(const std::string& name);  // "same", "mirror", "any"

// Which ordered 4-tuples of the source's points C(π) sums over (docs/design.md §3).
enum class TupleSet {
  kCyclic,  // the paper's n cyclic tuples (e_i, e_i+1, e_i+2, e_i+3) in canonical order
  kAll,     // every 4-subset a < b < c < d with its three pair partitions: the tuples
            // (a,b,c,d), (a,b,d,c), (a,c,d,b) — every histogram TupleDescriptors stores
};
TupleSet parse_tuple_set(const std::string& name);  // "cyclic", "all"
const char* tuple_set_name(TupleSet set);

// docs/design.md §3: the cyclic tuples T_i = (e_i, e_{i+1}, e_{i+2}, e_{i+3}) of m ≥ 4 points.
std::vector<std::array<int, 4>> cyclic_tuples(int m);
std::vector<std::array<int, 4>> tuple_set(int m, TupleSet set);  // empty for m < 4

// The source side of C(π), computed once per match and shared by every assignment scored against
// it: the tuples of the first m source extremes, their SRDs and the SRDs' mirror images.
struct SourceTuples {
  std::vector<std::array<int, 4>> tuples;
  std::vector<Eigen::MatrixXd> histograms;
  std::vector<Eigen::MatrixXd> mirrored;

  SourceTuples(const TupleDescriptors& source, int m, TupleSet set);
};

// Σ d(SRD_source(T), SRD_target(π(T))) over the source tuples whose points are all assigned
// (assignment[i] ≥ 0) — the whole C(π) when every point is assigned. With kAny, the smaller of
// the same and mirrored totals; `mirrored` (when given) says which was used.
double tuple_cost(const SourceTuples& source, const TupleDescriptors& target, const std::vector<int>& assignment,
                  SrdMetric metric, Chirality chirality, bool* mirrored);

// Both totals of tuple_cost at once: Σ d(SRD_s, SRD_t) (orientation-preserving) and
// Σ d(mirror(SRD_s), SRD_t) (orientation-reversing) over the same tuples; `counted` (when given)
// is how many tuples had all their points assigned.
struct ChiralCosts {
  double same = 0, mirror = 0;
};
ChiralCosts chiral_tuple_costs(const SourceTuples& source, const TupleDescriptors& target,
                               const std::vector<int>& assignment, SrdMetric metric, int* counted = nullptr);
// The same sums, given up as soon as `stop` says yes to the partial sums, before each tuple: then
// `counted` is −1 and the sums are partial. Every distance is ≥ 0, so the partial sums never exceed
// the whole ones (a bound that only grows: what frame_assignment prunes by, with results equal).
ChiralCosts chiral_tuple_costs_until(const SourceTuples& source, const TupleDescriptors& target,
                                     const std::vector<int>& assignment, SrdMetric metric,
                                     const std::function<bool(const ChiralCosts&)>& stop, int* counted = nullptr);

// C(π) = Σ_i d(SRD_source(T_i), SRD_target(π(T_i))) over the tuples (cyclic by default) of the
// first `assignment.size()` source extremes; `assignment[i]` is the target extreme of source extreme i.
double srd_assignment_cost(const TupleDescriptors& source, const TupleDescriptors& target,
                           const std::vector<int>& assignment, SrdMetric metric,
                           Chirality chirality, bool* mirrored = nullptr,
                           TupleSet tuples = TupleSet::kCyclic);

// How far the extreme assignment is from an isometry: Σ |d_s(e_i, e_j) − d_t(π(e_i), π(e_j))|
// over pairs of assigned source extremes (entries < 0 are unassigned), divided by Σ d_s(e_i, e_j)
// (geodesics from the sparse matrices, area-1 units); 0 when fewer than 2 are assigned. The SRD sees the orientation of a
// map but hardly the lengths of limbs; this sees the lengths but not the orientation.
double extreme_distortion(const ShapeFeatures& source, const ShapeFeatures& target,
                          const std::vector<int>& assignment);

}  // namespace srd
