#pragma once
// Generated shapes: the project's own ground truth for tests, benchmarks and the demo.

#include <array>
#include <string>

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
// It is chiral on purpose (DESIGN §1): a thumb-like bump on the left hand only, so its mirror
// is not merely another pose of it.
enum class Landmark { kHeadTop = 0, kLeftHand, kRightHand, kLeftFoot, kRightFoot };
inline constexpr int kNumLandmarks = 5;
const char* landmark_name(Landmark landmark);  // "head_top", "left_hand", ...

// Joint bend angles in radians; the zero pose stands with arms spread 45° down.
struct HumanoidPose {
  double left_shoulder = 0, right_shoulder = 0;  // raise (+) / lower (−) the arm in its plane
  double left_elbow = 0, right_elbow = 0;        // bend forward
  double left_hip = 0, right_hip = 0;            // swing the leg forward (+) / back (−)
  double left_knee = 0, right_knee = 0;          // bend back
  double neck = 0;                               // tilt the head sideways
};

struct HumanoidOptions {
  int subdivisions = 3;  // each level multiplies the face count by about 4
  HumanoidPose pose;
};

struct Humanoid {
  Mesh mesh;
  std::array<int, kNumLandmarks> landmarks{};  // vertex ids, indexed by Landmark
  int landmark(Landmark l) const { return landmarks[static_cast<int>(l)]; }
};

// Every pose has the same connectivity and landmark ids: vertex i of one pose corresponds to
// vertex i of every other pose. Re-posing is near-isometric.
Humanoid humanoid(const HumanoidOptions& options = {});

// DESIGN §1: mesh mirrored (x → −x, faces reversed) and left/right labels swapped, so the
// mirror's "left hand" is again the hand on its own left.
Humanoid mirrored(const Humanoid& humanoid);

}  // namespace srd
