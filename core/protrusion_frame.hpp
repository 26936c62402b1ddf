#pragma once
// The protrusion frame (docs/design.md §4.4): an extrinsic orientation test of an extreme
// assignment, for the handedness decisions the SRD cannot make (chirality any, small margin).
//
// Why the SRD cannot make them on a hand: a hand is a thin plate, and the reflection through the
// plate's mid-plane (palm ↔ back, every finger tip fixed) is an orientation-reversing near-isometry.
// Every intrinsic measure that sees orientation — the SRD's signed angles, their histograms, a
// cyclic order of geodesic directions — reads the same under it, up to the palm-back asymmetry
// that is left. What tells a palm from a back is extrinsic: the fingers curl toward the palm.
//
// The frame of a shape, given m ≥ 3 of its extreme points (in the order an assignment pairs them):
//   - the centre c: the sparse point whose largest geodesic distance to them is the smallest;
//   - each extreme e's base b_e: the sparse point nearest the geodesic from c to e at the fraction
//     `base_fraction` of its length (minimising |d(x, c) − α d(c, e)| + d(x, c) + d(x, e) − d(c, e)):
//     on a hand the root of the finger, where the palm is near rigid whatever the finger does;
//   - the up direction u: the normal of the least-squares plane through c and the bases, turned to
//     the side the extremes lie on (Σ_e (p_e − p_c) · u > 0): the side the fingers curl toward;
//   - per pair of extremes (i, j), s_ij = ((b_i − c) × (b_j − c)) · u, the turn from i's root to j's
//     seen from that side. A mirror image negates every s_ij.
// Two shapes' frames agree by ρ = Σ s_ij s'_π(i)π(j) / Σ |s_ij s'_π(i)π(j)| ∈ [−1, 1]: +1 the assignment
// keeps every turn (same handedness), −1 reverses every one (mirror images).
//
// It needs the sparse points' positions (ShapeFeatures::sparse_positions); features stored before
// them have none and the test is not made. It is not bending invariant: a shape whose extremes do
// not lie to one side of the plane through their roots (a standing body, a flat hand) has no
// curl side, and its ρ is noise — the matcher uses it only where the SRD's margin is small.
//
// The cyclic order (docs/design.md §4.6). Seen from u, the roots of all of a shape's extremes lie
// in an angular order around c: on a hand thumb, fore, middle, ring, little finger, wrist, and a
// mirror image reverses it. An assignment that carries one shape's order onto the other's keeps
// it (a rotation of the cycle: same handedness) or reverses it (a reflection: mirror images); ρ
// of such an assignment is ±1 up to roots more than half a turn apart. An assignment that is one
// transposition off the truth (two crossed fingers, a folded thumb the sign search put beside the
// wrong neighbour) makes ρ a mix of both signs; the cyclic-order assignments nearest it keep the
// sign. The matcher decides by the frame of the best-scoring cyclic-order assignment.

#include <vector>

#include "core/features.hpp"

namespace srd {

// One shape's frame over its listed extremes (positions into ShapeFeatures::extreme; docs/design.md
// §4.4, §4.7): the centre c (the sparse point whose farthest listed extreme is nearest), each
// extreme's root b_e − c in list order (b_e the sparse point nearest the geodesic c → e at
// `base_fraction` of its length) and the up direction u (the scatter's least axis), turned by
// `side_fraction` as protrusion_frame_agreement says. Needs sparse positions.
struct ProtrusionFrame {
  Eigen::Index centre = 0;
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> roots;
};
ProtrusionFrame protrusion_frame(const ShapeFeatures& features, const std::vector<int>& listed, double base_fraction,
                                 double side_fraction);

// The shape's extremes (positions into ShapeFeatures::extreme) in their angular order around the
// up direction of the frame over all of them (counter-clockwise seen from u, starting anywhere);
// empty without sparse positions or with fewer than 3 extremes.
std::vector<int> protrusion_cycle(const ShapeFeatures& features, double base_fraction);

// Every assignment of the extremes `assignment` pairs (per source extreme its target extreme or −1:
// the match's) that carries the source's protrusion_cycle, restricted to them, onto the target's:
// keeping the order (`reverses` false: the m rotations) or reversing it (true: the m reflections),
// 2m of them, rotations first, each by its shift. Empty without sparse positions or with fewer
// than 3 paired extremes. Which extremes take part is the match's choice (when the counts differ,
// the sign search leaves out the lowest-HKS source extremes, the partial search its own); trying
// every subset of the longer cycle instead costs C(n_large, m) times as much (docs/chirality.md).
struct CyclicAssignment {
  std::vector<int> assignment;
  bool reverses = false;
};
std::vector<CyclicAssignment> cyclic_order_assignments(const ShapeFeatures& source, const ShapeFeatures& target,
                                                       const std::vector<int>& assignment, double base_fraction);

// ρ of the frames of the assigned extremes (per source extreme its target extreme or −1; at least
// 3 assigned); NaN when either shape has no sparse positions or fewer than 3 are assigned.
// `side_fraction` chooses which side u is turned to: 0, the side the extremes lie on
// (Σ_e (p_e − p_c) · u > 0, the curl side of a hand); f in (0, 1), the side the protrusions' last
// segments point to (Σ_e (p_e − p_q) · u > 0, q the sparse point nearest the geodesic c → e at f
// of its length): on a body, the toes' side — its front (docs/design.md §4.7).
double protrusion_frame_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                                  const std::vector<int>& assignment, double base_fraction,
                                  double side_fraction = 0.0);

}  // namespace srd
