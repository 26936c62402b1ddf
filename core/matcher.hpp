#pragma once
// The matcher of the paper's §5 (DESIGN §4): Jain-Zhang embedding sign search decided by SRD,
// the sparse correspondence in the winning embedding, and a dense map.
//
// A match reads two ShapeFeatures and nothing else: no mesh work. Thread-safe (a Matcher holds
// only its options) and deterministic: candidates are scored in parallel with TBB into their own
// slots and the reduction takes the lowest cost, ties to the lower candidate index, so 1 and N
// threads give the same answer.

#include <array>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/features.hpp"
#include "core/srd.hpp"

namespace srd {

enum class MatchMethod {
  kPaper,       // sign search over embeddings, each scored by the SRD cost of its extreme assignment
  kExhaustive,  // every injective extreme assignment scored by SRD first (n ≤ 8), then the
                // embedding most consistent with the winner
  kPartial,     // every partial injective assignment of at least 4 extremes (n ≤ 9), scored by
                // best_partial_assignment, then the embedding most consistent with the winner
};
MatchMethod parse_match_method(const std::string& name);  // "paper", "exhaustive", "partial"
const char* match_method_name(MatchMethod method);

enum class Chirality {
  kSame,    // compare H_s with H_t: orientation-preserving maps (DESIGN §3)
  kMirror,  // compare H_s with mirror(H_t): find the mirrored shape
  kAny,     // the smaller of the two, per candidate
};
Chirality parse_chirality(const std::string& name);  // "same", "mirror", "any"

// Which ordered 4-tuples of the source's points C(π) sums over (DESIGN §3).
enum class TupleSet {
  kCyclic,  // the paper's n cyclic tuples (e_i, e_i+1, e_i+2, e_i+3) in canonical order
  kAll,     // every 4-subset a < b < c < d with its three pair partitions: the tuples
            // (a,b,c,d), (a,b,d,c), (a,c,d,b) — every histogram TupleDescriptors stores
};
TupleSet parse_tuple_set(const std::string& name);  // "cyclic", "all"
const char* tuple_set_name(TupleSet set);

// The options of best_partial_assignment (below, with its score).
struct PartialAssignmentOptions {
  SrdMetric metric = SrdMetric::kChiSquared;
  Chirality chirality = Chirality::kSame;
  double distortion_weight = 0.2;
  double unmatched_cost = 0.14;
  double hks_weight = 0.5;
  int max_points = 9;
};

struct MatchOptions {
  MatchMethod method = MatchMethod::kPaper;
  SrdMetric metric = SrdMetric::kChiSquared;
  Chirality chirality = Chirality::kSame;
  TupleSet tuples = TupleSet::kCyclic;
  // Adjacent embedding eigenvectors whose eigenvalues are within this relative gap may come in
  // either order: their swap is searched too (DESIGN §4).
  double degenerate_gap = 0.05;
  bool one_to_one_sparse = false;  // Hungarian instead of nearest neighbour for the sparse map
  bool dense = false;
  int dense_landmarks = 24;        // landmark geodesic coordinates of the dense map
  // Refine the dense map by ZoomOut (core/zoomout.hpp) up to the smaller of the two features'
  // dense_basis sizes, when both carry one (FeatureOptions::dense_basis).
  bool zoomout = true;
  // ZoomOut is intrinsic, so it can trade an orientation-preserving map for an
  // orientation-reversing near-isometry — on a human, the map composed with the body's front/back
  // near-symmetry — when its first small bases cannot tell front from back. With this on (and
  // both features carrying sparse gradients) it starts from 4, k_end/4 and k_end/2 pairs and keeps
  // the refined map whose images of the sparse points carry the tuples' angle fields best
  // (orientation_agreement at the target sparse point nearest each image); false: from 4 only.
  bool orient_zoomout = true;
  int max_exhaustive_points = 8;
  // MatchMethod::kPartial (best_partial_assignment): the weight of the assignment's geodesic
  // distortion, the cost of each extreme left unmatched, the weight of the matched extremes' HKS
  // difference (all in units of the mean SRD distance per tuple), and the most extreme points on
  // a side it searches.
  double partial_distortion_weight = PartialAssignmentOptions{}.distortion_weight;
  double partial_unmatched_cost = PartialAssignmentOptions{}.unmatched_cost;
  double partial_hks_weight = PartialAssignmentOptions{}.hks_weight;
  int max_partial_points = PartialAssignmentOptions{}.max_points;
  // The candidates that give the winning extreme assignment differ in the embedding's other signs
  // (and near-degenerate orders): C(π) cannot see them, yet they decide where the other sparse
  // points go — a human torso's front or back, say. Choose among them the one whose sparse map
  // carries the tuples' angle fields best, point by point (MatchCandidate::orientation), when
  // both features have their sparse gradients; false: the lowest candidate index (the paper's
  // sign search has no rule here).
  bool orient_embedding = true;
};

// One embedding candidate: the target's columns permuted by `order`, then multiplied by `signs`.
struct MatchCandidate {
  std::vector<int> order;
  std::vector<int> signs;            // ±1 per embedding dimension
  std::vector<int> extreme_target;   // per used source extreme: its target extreme (position)
  double srd_cost = 0;               // C(π), DESIGN §3
  double embedding_cost = 0;         // Jain-Zhang's criterion: summed nearest-neighbour distance
  bool mirrored = false;             // chirality any: the mirror comparison was the smaller
  // With orient_embedding, for the candidates that give the winning assignment: the weighted mean
  // of cos(θ_s − θ_t) of the tuples' angle fields over the sparse points and their images, in
  // [−1, 1] (orientation_agreement); NaN where not computed.
  double orientation = std::numeric_limits<double>::quiet_NaN();
};

struct MatchResult {
  // Correspondences in prepared vertex ids (see ShapeFeatures::input_vertex for file ids).
  std::vector<std::pair<int, int>> extreme;
  std::vector<int> extreme_assignment;      // per source extreme its target extreme (positions) or −1
  std::vector<std::pair<int, int>> sparse;  // every source sparse point
  std::vector<int> dense;                   // per source vertex its target vertex (when asked)
  int chosen = -1;                          // index into candidates
  std::vector<MatchCandidate> candidates;
  double cost = 0;                          // the chosen candidate's SRD cost (exhaustive: the winner's; partial: its score)
  double distortion = 0;                    // extreme_distortion of the final extreme assignment
  bool srd_decided = true;                  // false when fewer than 4 extreme points on a side
  int jain_zhang_choice = -1;               // the candidate Jain-Zhang's own criterion picks
  int zoomout_start = 0;                    // the basis size the kept ZoomOut run started from (0: none)
  std::vector<std::string> warnings;
  std::map<std::string, double> timings_ms;

  const MatchCandidate& chosen_candidate() const { return candidates.at(chosen); }
};

class Matcher {
 public:
  explicit Matcher(MatchOptions options = {}) : options_(options) {}
  // Throws kInvalidArgument when the two were computed with different FeatureParameters or
  // when a dense map is asked of features without dense data.
  MatchResult match(const ShapeFeatures& source, const ShapeFeatures& target) const;
  // The match with this extreme assignment instead of the method's search (per source extreme its
  // target extreme or −1, at least 4 assigned; consensus_assignment's, say): the embedding most
  // consistent with it (as for kExhaustive), its sparse and dense maps. `cost` is the mean SRD
  // distance over every tuple (TupleSet::kAll) of the assigned points. Throws kInvalidArgument for
  // an assignment of the wrong size, out of range or not injective.
  MatchResult match(const ShapeFeatures& source, const ShapeFeatures& target,
                    const std::vector<int>& extreme_assignment) const;
  const MatchOptions& options() const { return options_; }

 private:
  MatchResult run(const ShapeFeatures& source, const ShapeFeatures& target, const std::vector<int>* given) const;
  MatchOptions options_;
};

// DESIGN §3: the cyclic tuples T_i = (e_i, e_{i+1}, e_{i+2}, e_{i+3}) of m ≥ 4 points.
std::vector<std::array<int, 4>> cyclic_tuples(int m);
std::vector<std::array<int, 4>> tuple_set(int m, TupleSet set);  // empty for m < 4

// C(π) = Σ_i d(SRD_source(T_i), SRD_target(π(T_i))) over the cyclic tuples of the first
// `assignment.size()` source extremes; `assignment[i]` is the target extreme of source extreme i.
double srd_assignment_cost(const TupleDescriptors& source, const TupleDescriptors& target,
                           const std::vector<int>& assignment, SrdMetric metric,
                           Chirality chirality, bool* mirrored = nullptr,
                           TupleSet tuples = TupleSet::kCyclic);

// The extreme assignment of MatchMethod::kPartial. Two shapes' extreme sets need not be the same
// protrusions (SHREC'07 armadillos: 5-9 per mesh, ears, snout and tail on some meshes only), and a
// full assignment must send the protrusions one shape lacks somewhere, spoiling every tuple they
// enter. Here any source extreme may stay unmatched: over every partial injective assignment σ of
// r ≥ 4 source extremes (all of them, not only the first min(n_s, n_t)),
//   score(σ) = mean over the 4-subsets of σ's points, all three tuples each (TupleSet::kAll), of
//              d(SRD_s, SRD_t(σ))  +  w · extreme_distortion(σ)  +  λ · (min(n_s, n_t) − r)
//              +  u · mean over σ's points of |log HKS_s(e) − log HKS_t(σ(e))|,
// the mean with kAny the smaller of the same and mirrored comparisons. The mean alone would favour
// small sets (the fewer the points the more assignments to choose from, so the cheapest is
// cheaper by chance); λ charges for each point left out, and the distortion, blind to
// orientation, keeps the SRD from choosing among assignments that no isometry makes. The HKS
// (ShapeFeatures::sparse_hks, the extreme points' own) tells protrusions of different size apart
// where a half turn about a body's axis is as isometric as the truth and its SRDs are closer: an
// armadillo's mouth and tail, a hand's thumb and little finger. Returns per
// source extreme its target extreme or −1; `score` and `mirrored` (kAny) of the best, which is
// exact (every assignment is visited; the first in enumeration order wins ties). Throws
// kInvalidArgument unless both shapes have 4 to `max_points` extreme points.
std::vector<int> best_partial_assignment(const ShapeFeatures& source, const ShapeFeatures& target,
                                         const PartialAssignmentOptions& options, double* score = nullptr,
                                         bool* mirrored = nullptr);

// How well the angle fields of an extreme assignment's tuples agree point by point across a sparse
// map (`sparse_target[i]`: the target sparse position of source sparse point i), in [−1, 1]. With
// z = (u·v, n·(u × v)) for the two gradients u, v of an angle field at a point — its angle,
// weighted by the gradients' confidence — Σ Re(z_s z̄_t) / Σ |z_s| |z_t| over the sparse points
// and both fields of every tuple: the weighted mean of cos(θ_s − θ_t). A map that sends a body's
// front to its back negates θ there, which a histogram cannot see. 0 without sparse gradients.
double orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                             const std::vector<std::array<int, 4>>& tuples,
                             const std::vector<int>& assignment, const std::vector<int>& sparse_target);

// orientation_agreement of a dense map (`dense[v]`: the target vertex of source vertex v), seen at
// the source's sparse points: each image stands for the target sparse point geodesically nearest
// it (ShapeFeatures::vertex_sparse_distances). 0 without dense data or sparse gradients.
double dense_orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                                   const std::vector<std::array<int, 4>>& tuples,
                                   const std::vector<int>& assignment, const std::vector<int>& dense);

// How far the extreme assignment is from an isometry: Σ |d_s(e_i, e_j) − d_t(π(e_i), π(e_j))|
// over pairs of assigned source extremes (entries < 0 are unassigned), divided by Σ d_s(e_i, e_j)
// (geodesics from the sparse matrices, area-1 units); 0 when fewer than 2 are assigned. The SRD sees the orientation of a
// map but hardly the lengths of limbs; this sees the lengths but not the orientation.
double extreme_distortion(const ShapeFeatures& source, const ShapeFeatures& target,
                          const std::vector<int>& assignment);

}  // namespace srd
