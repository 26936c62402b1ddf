#pragma once
// The permutation test of the paper's §6 (docs/design.md §5): how well a score over a labelled point
// set singles out the label-preserving correspondence among all n! permutations.
//
// For source points p_1 … p_n (label order) and target points q_1 … q_n, every permutation π of
// the target points is scored, lower is better:
//   SRD: C(π) = Σ over the cyclic tuples T_i of the source points of d(SRD_s(T_i), SRD_t(π(T_i)))
//        (core/matcher.hpp's srd_assignment_cost, chirality same: orientation-preserving maps);
//   GDD: Σ_{i<j} |d_A(i, j) − d_B(π(i), π(j))|, area-1 geodesic distances;
//   ICD: Sun, Chen, Funkhouser 2010 (client/eval/icd.hpp, with its guessed choices).
// The identity's rank is 1 + the number of OTHER permutations scoring ≤ the identity: ties count
// against it, so a score that cannot tell two permutations apart never ranks first.
//
// Per mesh, ONE factorization of the grounded Laplacian (docs/design.md §2) serves the harmonic fields of
// the n points (SRDs) and the Poisson step of the heat-method geodesics (GDD, ICD); the heat step
// factors M + tL once. Multi-column solves: n columns each.

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "client/eval/icd.hpp"
#include "core/matcher.hpp"
#include "core/mesh.hpp"
#include "core/srd.hpp"

namespace srd::eval {

// docs/design.md §5: the SHREC'07 classes of the permutation test, their labels (corrs/cK.info, in the
// order the permutations act on) and meshes (human: all but 16 and 18, as BIM).
struct PermutationClass {
  std::string name;
  std::vector<int> labels;
  std::vector<int> meshes;
};
const std::vector<PermutationClass>& permutation_classes();  // human, hand, armadillo

// The hand labels of the handedness split (corrs/c10.info), in hand_handedness's order.
struct HandLabels {
  static constexpr int kPalm = 12, kLittleJunction = 2, kForeJunction = 8, kMiddleJunction = 6;
  static constexpr int kThumbTip = 11, kForeTip = 9, kMiddleTip = 7, kRingTip = 5, kLittleTip = 3;
};

enum class PermutationMethod { kSrd, kIcd, kGdd };
PermutationMethod parse_permutation_method(std::string_view name);  // "srd", "icd", "gdd"
const char* permutation_method_name(PermutationMethod method);

struct PointSetOptions {
  std::vector<int> bins = {6};  // SRD tables for each of these k (the parameter study)
  double gradient_threshold = SrdOptions{}.gradient_threshold;
  bool soft_bins = SrdOptions{}.soft_bins;
  double gradient_weight = SrdOptions{}.gradient_weight;
  IcdOptions icd;
  double heat_t_factor = 1.0;  // heat-method t = factor · h² (core/geodesic.hpp)
};

// What the permutation scores of one labelled point set on one mesh need.
struct PointSetData {
  std::vector<int> points;                 // vertex ids of the prepared mesh, label order
  std::map<int, TupleDescriptors> srds;    // per k: the SRD of every ordered 4-tuple
  Eigen::MatrixXd distances;               // n × n geodesic distances (area-1 mesh), symmetrised
  IntersectionConfiguration icd;
};

// The mesh must be prepared (normalised to area 1, outward, connected). Throws
// kInvalidArgument for fewer than 4 or repeated points.
PointSetData point_set_data(const Mesh& mesh, const std::vector<int>& points,
                            const PointSetOptions& options = {});

struct PermutationScore {
  std::vector<int> perm;  // perm[i]: the target point (position in the target set) of source point i
  double score = 0;
};

struct PermutationRanking {
  std::vector<PermutationScore> permutations;  // best (lowest) first; ties in lexicographic order
  int identity_rank = 0;
};

struct RankOptions {
  PermutationMethod method = PermutationMethod::kSrd;
  int bins = 6;  // must be one of the PointSetOptions::bins both sides were computed with
  SrdMetric metric = SrdMetric::kChiSquared;
  // SRD only: kSame scores orientation-preserving maps (the test's default); kMirror compares
  // with the target's mirrored SRDs (a left hand against a right one, docs/design.md §3).
  Chirality chirality = Chirality::kSame;
  TupleSet tuples = TupleSet::kCyclic;  // SRD only: the tuples of C(π) (core/matcher.hpp)
};

// Scores all n! permutations (n ≤ 8). Throws kInvalidArgument on sets of different sizes or
// a missing k.
PermutationRanking rank_permutations(const PointSetData& source, const PointSetData& target,
                                     const RankOptions& options = {});

// Handedness of a hand from labelled vertices on its body (the permutation test's left/right
// split): the sign of (across × along) · n, where across = fore − little (the outside junctions of
// the forefinger and the little finger: the knuckle line, pointing to the thumb side), along =
// middle − palm (the middle finger's junction minus the centre of the palm: towards the
// fingers), and n the outward normal at the palm centre (area-weighted mean of the face normals
// of the palm vertex's 2-ring on the outward-oriented prepared mesh). Junctions rather than
// finger tips, so that bent or spread fingers do not change the answer. Returned normalised by
// |across| |along|, in [−1, 1]. A right hand gives > 0: palm towards the viewer (n = +z, x right,
// y up), fingers up, its thumb side is on the right, so across ≈ +x, along ≈ +y and
// across × along ≈ +z; its mirror, a left hand, gives < 0. Near 0 the test cannot decide.
double hand_handedness(const Mesh& mesh, int palm, int little_junction, int fore_junction, int middle_junction);

// The outward unit normal at `vertex`: the area-weighted mean of the face normals of its 2-ring
// (faces all of whose vertices are within two edges of it) on an outward-oriented mesh.
Eigen::Vector3d ring_normal(const Mesh& mesh, int vertex);

// Handedness of a hand by issue 15's palm frame, from its finger TIPS: the sign of
// ((thumb − palm) × (little − palm)) · n, n = ring_normal at the palm centre, returned normalised
// by |thumb − palm| |little − palm|, in [−1, 1]. Same convention as hand_handedness: a right hand
// (palm towards the viewer, fingers up, thumb on the right) gives > 0, its mirror < 0.
double palm_frame_handedness(const Mesh& mesh, int palm, int thumb_tip, int little_tip);

// 1 + the number of entries other than `index` with score ≤ scores[index].
int rank_with_ties_against(const std::vector<double>& scores, int index);

// The distribution of the identity's rank over pairs (the paper's Figure 5): how many pairs,
// and how many of them rank it first, in the top 2, 5 and 10.
struct RankHistogram {
  int pairs = 0, first = 0, le2 = 0, le5 = 0, le10 = 0;
  void add(int rank);
  double fraction(int count) const { return pairs ? static_cast<double>(count) / pairs : 0.0; }
};

}  // namespace srd::eval
