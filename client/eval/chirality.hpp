#pragma once
// Issue 15's chirality protocol (docs/chirality.md): handedness decisions and chirality retrieval on
// the 20 SHREC'07 hands (181-200) and their exact mirrors, and on the chiral humanoid in poses and
// its mirrors. Everything in-process with core: features once per shape (in parallel, kept in
// memory for the run), a chirality kAny match per ordered pair within a group (hands with hands,
// humanoids with humanoids), and beside the matcher's decision the two it is compared with:
//   tips: the SRD of the five labelled finger tips alone (corrs/c10.info labels 11, 9, 7, 5, 3), the
//         identity assignment under the same and the mirrored comparison — the permutation test's
//         upper bound, since the labels give the correspondence;
//   palm: the palm frame carried through the match's sparse map: the source's labelled palm centre
//         and little, fore and middle junctions go to their nearest source sparse points, those to
//         their images, and the sign of hand_handedness at the images on the target is compared
//         with the source's own (labels on the source only).
// Ground truth: a hand's handedness is the sign of hand_handedness at its labels (the junction
// frame). Issue 15's tip formula (palm_frame_handedness) is reported beside it: it is near 0 on the
// hands whose thumb is folded over the palm (193, 194, 197, 198) and has the wrong sign on 193 and
// 198, where four frames built from other labels (junctions, finger-side ends, valleys) all agree
// with the junction frame (docs/chirality.md). A mirror has the opposite sign; the humanoid is +1,
// its mirrors −1.
//
// Retrieval: each query's others in its group are ranked by core/handedness.hpp's handedness_order
// (Chirality::kSame) over the matcher's decisions, with the similarity the kAny match's cost per
// tuple (MatchResult::cost / min(n_s, n_t), core/retrieval.cpp's srd_cost, lower first).

#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "client/eval/evaluation.hpp"
#include "client/eval/shrec.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"

namespace srd::eval {

struct ChiralityOptions {
  MatchOptions match;            // its chirality is forced to kAny
  FeatureOptions features;
  std::vector<int> hands;        // default: 181-200
  int last_in_sample_hand = 190; // hands up to this one are in-sample (issue 15)
  int humanoid_poses = 10;       // the chiral humanoid (subdivision 2, left arm 1.3×) in this many poses
  // A labelled finger tip counts as found when an extreme point lies within this geodesic distance
  // (area-1 units, ShapeFeatures::vertex_sparse_distances) of it.
  double tip_radius = 0.05;
  // Retrieve's rerank decision is measured beside the matcher's (core/retrieval.hpp rerank) at
  // this distortion weight (srd-server's ServerOptions::rerank_distortion_weight default), which
  // weighs the rerank score only: the decision is the rerank's one kAny match's.
  double rerank_distortion_weight = 2.0;
  // Where a shape's features come from (name: ChiralityShape::name); empty: compute_features with
  // `features`. srd eval chirality's --features-cache passes one that keeps them on disk, so that a
  // change to the matcher is measured without recomputing them.
  std::function<ShapeFeatures(const std::string& name, const PreparedMesh& prepared)> features_of;
};

struct ChiralityShape {
  std::string name;      // "181", "181m", "humanoid-3", "humanoid-3m"
  std::string group;     // "hand", "humanoid"
  int base = 0;          // the hand's mesh id, or the pose index
  bool mirror = false;
  bool in_sample = true;
  int handedness = 0;    // ground truth, ±1
  ShapeFeatures features;
  // Hands only.
  Mesh mesh;                           // the prepared mesh
  std::vector<int> tips;               // prepared vertices of the tips, thumb, fore, middle, ring, little
  int palm = -1;
  std::vector<int> junctions;          // little, fore, middle junction (hand_handedness's order)
  double palm_frame = 0;               // palm_frame_handedness at the labels (issue 15's tip formula)
  double junction_frame = 0;           // hand_handedness at the labels: the ground truth's sign
  std::vector<double> tip_distance;    // per tip, the geodesic distance to the nearest extreme point
  std::vector<int> extreme_tip;        // per extreme point, the nearest tip (0-4) within tip_radius, else −1
  int tips_found = 0;
  // The extremes' protrusion_cycle (core/protrusion_frame.hpp) as letters: T F M R L for the tip an
  // extreme is on (extreme_tip), w for none ("wTFMRL": the wrist, then the tips in order).
  std::string cycle;
  PointSetData tip_srds;               // the SRDs of the five tips, label order
};

struct ChiralityPair {
  int a = 0, b = 0;  // positions into ChiralityRun::shapes, a the query
  bool truth = false;  // true: opposite handedness
  bool mirrored = false;
  double margin = 0;
  double similarity = 0;  // the kAny match's cost per tuple
  int tips_found_a = 0, tips_found_b = 0;
  bool tips_mirrored = false;  // hands
  double tips_margin = 0;
  bool palm_mirrored = false;  // hands
  // Hands: how the tips go under the chosen candidate's assignment and under the best
  // orientation-preserving (S) and orientation-reversing (R) candidates' (sign search only):
  // "true" (each tip found on both to the same tip), "exchanged" (thumb ↔ little, fore ↔ ring,
  // middle to middle), "other", or "" when not known.
  std::string assignment, same_assignment, mirror_assignment;
  // MatchResult::chirality_frame: the protrusion frame's agreement where it decided, else NaN.
  double frame = std::numeric_limits<double>::quiet_NaN();
  // Hands, where the frame decided: how its assignment (MatchResult::chirality_frame_assignment)
  // carries the tips, as `assignment`; "" otherwise.
  std::string frame_assignment;
  bool rerank_mirrored = false;  // Retrieve's rerank decision (core/retrieval.hpp rerank, the server's match options)
  double match_ms = 0;
};

struct ChiralityRun {
  std::vector<ChiralityShape> shapes;
  std::vector<ChiralityPair> pairs;
  double feature_seconds = 0, match_seconds = 0;
};

// Throws kNotFound when `data` (the shrec07 folder) is missing. `progress` gets one line per shape.
ChiralityRun run_chirality(const ShrecData& data, const ChiralityOptions& options,
                           const std::function<void(const std::string&)>& progress = {});

// The figures over the pairs whose query passes `query` (and whose target passes `target`):
// decision accuracy of the matcher, the tips and the palm frame; the chirality-same AUC (per query,
// the fraction of (same-handed, opposite-handed) pairs of its others ranked in that order, averaged)
// and how many queries have their own mirror below every same-handed shape.
struct ChiralitySummary {
  int pairs = 0, queries = 0;
  double accuracy = 0, tips_accuracy = 0, palm_accuracy = 0;
  double rerank_accuracy = 0;  // Retrieve's rerank decision (ChiralityPair::rerank_mirrored)
  double auc = 0;
  int own_mirror_below = 0;
  int frame_decided = 0;  // pairs the protrusion frame decided (MatchResult::chirality_frame finite)
  // Hands: pairs by ChiralityPair::assignment, and the decisions right among the "true" ones.
  int assignment_true = 0, assignment_exchanged = 0, assignment_other = 0, right_given_true = 0;
};
ChiralitySummary summarise(const ChiralityRun& run, const std::function<bool(const ChiralityShape&)>& query,
                           const std::function<bool(const ChiralityShape&)>& target);

}  // namespace srd::eval
