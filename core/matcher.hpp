#pragma once
// The matcher of the paper's §5 (docs/design.md §4): Jain-Zhang embedding sign search decided by SRD,
// the sparse correspondence in the winning embedding, and a dense map.
//
// A match reads two ShapeFeatures and nothing else: no mesh work. Thread-safe (a Matcher holds
// only its options) and deterministic: candidates are scored in parallel with TBB into their own
// slots and the reduction takes the lowest cost, ties to the lower candidate index, so 1 and N
// threads give the same answer.
//
// A match runs in stages, each a function of what the ones before returned: the sign search
// (every embedding candidate's extreme assignment and its C(π)) → the extreme assignment (the sign
// search's, the exhaustive or partial search's, or a given one, with its cost) → orienting the
// embedding (which of the candidates giving that assignment) → the sparse map → the dense map →
// its refinement by ZoomOut. MatchResult::timings_ms has one entry per stage that ran.
//
// Beside it: what an assignment costs (C(π), the tuple sets, the chirality, the distortion) in
// core/assignment_cost.hpp, the partial extreme search in core/partial_assignment.hpp, and the
// angle-field agreement that orients embeddings and ZoomOut runs in core/orientation.hpp; this
// header includes all three.

#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/assignment_cost.hpp"
#include "core/features.hpp"
#include "core/orientation.hpp"
#include "core/partial_assignment.hpp"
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

// The most extreme points on a side MatchOptions::max_exhaustive_points may allow: the
// exhaustive search visits up to n! complete assignments (3.6 M at n = 10).
constexpr int kMaxExhaustivePoints = 10;

// MatchOptions::limb_frame_side where it is on: chosen on SHREC'07 humans 1-10, the middle of the
// fractions 0.6-0.8 that turn the frame's u to every one's front (docs/flips.md "The limbs' frame").
constexpr double kLimbFrameSide = 0.7;

struct MatchOptions {
  MatchMethod method = MatchMethod::kPaper;
  SrdMetric metric = SrdMetric::kChiSquared;
  Chirality chirality = Chirality::kSame;
  TupleSet tuples = TupleSet::kCyclic;
  // Adjacent embedding eigenvectors whose eigenvalues are within this relative gap may come in
  // either order: their swap is searched too (docs/design.md §4).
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
  int max_exhaustive_points = 8;   // MatchMethod::kExhaustive searches 4 to this many extremes a side
  // MatchMethod::kPartial: best_partial_assignment's weights and size limit. Its metric and
  // chirality are this match's `metric` and `chirality`.
  PartialAssignmentOptions partial = {};
  // The candidates that give the winning extreme assignment differ in the embedding's other signs
  // (and near-degenerate orders): C(π) cannot see them, yet they decide where the other sparse
  // points go — a human torso's front or back, say. Choose among them the one whose sparse map
  // carries the tuples' angle fields best, point by point (MatchCandidate::orientation), when
  // both features have their sparse gradients; false: the lowest candidate index (the paper's
  // sign search has no rule here).
  bool orient_embedding = true;
  // Chirality kAny with the sign search (MatchMethod::kPaper): which comparison wins is decided per
  // candidate by C(π)/tuples + chirality_distortion_weight · extreme_distortion(π) +
  // chirality_hks_weight · mean |log HKS_s(e) − log HKS_t(π(e))| under each comparison, the best
  // candidate over both deciding (docs/design.md §4.1, docs/chirality.md). The SRD alone cannot
  // tell an orientation-preserving map from an orientation-reversing one composed with a near
  // symmetry (a body's left/right, a hand's thumb/little finger): both histograms come out alike;
  // the distortion sees the limb lengths and the HKS the protrusions' sizes that the near symmetry
  // exchanges. The weights are best_partial_assignment's (PartialAssignmentOptions), chosen there
  // on the in-sample data; 0 and 0: the SRD alone.
  double chirality_distortion_weight = 0.2;
  double chirality_hks_weight = 0.5;
  // Chirality kAny, any method: when chirality_margin is below chirality_frame_margin, the
  // handedness is decided instead by the protrusion frame of the chosen extreme assignment
  // (core/protrusion_frame.hpp, docs/design.md §4.4): mirrored when its agreement ρ < 0. The SRD
  // cannot tell a hand's palm from its back (a thin plate's mid-plane reflection is an
  // orientation-reversing near-isometry that fixes the tips), the frame's curl side can.
  // chirality_frame_base is its base_fraction. Both chosen on the in-sample hands 181-190 and the
  // humanoids (docs/chirality.md); chirality_frame_margin 0: the SRD score alone.
  double chirality_frame_margin = 0.2;
  double chirality_frame_base = 0.375;
  // Which assignment the frame is read on (docs/design.md §4.6): true, the best of the assignments
  // that keep or reverse the extremes' cyclic order around the palm (cyclic_order_assignments,
  // core/protrusion_frame.hpp), scored like a kAny candidate but over every tuple
  // (min(same, mirror) / tuples + the two weights above); false, the match's own extreme assignment
  // (§4.4 alone). Only the handedness (mirrored, chirality_frame) depends on it: the match's
  // assignment, correspondences and chirality_margin do not. Chosen on the in-sample hands
  // 181-190 and the humanoids (docs/chirality.md).
  bool chirality_frame_cyclic = true;
  // Chirality kSame or kMirror with the sign search (MatchMethod::kPaper), the limbs' frame
  // (docs/design.md §4.7): a near-symmetric body's left-right swap composed with its front-back
  // near symmetry is a half turn, orientation-preserving and near-isometric, and its C(π) can be
  // the lowest (SHREC'07's sitting human 15). The protrusion frame with u turned to the side the
  // protrusions' last segments point to (protrusion_frame_agreement's side_fraction = this; on a
  // body the toes' side, its front) tells the swap from the truth: its ρ keeps the sign the
  // handedness asks for (+ same, − mirror) on the true assignment and reverses it on the swap.
  // When the lowest-C(π) assignment's ρ has the wrong sign, the lowest-C(π) assignment of the
  // sign search whose ρ has the wanted sign replaces it, if within chirality_frame_margin of it
  // ((C′ − C)/(C′ + C) below it; no new margin). 0: off, the SRD alone. On by default
  // (kLimbFrameSide), for bodies only (limb_frame_extremes): it fixes every flip of the BIM humans
  // (2 → 0; remeshed 6 → 0). On every pair it trades KLF11 between classes (gains on ants,
  // airplanes, teddies; losses on hands, armadillos, pliers, fish), whose extremities have no
  // front the toes would show; the gate leaves every other class's KLF11 pairs as the SRD's but
  // one fish pair's (docs/flips.md "The limbs' frame").
  double limb_frame_side = kLimbFrameSide;
  // The limbs' frame reads only pairs whose two shapes each have this many extreme points (0:
  // every pair). 5 is a body's count, its head and four limbs, not a fitted value (every SHREC'07
  // human has 5; hands 6-7, pliers 4, ants 9-10): a plier's or a hand's extremities have no front.
  int limb_frame_extremes = 5;
  // Jain-Zhang's criterion (MatchCandidate::embedding_cost, MatchResult::jain_zhang_choice) for
  // every candidate also when the SRD decides, where it chooses nothing and is only reported
  // (`srd match`'s jain_zhang_choice_agrees). It is most of the sign search's time; false (the
  // Match RPC, which does not report it): computed only when the SRD cannot decide, and
  // jain_zhang_choice is −1 otherwise. No other field changes (docs/design.md §6.8).
  bool jain_zhang = true;

  // Throws kInvalidArgument naming the first bad field: an enum out of range, degenerate_gap or
  // a chirality weight negative or not finite, dense_landmarks < 1, max_exhaustive_points outside 4 to
  // kMaxExhaustivePoints, or a bad `partial` (PartialAssignmentOptions::validate).
  void validate() const;
};

// One embedding candidate: the target's columns permuted by `order`, then multiplied by `signs`.
struct MatchCandidate {
  std::vector<int> order;
  std::vector<int> signs;            // ±1 per embedding dimension
  std::vector<int> extreme_target;   // per used source extreme: its target extreme (position)
  double srd_cost = 0;               // C(π), docs/design.md §3
  double embedding_cost = 0;         // Jain-Zhang's criterion: summed nearest-neighbour distance
  bool mirrored = false;             // chirality any: the mirror comparison was the smaller
  // Chirality any, the sign search: C(π) of this candidate's assignment under the same and under
  // the mirrored comparison (srd_cost is the one `mirrored` says), and its decision score under
  // each (MatchOptions::chirality_distortion_weight); NaN otherwise.
  double same_cost = std::numeric_limits<double>::quiet_NaN();
  double mirror_cost = std::numeric_limits<double>::quiet_NaN();
  double same_score = std::numeric_limits<double>::quiet_NaN();
  double mirror_score = std::numeric_limits<double>::quiet_NaN();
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
  // The handedness decision (chosen_candidate().mirrored) and its confidence, chirality kAny only:
  // with S the best (lowest) cost of an orientation-preserving answer and R that of an
  // orientation-reversing one — over the sign search's candidates, or the exhaustive / partial
  // search run under each comparison —
  //   chirality_margin = |S − R| / (S + R), in [0, 1]:
  // 0 when the two are equally good (undecided in effect), 1 when the winner's cost is 0 (an exact
  // mirror or copy). Scale-free, so one threshold serves every metric and shape (docs/chirality.md
  // gives the measured distributions on the SHREC'07 hands). NaN when the match did not decide it
  // (chirality other than kAny, or !srd_decided).
  double chirality_margin = std::numeric_limits<double>::quiet_NaN();
  // Chirality kAny with chirality_margin below MatchOptions::chirality_frame_margin: the protrusion
  // frame's agreement ρ ∈ [−1, 1] of the chosen assignment (core/protrusion_frame.hpp), which then
  // decided `mirrored` (ρ < 0); NaN when it did not decide (a larger margin, features without
  // sparse positions, fewer than 3 assigned extremes).
  double chirality_frame = std::numeric_limits<double>::quiet_NaN();
  // Where the frame decided: the extreme assignment it was read on (the cyclic-order one with
  // MatchOptions::chirality_frame_cyclic, else extreme_assignment); empty otherwise. Not a
  // correspondence: the maps follow extreme_assignment.
  std::vector<int> chirality_frame_assignment;
  // The limbs' frame (MatchOptions::limb_frame_side, chirality kSame / kMirror with the sign or
  // the partial search, both shapes with limb_frame_extremes extremes): ρ of the final extreme
  // assignment's frame, and whether the rule replaced the lowest-C(π) assignment (a warning then
  // says so); NaN / false where it was not read.
  double limb_frame = std::numeric_limits<double>::quiet_NaN();
  bool limb_frame_replaced = false;
  // The flip detector on the final map (core/orientation_consistency.hpp): in [0, 1], 1 when the
  // map keeps every signed angle of the assignment's tuples, 0 when it reverses them (a
  // left-right flip); NaN when not measured (no sparse gradients, fewer than 4 assigned extremes).
  double orientation_consistency = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::string> warnings;
  // Milliseconds per stage: "sign_search", "exhaustive" or "partial" (those methods, without a
  // given assignment), "orient_embedding" (when it chose), "sparse_map", "dense_map", "zoomout", "orientation_consistency", "total".
  std::map<std::string, double> timings_ms;

  const MatchCandidate& chosen_candidate() const { return candidates.at(chosen); }
};

// What a match decides about the extreme assignment and the handedness, without the maps
// (Matcher::decide): each field is the MatchResult field of the same name of Matcher::match with
// the same options and features, bit for bit (docs/design.md §6.8).
struct MatchDecision {
  bool srd_decided = true;
  std::vector<int> extreme_assignment;
  double cost = 0;
  double distortion = 0;
  bool mirrored = false;  // MatchResult::chosen_candidate().mirrored
  double chirality_margin = std::numeric_limits<double>::quiet_NaN();
  double chirality_frame = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::string> warnings;  // those of the sign search and the extreme assignment
};

class Matcher {
 public:
  // Throws kInvalidArgument for bad options (MatchOptions::validate).
  explicit Matcher(MatchOptions options = {});
  // Throws kFailedPrecondition when the two were computed with different FeatureParameters or
  // when a dense map is asked of features without dense data.
  MatchResult match(const ShapeFeatures& source, const ShapeFeatures& target) const;
  // The match with this extreme assignment instead of the method's search (per source extreme its
  // target extreme or −1, at least 4 assigned; consensus_assignment's, say): the embedding most
  // consistent with it (as for kExhaustive), its sparse and dense maps. `cost` is the mean SRD
  // distance over every tuple (TupleSet::kAll) of the assigned points. Throws kInvalidArgument for
  // an assignment of the wrong size, out of range, not injective or of fewer than 4 points, and
  // kFailedPrecondition for features without the SRDs of every extreme tuple (and as above).
  MatchResult match(const ShapeFeatures& source, const ShapeFeatures& target,
                    const std::vector<int>& extreme_assignment) const;
  // The match's stages up to its handedness decision only: the sign search (without Jain-Zhang's
  // criterion), the extreme assignment, chirality_margin and the protrusion frame. Orienting the
  // embedding, the sparse and dense maps and the flip detector come after the decision and do not
  // change it, so they are left out: what Retrieve's rerank needs (core/retrieval.hpp), at a
  // fraction of the cost. Throws as match() does.
  MatchDecision decide(const ShapeFeatures& source, const ShapeFeatures& target) const;
  const MatchOptions& options() const { return options_; }

 private:
  MatchResult run(const ShapeFeatures& source, const ShapeFeatures& target, const std::vector<int>* given) const;
  MatchOptions options_;
};

}  // namespace srd
