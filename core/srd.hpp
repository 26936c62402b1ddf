#pragma once
// Gradient fields, signed angle fields and the Symmetry Robust Descriptor (paper §3-4,
// docs/design.md §2-3).
//
// Tuple (a, b, c, d): field 1 is the signed angle between ∇f_ab and ∇f_cd, field 2 between
// ∇f_ac and ∇f_bd (the paper's "switching of the second and third points"). The SRD is the
// k × k joint histogram of (θ1, θ2) over faces, area-weighted, normalised to sum 1 over the
// faces kept; row = field-1 bin. Reflecting the surface negates both angles, so a mirrored
// shape's SRD at the corresponding tuple is H[k−1−i][k−1−j].

#include <array>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/gradient.hpp"
#include "core/harmonic.hpp"
#include "core/laplacian.hpp"
#include "core/mesh.hpp"

namespace srd {

enum class SrdMetric { kL1, kL2, kChiSquared };
// "l1", "l2", "chi2" (core/enum_names.hpp's table); parse throws kInvalidArgument otherwise.
SrdMetric parse_srd_metric(std::string_view name);
const char* srd_metric_name(SrdMetric metric);

struct SrdOptions {
  int bins = 6;  // k, even (docs/design.md §3: the mirror rule needs a bin edge at 0)
  // A face is left out of a histogram when any of the four gradients its two angles use is
  // shorter than this fraction of that pair field's median |∇f| (docs/design.md §2). Gradients vanish on
  // limbs without a source and at saddles, where their direction is noise. Tested in
  // tests/srd_test.cpp (SrdOnHumanoid.ThresholdLeavesOutTheFacesBelowItsFractionOfTheMedian).
  double gradient_threshold = 1e-3;
  // Soft binning: a face's weight is split bilinearly between the bins whose centres bracket
  // its (θ1, θ2), circularly (bin k−1 and bin 0 are neighbours across ±π). Hard binning puts a
  // face with θ = π − ε and one with −π + ε in opposite corner bins, so anti-parallel gradients
  // (θ ≈ ±π, common) fall on either side by noise. Centres are symmetric about 0, so the mirror
  // and π-shift rules stay exact.
  bool soft_bins = false;
  // Confidence weighting: a face's area is multiplied by Π over the four gradients its two angles
  // use of min(|∇f| / median |∇f|, 1)^gradient_weight (the median over that pair field's faces).
  // A weak gradient's direction is decided by small variations of a nearly constant field — on a
  // limb that holds neither source, in the fold of a sitting body's hip — so these faces move
  // with pose and mesh; the threshold above only drops the vanishing ones. 0 weights by area
  // alone (the paper's). The weight depends only on the four pairs, not their order, so the
  // mirror and π-shift rules stay exact. Chosen by the permutation study (docs/results.md).
  double gradient_weight = 0.25;
};
void validate(const SrdOptions& options);  // throws kInvalidArgument for odd or small k


// θ_i = atan2(dot(cross(a_i, b_i), n_i), dot(a_i, b_i)) ∈ (−π, π]: the paper's eq. 2-3,
// computed stably. Inputs need not be unit length.
double signed_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& n);

// bin(θ) = min(k − 1, floor((θ + π) / (2π / k))), clamped to [0, k − 1].
int angle_bin(double theta, int bins);
// Adds `weight` at (θ1, θ2) to the k × k histogram h (row = θ1's bin): into one bin
// (angle_bin), or soft, split over the four bins around it (SrdOptions::soft_bins).
void add_to_histogram(Eigen::MatrixXd& h, double theta1, double theta2, double weight, bool soft);
int n_choose_4(int n);

struct Descriptor {
  Eigen::MatrixXd histogram;  // k × k, sums to 1 (all zero if every face was left out)
  int faces_left_out = 0;
};

Eigen::MatrixXd mirrored_descriptor(const Eigen::MatrixXd& histogram);
// L1: Σ|a − b|; L2: sqrt(Σ(a − b)²); chi-squared: ½ Σ (a − b)² / (a + b), empty bins skipped.
double descriptor_distance(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, SrdMetric metric);

// Everything the SRDs of one source set need, computed once: the face normals and areas, and
// the unit gradient of f_pq for every pair of sources with its keep mask. ∇f_pq is a positive
// multiple of ∇g_q − ∇g_p (docs/design.md §2), so one sparse product G · green serves all pairs.
class PairGradients {
 public:
  PairGradients(const Mesh& mesh, const HarmonicFields& fields, const SrdOptions& options = {});
  // The same with the mesh's gradient operator already built (the heat method has one).
  PairGradients(const Mesh& mesh, const SparseMatrix& gradient, const HarmonicFields& fields,
                const SrdOptions& options = {});

  // Signed angle between ∇f_ab and ∇f_cd per face (a, b, c, d: positions in the source set);
  // NaN where the face is left out.
  Eigen::VectorXd angle_field(int a, int b, int c, int d) const;

  // The SRD of the tuple (a, b, c, d) of source positions.
  Descriptor descriptor(int a, int b, int c, int d) const;
  // Per face, the histogram weight of the tuple (a, b, c, d): the area times the confidence of
  // ∇f_ab, ∇f_cd, ∇f_ac and ∇f_bd (SrdOptions::gradient_weight).
  Eigen::VectorXd face_weights(int a, int b, int c, int d) const;
  // The confidence of ∇f_ab on one face (1 when SrdOptions::gradient_weight is 0).
  float confidence(int a, int b, int face) const;

  // Unit gradient of f_ab on every face (zero rows where |∇f| is 0).
  FaceVectors unit_gradient(int a, int b) const;
  // The same on one face, read in place (−∇f_ba when a > b).
  Eigen::Vector3d unit_gradient(int a, int b, int face) const;
  bool kept(int a, int b, int face) const;

  int num_sources() const { return num_sources_; }
  const SrdOptions& options() const { return options_; }
  const Eigen::VectorXd& areas() const { return areas_; }
  const FaceVectors& normals() const { return normals_; }

 private:
  int pair_index(int a, int b) const;  // of the unordered pair {a, b}, a ≠ b
  void check_pair(int a, int b) const;
  int num_sources_;
  SrdOptions options_;
  Eigen::VectorXd areas_;
  FaceVectors normals_;
  std::vector<FaceVectors> unit_;          // per pair a < b: unit ∇f_ab
  std::vector<std::vector<char>> keep_;    // per pair a < b: gradient above threshold
  std::vector<std::vector<float>> confidence_;  // per pair a < b: min(|∇f| / median, 1)^weight; empty if weight 0
};

// The pair gradients at chosen vertices, for comparing angle fields point by point across a map
// (the matcher's choice of embedding signs, MatchOptions::orient_embedding). Per vertex the unit normal
// (area-weighted over its faces) and, per pair a < b of sources (PairGradients' order), the
// area-weighted mean over its faces of the unit ∇f_ab times its confidence (0 where the face is
// left out), projected into the tangent plane: its direction is the field's, its length ≤ 1 how
// far it can be trusted (short where the faces disagree, as at a source, or the field is weak).
struct PointGradients {
  Eigen::MatrixXf normals;    // n × 3
  Eigen::MatrixXf gradients;  // n × 3P, pair p in columns 3p..3p+2
  int num_sources = 0;
  bool empty() const { return normals.rows() == 0; }
  // Row-major index of the unordered pair {a, b}, a ≠ b, as PairGradients stores it.
  int pair_index(int a, int b) const;
  // ∇f_ab at point i (−∇f_ba when a > b).
  Eigen::Vector3f gradient(int i, int a, int b) const;
};
PointGradients point_gradients(const Mesh& mesh, const PairGradients& gradients,
                               const std::vector<int>& vertices);

}  // namespace srd

namespace srd {

// One-shot: the SRD of one tuple of vertex ids on a prepared (normalised, oriented) mesh, with
// its own factorization. The classes above are the way to compute many.
Descriptor tuple_descriptor(const Mesh& mesh, const std::array<int, 4>& tuple,
                            const SrdOptions& options = {});

}  // namespace srd

namespace srd {

// The SRD of every ordered 4-tuple of distinct points of a source set (docs/design.md §3), stored as
// three joint histograms per 4-subset and derived for each of its 24 orderings.
//
// A 4-subset {p0 < p1 < p2 < p3} has three pair partitions A = {p0p1|p2p3}, B = {p0p2|p1p3},
// C = {p0p3|p1p2}, each with one base angle field θ_X = angle(∇f_{p0 w}, ∇f_{y z}) (y < z). A
// tuple's field is some partition's θ_X up to orientation: swapping the two pairs negates it
// (angle(v, u) = −angle(u, v)); reversing one pair negates one gradient (f_qp = 1 − f_pq), a
// shift by π. With k even and bins symmetric about 0, negation maps bin i to k−1−i and the π
// shift maps i to (i + k/2) mod k — exact up to faces within rounding of a bin edge. So C(n, 4)
// × 3 histograms (H_AB, H_AC, H_BC) give all n!/(n−4)! SRDs: 3 instead of 24 per subset.
class TupleDescriptors {
 public:
  TupleDescriptors() = default;
  // All 4-subsets of the gradients' sources (n ≤ 16), in parallel.
  explicit TupleDescriptors(const PairGradients& gradients);
  // From stored values (see histograms()); throws kInvalidArgument on inconsistent sizes.
  TupleDescriptors(int num_points, int bins, std::vector<float> histograms);

  // The SRD of the ordered tuple (a, b, c, d) of distinct point positions.
  Eigen::MatrixXd descriptor(int a, int b, int c, int d) const;
  // The same, written into `out` (k × k), without allocating: the matcher's hot path.
  void descriptor_into(const std::array<int, 4>& tuple, Eigen::MatrixXd& out) const;

  int num_points() const { return num_points_; }
  int bins() const { return bins_; }
  // C(n, 4) × 3 × k² values: subsets in colexicographic order (rank C(p0,1) + C(p1,2) +
  // C(p2,3) + C(p3,4)), each with H_AB, H_AC, H_BC row-major (row = first partition's bin).
  const std::vector<float>& histograms() const { return histograms_; }

 private:
  int subset_index(const std::array<int, 4>& sorted) const;
  int num_points_ = 0;
  int bins_ = 0;
  std::vector<float> histograms_;
  std::vector<int> binomial_;  // C(m, r) table for subset ranking, (n + 1) × 5
};

}  // namespace srd
