#pragma once
// Generated shapes: the project's own ground truth for tests, benchmarks and the demo.

#include <array>
#include <string>
#include <vector>

#include "core/mesh.hpp"

namespace srd {

// Icosahedron subdivided `subdivisions` times, projected to the sphere: 10·4^n + 2 vertices.
Mesh icosphere(int subdivisions, double radius = 1.0);

// Torus with major radius R and minor radius r, major × minor vertices (quads split in two).
Mesh torus(int major_segments, int minor_segments, double major_radius = 1.0,
           double minor_radius = 0.35);

// Planar square patch [0, size]² in z = 0, (n+1)² vertices, triangles counter-clockwise (+z).
Mesh plane_patch(int n, double size = 1.0);

// The articulated humanoid: torso, head, two arms, two legs as ONE closed manifold genus-0
// mesh, with labelled landmark vertices. Its own left is +x (it faces −y, up is +z).
// It is chiral on purpose (docs/design.md §1): a thumb-like bump on the left hand only, so its mirror
// is not merely another pose of it. And it is intrinsically front/back asymmetric, as a person
// is (deep back and buttocks, shoulders rolled forward, hip joints in front of the buttocks, the
// neck set back): the SRD is intrinsic, so a front/back symmetric body would give an SRD equal
// to its own reflection and left could not be told from right (shapes.cpp, kTorsoLevels).
//
// Construction: an all-quad control cage of 226 quads (228 vertices) box-modelled from a torso
// block — neck and head extruded from the top, arms (shoulder ring, upper arm, elbow ring,
// forearm, hand) from the top row's sides, legs (hip ring, thigh, knee ring, shin) from the
// bottom, feet extruded forward from the ankles, the thumb from the left palm — posed, then
// Catmull-Clark subdivided and each quad split along its shorter diagonal in the zero pose.
// Height ~1.83 (soles at z ≈ 0.03), hand tips at x ≈ ±0.71 (y = −0.10), toes at y ≈ −0.34, the
// back at y ≈ +0.28.
// Vertex counts V = 226·4^n + 2 (triangles 2·(V − 2)):
//   subdivisions 1: 906   2: 3,618   3: 14,466   4: 57,858   5: 231,426
// Min triangle angle ~19.7° in the zero pose (levels 2-4), ~18.4° with 40-60° bends, ~17.8° with
// 70° bends (level 3); 4.4% of the zero pose's triangles have an angle below 25°. Landmarks are face points of the end-cap quads, so their ids are the same at every
// level (levels keep the coarser vertices' ids first).
// Generation: the stencils and triangles of a level are built once per process (~20-40 ms at
// level 3, ~100 ms at level 4) and cached; each further pose costs ~0.2 ms (level 3;
// tests/shapes_bench measures both). Thread-safe and deterministic.
enum class Landmark { kHeadTop = 0, kLeftHand, kRightHand, kLeftFoot, kRightFoot };
inline constexpr int kNumLandmarks = 5;
const char* landmark_name(Landmark landmark);  // "head_top", "left_hand", ...

// Joint bend angles in radians; the zero pose stands with arms spread 45° down. Each is a rigid
// rotation of the limb's cage beyond the joint, the ring at the joint turning by half of it.
// Bends up to ±70° do not self-intersect, except that lowering an arm by more than 45° (below
// hanging straight down) pushes it into the torso.
struct HumanoidPose {
  double left_shoulder = 0, right_shoulder = 0;  // raise (+) / lower (−) the arm in its plane
  double left_elbow = 0, right_elbow = 0;        // bend forward
  double left_hip = 0, right_hip = 0;            // swing the leg forward (+) / back (−)
  double left_knee = 0, right_knee = 0;          // bend back
  double neck = 0;                               // tilt the head sideways
  // Out-of-plane turns at the shoulders and hips (issue 22's unseen poses), applied after the
  // bends above about the same pivots; at 0 (the default) the pose is bit-identical to one
  // without them.
  double left_arm_swing = 0, right_arm_swing = 0;  // swing the arm forward (+) about the lateral axis
  double left_leg_cross = 0, right_leg_cross = 0;  // swing the leg toward (+) / across the midline
};

// The unseen-pose test set's poses (issue 22; never used to choose a parameter): "sitting"
// (thighs forward 85°, knees 90°, arms lowered with the elbows bent 70°), "crouching" (thighs
// 70°, knees 120°, arms swung forward 60°), "crossed" (each leg turned 18° across the midline, so
// the shins cross; arms swung forward 80°, elbows bent 100°). They are intrinsic bends like any
// other — the connectivity is the same; crossed limbs pass through each other, which the
// intrinsic features do not see — but beyond the ±70° of the tests' poses. Throws
// kInvalidArgument for another name.
HumanoidPose named_pose(const std::string& name);

struct HumanoidOptions {
  int subdivisions = 3;  // in [1, 5]; each level multiplies the face count by 4
  HumanoidPose pose;
  // Length of the left arm beyond its shoulder ring, relative to the right arm's, in [0.5, 2].
  // At 1 the body is bilaterally symmetric but for the thumb bump, so its mirror is congruent to
  // a pose of itself (left/right swapped, docs/design.md §1) and no descriptor can tell them apart;
  // other values make the body intrinsically chiral. Connectivity and ids do not change.
  double left_arm_scale = 1.0;
};

struct Humanoid {
  Mesh mesh;
  std::array<int, kNumLandmarks> landmarks{};  // vertex ids, indexed by Landmark
  // The tip of the chiral thumb bump (on the left hand; mirrored() keeps the vertex, which is
  // then on the mirror's right hand). Not a landmark: the SRD pipeline never sees it.
  int thumb_tip = -1;
  int landmark(Landmark l) const { return landmarks[static_cast<int>(l)]; }
};

// Every pose has the same connectivity and landmark ids: vertex i of one pose corresponds to
// vertex i of every other pose. Re-posing is near-isometric: bending all nine joints by 20-60°
// changes the total area by 1.2% and edge lengths by 0.05% (median) / 15% (95th percentile, at
// the joints). Throws kInvalidArgument for subdivisions outside [1, 5] or a non-finite angle.
Humanoid humanoid(const HumanoidOptions& options = {});

// docs/design.md §1: mesh mirrored (x → −x, faces reversed) and left/right labels swapped, so the
// mirror's "left hand" is again the hand on its own left.
Humanoid mirrored(const Humanoid& humanoid);

// An open-boundary variant (issue 22: scans come without hands and feet): the mesh without every
// face that has a vertex within `radius` (shortest path along edges, so the same vertices in
// every pose) of one of the `cut` landmarks, and without the vertices left unreferenced; each
// cut opens one boundary loop. kept_vertex[i]: the humanoid's id of vertex i. Throws
// kInvalidArgument for a radius not positive or not finite, or a landmark out of range.
struct CutHumanoid {
  Mesh mesh;
  std::vector<int> kept_vertex;
};
CutHumanoid cut_landmarks(const Humanoid& humanoid, const std::vector<Landmark>& cut, double radius);

}  // namespace srd
