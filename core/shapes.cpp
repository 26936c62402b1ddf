#include "core/shapes.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <limits>
#include <queue>
#include <functional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SparseCore>

#include "core/catmull_clark.hpp"
#include "core/error.hpp"

namespace srd {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::int64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::int64_t>(a) << 32) | static_cast<std::uint32_t>(b);
}

Mesh to_mesh(const std::vector<Eigen::Vector3d>& points, const std::vector<std::array<int, 3>>& tris) {
  Mesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) mesh.vertices.row(static_cast<Eigen::Index>(i)) = points[i];
  mesh.faces.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t f = 0; f < tris.size(); ++f)
    for (int k = 0; k < 3; ++k) mesh.faces(static_cast<Eigen::Index>(f), k) = tris[f][k];
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// The humanoid's control cage.
//
// Built at rest in a T-pose (arms along ±x, legs along −z, head along +z) by extruding quads of
// a torso box; the zero pose lowers the arms 45° at the shoulders. Every cage vertex follows one
// rigid transform of a small skeleton: a chain (a limb or the neck) of up to two joints, and a
// level saying how much of the chain's rotation applies. The ring AT a joint turns by half the
// joint's angle, so it lies in the bisector plane of the bend and the subdivided surface bends
// smoothly instead of creasing. (Widening that ring by 1/cos(θ/2), a true mitre, was tried: it
// halved the area change but raised the 95th-percentile edge change and lowered the minimum
// angle, so the ring stays rigid.)

enum Chain : int { kTorso = 0, kNeck, kLeftArm, kRightArm, kLeftLeg, kRightLeg, kNumChains };
enum RigLevel : int {
  kRigid = 0,           // torso, or the part of a chain before its first joint ring
  kHalfFirst,           // the ring at the first joint (shoulder, hip, neck)
  kFirst,               // the first segment (upper arm, thigh, head)
  kFirstHalfSecond,     // the ring at the second joint (elbow, knee)
  kFirstSecond,         // the second segment (forearm and hand, shin and foot)
  kNumLevels
};

struct Rig {
  int chain = kTorso;
  int level = kRigid;
};

struct Joint {
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // positive angle = the pose field's sense
};

struct Cage {
  std::vector<Eigen::Vector3d> rest;
  std::vector<Rig> rig;
  std::vector<std::array<int, 4>> quads;  // counter-clockwise seen from outside
  std::array<std::array<Joint, 2>, kNumChains> joints{};
  std::array<int, kNumLandmarks> tip_faces{};  // end-cap quads whose face points are the tips
  int thumb_face = -1;

  int add_vertex(const Eigen::Vector3d& p, Rig r) {
    rest.push_back(p);
    rig.push_back(r);
    return static_cast<int>(rest.size()) - 1;
  }
};

// One cross-section of a limb: its centre and half-extents along the limb frame's u and w axes.
struct Ring {
  Eigen::Vector3d center;
  double hu;
  double hw;
  int level;
};

// The corners of an extruded face keep their place in the limb frame: su/sw are the signs of a
// corner along u and w, the same for every ring of the tube.
struct Tube {
  std::array<double, 4> su{};
  std::array<double, 4> sw{};
  std::vector<std::array<int, 4>> sides;  // per ring: side quad k joins corners k and k+1
  int cap = -1;                           // the end-cap quad (it reuses the base face's index)

  // The side quad of ring `ring` whose two corners lie on the `sign` side along w (u if !along_w).
  int side(int ring, bool along_w, double sign) const {
    const auto& s = along_w ? sw : su;
    for (int k = 0; k < 4; ++k)
      if (s[k] == sign && s[(k + 1) % 4] == sign) return sides[ring][k];
    throw Error(ErrorKind::kInternal, "humanoid cage: tube has no side facing the requested way");
  }
};

// Box-modelling extrusion: the base quad (a, b, c, d) becomes the cap of a tube; each ring adds
// four side quads (a, b, b', a') whose orientation continues the base face's, so the cage stays
// closed, manifold and outward.
Tube extrude_tube(Cage& cage, int face, const Eigen::Vector3d& u, const Eigen::Vector3d& w,
                  int chain, const std::vector<Ring>& rings) {
  Tube tube;
  std::array<int, 4> prev = cage.quads[face];
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (int k = 0; k < 4; ++k) center += cage.rest[prev[k]] / 4.0;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d d = cage.rest[prev[k]] - center;
    tube.su[k] = d.dot(u) > 0 ? 1.0 : -1.0;
    tube.sw[k] = d.dot(w) > 0 ? 1.0 : -1.0;
  }
  for (const Ring& ring : rings) {
    std::array<int, 4> next{};
    for (int k = 0; k < 4; ++k)
      next[k] = cage.add_vertex(ring.center + tube.su[k] * ring.hu * u + tube.sw[k] * ring.hw * w,
                                Rig{chain, ring.level});
    std::array<int, 4> sides{};
    for (int k = 0; k < 4; ++k) {
      const int k1 = (k + 1) % 4;
      sides[k] = static_cast<int>(cage.quads.size());
      cage.quads.push_back({prev[k], prev[k1], next[k1], next[k]});
    }
    cage.quads[face] = next;
    tube.sides.push_back(sides);
    prev = next;
  }
  tube.cap = face;
  return tube;
}

// Cage dimensions. Height ~1.8 from the soles (z ≈ 0.03 after subdivision) to the head top. Ring spacing along a limb
// is kept close to the limb's cross-section side so that cage quads are near-square: Catmull-Clark
// keeps a cage quad's aspect ratio in its 4^n children, which sets the triangle quality.
//
// Front/back asymmetry, INTRINSIC on purpose. The SRD is intrinsic, and a body that is
// intrinsically front/back symmetric (an orientation-reversing self-isometry fixing the hand and
// foot tips) has SRD ≈ its own reflection, so the descriptor could not tell left from right on
// it (bending limbs does not help: it is near-isometric). A person is not such a body, and
// neither is this one: the back is deep (buttocks, shoulder blades: the torso's back wall bulges
// 0.13-0.17 behind its back corners) while the front is flat and a little narrower, the
// shoulders are rolled forward (the arms hang from the front half of the side walls, y = −0.10),
// the hip joints sit in front of the buttocks (legs at y = −0.07), and the neck rises from
// behind the torso's middle (y = +0.02). Why these: the harmonic fields of the paper's tuple are conformal
// invariants and the four limb roots of a left/right symmetric body always admit an
// anti-conformal involution fixing them (their cross-ratio is real), so the SRD's distance to
// its reflection is, up to binning, twice the kept area on the far side of that involution's
// fixed circle minus the area on the near side; the circle runs through the limb roots, so
// roots forward and bulk (torso back, head) behind is what moves area to one side. The limbs
// themselves are neutral (each root straddles the circle), so slimmer limbs (arms ×0.8, legs
// ×0.88 of the first version) and a larger neck and head (×1.2, ×1.12) add to it. Measured
// (level 3, area 1, k = 6, default threshold) for the tuple [right foot, left hand, left foot,
// right hand]: L1 to its reflection 0.0006 (first version) → 0.632 in the zero pose, 0.626 bent
// (srd_test's pose); what each change gave alone: arms forward 0.31-0.37, back bulge 0.10-0.20
// deep 0.32-0.41, both 0.45-0.50, plus slimmer limbs and the larger head 0.55-0.63. The price is
// triangle quality: the min angle went from 25.4° to 19.8° (zero pose, the crotch cap stretched
// by the buttocks). The real SHREC'07 humans give 0.22-0.72 (model 8: 0.70).
struct TorsoLevel {
  double z;
  double front_half_width, front_inner_x, front_y;  // the front wall: corners and inner columns
  double back_half_width, back_inner_x;
  double side_back_y;  // the back corners (the side walls run from front_y to here)
  double back_y;       // the back wall's inner columns (its bulge)
};
constexpr std::array<TorsoLevel, 5> kTorsoLevels = {{
    // crotch / hip line: the legs hang from the outer bottom cells, the buttocks behind them
    {0.90, 0.149, 0.040, -0.065, 0.165, 0.080, 0.115, 0.285},
    {1.04, 0.140, 0.041, -0.066, 0.155, 0.081, 0.116, 0.286},
    {1.18, 0.135, 0.042, -0.072, 0.150, 0.083, 0.122, 0.252},  // waist
    {1.31, 0.153, 0.044, -0.078, 0.170, 0.085, 0.128, 0.298},  // shoulder blades
    {1.45, 0.160, 0.044, -0.075, 0.178, 0.085, 0.125, 0.125},  // shoulder line: the top row's side cells carry the arms
}};
constexpr double kArmAxisZ = 1.38;          // centre of the top row's side cells
constexpr double kArmAxisY = -0.10;         // shoulders rolled forward
constexpr double kLegAxisY = -0.07;         // hip joints in front of the buttocks
constexpr double kNeckAxisY = 0.02;         // the neck rises from behind the torso's middle
// The shoulder pivot lies between the torso wall and the shoulder ring, so that lowering the arm
// swings that ring out and down instead of folding the armpit's quads flat against the torso.
constexpr double kShoulderPivotX = 0.21;
constexpr double kArmShoulderRingX = 0.290;  // the arm tube's first ring (kArm[0].along)
constexpr double kShoulderRestAngle = -kPi / 4;  // the zero pose lowers the T-pose arms 45°

// The quads of the torso that the neck, the arms and the legs are extruded from.
struct TorsoBases {
  std::array<int, 8> top_row{};  // the top row's side quads: 3 (+x) and 7 (−x) carry the arms
  int neck = -1;
  int left_leg = -1;
  int right_leg = -1;
};

// Torso: a stack of 8-vertex rings, counter-clockwise seen from +z, starting at its right-front
// corner (its right is −x, its front −y). Side quad k of a row joins ring corners k and k+1:
// 0-2 front, 3 left side (+x), 4-6 back, 7 right side (−x). Top and bottom are closed by three
// quads each, the middle top one the neck's base, the outer bottom ones the legs'.
TorsoBases add_torso(Cage& cage) {
  std::array<std::array<int, 8>, kTorsoLevels.size()> ring{};
  for (std::size_t l = 0; l < kTorsoLevels.size(); ++l) {
    const TorsoLevel& t = kTorsoLevels[l];
    const double xs[8] = {-t.front_half_width, -t.front_inner_x, t.front_inner_x, t.front_half_width,
                          t.back_half_width,   t.back_inner_x,   -t.back_inner_x, -t.back_half_width};
    const double ys[8] = {t.front_y,     t.front_y,     t.front_y,     t.front_y,
                          t.side_back_y, t.back_y,      t.back_y,      t.side_back_y};
    for (int k = 0; k < 8; ++k)
      ring[l][k] = cage.add_vertex(Eigen::Vector3d(xs[k], ys[k], t.z), Rig{kTorso, kRigid});
  }
  TorsoBases bases;
  for (std::size_t l = 0; l + 1 < kTorsoLevels.size(); ++l)
    for (int k = 0; k < 8; ++k) {
      const int k1 = (k + 1) % 8;
      if (l + 2 == kTorsoLevels.size()) bases.top_row[k] = static_cast<int>(cage.quads.size());
      cage.quads.push_back({ring[l][k], ring[l][k1], ring[l + 1][k1], ring[l + 1][k]});
    }
  const auto add_quad = [&cage](const std::array<int, 4>& quad) {
    cage.quads.push_back(quad);
    return static_cast<int>(cage.quads.size()) - 1;
  };
  const auto& top = ring.back();
  const auto& bottom = ring.front();
  add_quad({top[0], top[1], top[6], top[7]});
  bases.neck = add_quad({top[1], top[2], top[5], top[6]});
  add_quad({top[2], top[3], top[4], top[5]});
  bases.right_leg = add_quad({bottom[7], bottom[6], bottom[1], bottom[0]});
  add_quad({bottom[6], bottom[5], bottom[2], bottom[1]});
  bases.left_leg = add_quad({bottom[5], bottom[4], bottom[3], bottom[2]});
  return bases;
}

// Neck and head along +z; the neck joint ring (pivot) sits between neck and head.
void add_head(Cage& cage, int neck_base) {
  auto at = [](double z) { return Eigen::Vector3d(0, kNeckAxisY, z); };
  const Tube head = extrude_tube(cage, neck_base, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), kNeck,
                                 {{at(1.515), 0.060, 0.067, kRigid},
                                  {at(1.570), 0.062, 0.070, kHalfFirst},
                                  {at(1.630), 0.095, 0.112, kFirst},
                                  {at(1.705), 0.103, 0.119, kFirst},
                                  {at(1.775), 0.081, 0.092, kFirst},
                                  {at(1.830), 0.043, 0.052, kFirst}});
  cage.tip_faces[static_cast<int>(Landmark::kHeadTop)] = head.cap;
  cage.joints[kNeck][0] = {at(1.570), Eigen::Vector3d::UnitY()};  // tilt towards +x (axis = direction × motion)
}

// A limb's cross-section along its axis: position on the axis, half-extents, rig level.
struct LimbRing {
  double along, hu, hw;
  int level;
};

// The rings of a limb whose axis point at `along` is axis(along).
template <class Axis, std::size_t N>
std::vector<Ring> limb_rings(const std::array<LimbRing, N>& rings, Axis axis) {
  std::vector<Ring> out;
  for (const LimbRing& r : rings) out.push_back({axis(r.along), r.hu, r.hw, r.level});
  return out;
}

// Arms along ±x at rest (T-pose): x, then half-extents in (y, z); the hand is flat (thin along y).
constexpr std::array<LimbRing, 9> kArm = {{
    {kArmShoulderRingX, 0.060, 0.051, kHalfFirst},  // shoulder joint ring
    {0.370, 0.050, 0.046, kFirst},
    {0.450, 0.045, 0.042, kFirst},
    {0.530, 0.040, 0.038, kFirstHalfSecond},  // elbow joint ring
    {0.610, 0.038, 0.035, kFirstSecond},
    {0.690, 0.034, 0.032, kFirstSecond},
    {0.765, 0.026, 0.032, kFirstSecond},  // wrist
    {0.845, 0.024, 0.038, kFirstSecond},  // palm
    {0.925, 0.019, 0.029, kFirstSecond},  // finger tips (the hand's end cap)
}};

// docs/design.md §1 chirality: a thumb on the left hand only, on the palm segment's +z side (a T-pose
// palm faces forward, so the thumb points up), leaning towards the finger tips.
void add_thumb(Cage& cage, const Tube& left_arm) {
  const int base = left_arm.side(7, /*along_w=*/true, 1.0);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int v : cage.quads[base]) c += cage.rest[v] / 4.0;
  const Tube thumb = extrude_tube(cage, base, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), kLeftArm,
                                  {{c + Eigen::Vector3d(0.018, 0, 0.050), 0.030, 0.018, kFirstSecond}});
  cage.thumb_face = thumb.cap;
}

// The arm on the side of sign s (+1: the body's left, +x), chain kLeftArm or kRightArm.
void add_arm(Cage& cage, double s, int chain, int base) {
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(), ez = Eigen::Vector3d::UnitZ();
  const auto axis = [s](double x) { return Eigen::Vector3d(s * x, kArmAxisY, kArmAxisZ); };
  const Tube arm = extrude_tube(cage, base, ey, ez, chain, limb_rings(kArm, axis));
  cage.tip_faces[static_cast<int>(chain == kLeftArm ? Landmark::kLeftHand : Landmark::kRightHand)] = arm.cap;
  // Axis = limb direction × motion direction: raise towards +z, bend the elbow towards −y.
  cage.joints[chain][0] = {Eigen::Vector3d(s * kShoulderPivotX, kArmAxisY, kArmAxisZ), (s * ex).cross(ez)};
  cage.joints[chain][1] = {axis(kArm[3].along), (s * ex).cross(-ey)};
  if (chain == kLeftArm) add_thumb(cage, arm);
}

// Legs along −z at rest: z, then half-extents in (x, y).
constexpr double kLegAxisX = 0.1075;
constexpr std::array<LimbRing, 8> kLeg = {{
    {0.815, 0.058, 0.074, kHalfFirst},  // hip joint ring
    {0.705, 0.058, 0.067, kFirst},
    {0.600, 0.051, 0.058, kFirst},
    {0.500, 0.046, 0.049, kFirstHalfSecond},  // knee joint ring
    {0.390, 0.044, 0.049, kFirstSecond},
    {0.270, 0.038, 0.042, kFirstSecond},
    {0.140, 0.033, 0.037, kFirstSecond},  // ankle
    {0.030, 0.039, 0.044, kFirstSecond},  // sole (heel) cap
}};

// The leg on the side of sign s (chain kLeftLeg or kRightLeg), and the foot extruded forward
// (−y) from the front face of its last (ankle-to-sole) segment.
void add_leg(Cage& cage, double s, int chain, int base) {
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(), ez = Eigen::Vector3d::UnitZ();
  const auto axis = [s](double z) { return Eigen::Vector3d(s * kLegAxisX, kLegAxisY, z); };
  const Tube leg = extrude_tube(cage, base, ex, ey, chain, limb_rings(kLeg, axis));
  // Axis = (−z) × motion: swing the hip forward (−y), bend the knee back (+y).
  cage.joints[chain][0] = {axis(kLeg[0].along), (-ez).cross(-ey)};
  cage.joints[chain][1] = {axis(kLeg[3].along), (-ez).cross(ey)};
  const int foot_base = leg.side(static_cast<int>(kLeg.size()) - 1, /*along_w=*/true, -1.0);
  auto at = [&](double y, double z) { return Eigen::Vector3d(s * kLegAxisX, kLegAxisY + y, z); };
  const Tube foot = extrude_tube(cage, foot_base, ex, ez, chain,
                                 {{at(-0.125, 0.078), 0.046, 0.040, kFirstSecond},
                                  {at(-0.205, 0.060), 0.044, 0.032, kFirstSecond},
                                  {at(-0.275, 0.045), 0.036, 0.024, kFirstSecond}});
  cage.tip_faces[static_cast<int>(chain == kLeftLeg ? Landmark::kLeftFoot : Landmark::kRightFoot)] = foot.cap;
}

// Box-modelled from the torso block: head, then arms (the left one's thumb after it), then legs
// with their feet. The order fixes the cage's vertex and quad ids, and so the humanoid's.
Cage build_cage() {
  Cage cage;
  const TorsoBases bases = add_torso(cage);
  add_head(cage, bases.neck);
  add_arm(cage, 1.0, kLeftArm, bases.top_row[3]);
  add_arm(cage, -1.0, kRightArm, bases.top_row[7]);
  add_leg(cage, 1.0, kLeftLeg, bases.left_leg);
  add_leg(cage, -1.0, kRightLeg, bases.right_leg);
  return cage;
}

const Cage& humanoid_cage() {
  static const Cage cage = build_cage();  // magic static: built once, thread-safe
  return cage;
}

// The cage with its left arm stretched along x by `scale` from the shoulder ring out (its
// vertices and elbow pivot; the connectivity, and so the subdivision plan, are the same).
Cage scaled_left_arm(double scale) {
  Cage cage = humanoid_cage();
  auto stretch = [&](Eigen::Vector3d& p) { p.x() = kArmShoulderRingX + (p.x() - kArmShoulderRingX) * scale; };
  for (std::size_t i = 0; i < cage.rest.size(); ++i)
    if (cage.rig[i].chain == kLeftArm) stretch(cage.rest[i]);
  stretch(cage.joints[kLeftArm][1].pivot);
  return cage;
}

Eigen::Affine3d rotation_about(const Joint& joint, double angle) {
  return Eigen::Translation3d(joint.pivot) * Eigen::AngleAxisd(angle, joint.axis.normalized()) *
         Eigen::Translation3d(-joint.pivot);
}

// Forward kinematics on the cage: joint rotations are defined in the rest frame, so a distal
// segment's transform is (first joint) ∘ (second joint).
Eigen::Matrix<double, Eigen::Dynamic, 3> posed_cage(const Cage& cage, const HumanoidPose& pose) {
  std::array<std::array<double, 2>, kNumChains> angles{};
  angles[kNeck] = {pose.neck, 0};
  angles[kLeftArm] = {kShoulderRestAngle + pose.left_shoulder, pose.left_elbow};
  angles[kRightArm] = {kShoulderRestAngle + pose.right_shoulder, pose.right_elbow};
  angles[kLeftLeg] = {pose.left_hip, pose.left_knee};
  angles[kRightLeg] = {pose.right_hip, pose.right_knee};
  // The out-of-plane turns: about the lateral axis at the shoulders (forward: −y for an arm
  // below its shoulder), about the front/back axis at the hips (toward the midline).
  std::array<double, kNumChains> turns{};
  std::array<Eigen::Vector3d, kNumChains> turn_axes{};
  turns[kLeftArm] = pose.left_arm_swing, turns[kRightArm] = pose.right_arm_swing;
  turns[kLeftLeg] = pose.left_leg_cross, turns[kRightLeg] = -pose.right_leg_cross;
  turn_axes[kLeftArm] = turn_axes[kRightArm] = Eigen::Vector3d(-1, 0, 0);
  turn_axes[kLeftLeg] = turn_axes[kRightLeg] = Eigen::Vector3d(0, 1, 0);
  std::array<std::array<Eigen::Affine3d, kNumLevels>, kNumChains> transform;
  for (int c = 0; c < kNumChains; ++c) {
    const auto& j = cage.joints[c];
    const auto& a = angles[c];
    auto& t = transform[c];
    t[kRigid] = Eigen::Affine3d::Identity();
    t[kHalfFirst] = rotation_about(j[0], a[0] / 2);
    t[kFirst] = rotation_about(j[0], a[0]);
    if (turns[c] != 0) {  // only then: a zero turn leaves the transforms bit-identical
      const Joint turn{j[0].pivot, turn_axes[c]};
      t[kHalfFirst] = rotation_about(turn, turns[c] / 2) * t[kHalfFirst];
      t[kFirst] = rotation_about(turn, turns[c]) * t[kFirst];
    }
    t[kFirstHalfSecond] = t[kFirst] * rotation_about(j[1], a[1] / 2);
    t[kFirstSecond] = t[kFirst] * rotation_about(j[1], a[1]);
  }
  Eigen::Matrix<double, Eigen::Dynamic, 3> out(static_cast<Eigen::Index>(cage.rest.size()), 3);
  for (std::size_t i = 0; i < cage.rest.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = transform[cage.rig[i].chain][cage.rig[i].level] * cage.rest[i];
  return out;
}

// What a humanoid of a given subdivision level reuses across poses: the stencils and the
// triangles. The quad diagonals are chosen once, on the zero pose (the shorter one), so that
// every pose has the same connectivity.
struct SubdivisionPlan {
  std::vector<Stencil> stencils;
  Faces faces;
};

Eigen::Matrix<double, Eigen::Dynamic, 3> subdivided(const SubdivisionPlan& plan,
                                                    Eigen::Matrix<double, Eigen::Dynamic, 3> positions) {
  for (const Stencil& s : plan.stencils) positions = s * positions;
  return positions;
}

std::unique_ptr<const SubdivisionPlan> build_plan(const Cage& cage, int levels) {
  auto plan = std::make_unique<SubdivisionPlan>();
  std::vector<std::array<int, 4>> quads = cage.quads;
  int nv = static_cast<int>(cage.rest.size());
  for (int l = 0; l < levels; ++l) {
    CatmullClarkStep step = catmull_clark_step(nv, quads);
    nv = static_cast<int>(step.stencil.rows());
    quads = std::move(step.quads);
    plan->stencils.push_back(std::move(step.stencil));
  }
  const auto zero = subdivided(*plan, posed_cage(cage, HumanoidPose{}));
  plan->faces.resize(static_cast<Eigen::Index>(2 * quads.size()), 3);
  Eigen::Index row = 0;
  for (const auto& q : quads) {
    const double d02 = (zero.row(q[0]) - zero.row(q[2])).squaredNorm();
    const double d13 = (zero.row(q[1]) - zero.row(q[3])).squaredNorm();
    if (d02 <= d13) {
      plan->faces.row(row++) << q[0], q[1], q[2];
      plan->faces.row(row++) << q[0], q[2], q[3];
    } else {
      plan->faces.row(row++) << q[0], q[1], q[3];
      plan->faces.row(row++) << q[1], q[2], q[3];
    }
  }
  return plan;
}

constexpr int kMaxHumanoidSubdivisions = 5;

const SubdivisionPlan& subdivision_plan(int levels) {
  static std::mutex mutex;
  static std::map<int, std::unique_ptr<const SubdivisionPlan>> plans;
  std::lock_guard<std::mutex> lock(mutex);
  auto& plan = plans[levels];
  if (!plan) plan = build_plan(humanoid_cage(), levels);
  return *plan;  // map nodes are stable and plans immutable once built
}

}  // namespace

Mesh icosphere(int subdivisions, double radius) {
  if (subdivisions < 0 || subdivisions > 9)
    throw invalid_argument("icosphere: subdivisions must be in [0, 9], got " + std::to_string(subdivisions));
  if (!(radius > 0) || !std::isfinite(radius))
    throw invalid_argument("icosphere: radius must be positive and finite, got " + std::to_string(radius));
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> points = {
      {-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
      {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : points) p.normalize();
  std::vector<std::array<int, 3>> tris = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < subdivisions; ++level) {
    std::unordered_map<std::int64_t, int> midpoint;
    midpoint.reserve(3 * tris.size());
    auto mid = [&](int a, int b) {
      auto [it, inserted] = midpoint.try_emplace(edge_key(a, b), static_cast<int>(points.size()));
      if (inserted) points.push_back((points[a] + points[b]).normalized());
      return it->second;
    };
    std::vector<std::array<int, 3>> finer;
    finer.reserve(4 * tris.size());
    for (const auto& f : tris) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      finer.push_back({f[0], ab, ca});
      finer.push_back({f[1], bc, ab});
      finer.push_back({f[2], ca, bc});
      finer.push_back({ab, bc, ca});
    }
    tris = std::move(finer);
  }
  for (auto& p : points) p *= radius;
  return to_mesh(points, tris);
}

Mesh torus(int major_segments, int minor_segments, double major_radius, double minor_radius) {
  if (major_segments < 3 || minor_segments < 3)
    throw invalid_argument("torus: need at least 3 segments each way, got " + std::to_string(major_segments) +
                           " × " + std::to_string(minor_segments));
  if (!(minor_radius > 0) || !(major_radius > minor_radius) || !std::isfinite(major_radius))
    throw invalid_argument("torus: radii must satisfy major > minor > 0, got " + std::to_string(major_radius) +
                           " and " + std::to_string(minor_radius));
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<std::size_t>(major_segments) * minor_segments);
  for (int i = 0; i < major_segments; ++i) {
    const double u = 2 * kPi * i / major_segments;
    for (int j = 0; j < minor_segments; ++j) {
      const double v = 2 * kPi * j / minor_segments;
      const double ring = major_radius + minor_radius * std::cos(v);
      points.emplace_back(ring * std::cos(u), ring * std::sin(u), minor_radius * std::sin(v));
    }
  }
  // ∂p/∂u × ∂p/∂v points outward, so (i, j) → (i+1, j) → (i+1, j+1) is counter-clockwise outside.
  auto id = [&](int i, int j) { return (i % major_segments) * minor_segments + (j % minor_segments); };
  std::vector<std::array<int, 3>> tris;
  tris.reserve(2 * points.size());
  for (int i = 0; i < major_segments; ++i)
    for (int j = 0; j < minor_segments; ++j) {
      const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      tris.push_back({a, b, c});
      tris.push_back({a, c, d});
    }
  return to_mesh(points, tris);
}

Mesh plane_patch(int n, double size) {
  if (n < 1) throw invalid_argument("plane_patch: n must be at least 1, got " + std::to_string(n));
  if (!(size > 0) || !std::isfinite(size))
    throw invalid_argument("plane_patch: size must be positive and finite, got " + std::to_string(size));
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<std::size_t>(n + 1) * (n + 1));
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) points.emplace_back(size * i / n, size * j / n, 0.0);
  std::vector<std::array<int, 3>> tris;
  tris.reserve(2 * static_cast<std::size_t>(n) * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
      tris.push_back({a, b, c});
      tris.push_back({a, c, d});
    }
  return to_mesh(points, tris);
}

const char* landmark_name(Landmark landmark) {
  switch (landmark) {
    case Landmark::kHeadTop: return "head_top";
    case Landmark::kLeftHand: return "left_hand";
    case Landmark::kRightHand: return "right_hand";
    case Landmark::kLeftFoot: return "left_foot";
    case Landmark::kRightFoot: return "right_foot";
  }
  return "unknown";
}

Humanoid humanoid(const HumanoidOptions& options) {
  if (options.subdivisions < 1 || options.subdivisions > kMaxHumanoidSubdivisions)
    throw invalid_argument("humanoid: subdivisions must be in [1, " + std::to_string(kMaxHumanoidSubdivisions) +
                           "], got " + std::to_string(options.subdivisions));
  const HumanoidPose& p = options.pose;
  for (double angle : {p.left_shoulder, p.right_shoulder, p.left_elbow, p.right_elbow, p.left_hip,
                       p.right_hip, p.left_knee, p.right_knee, p.neck, p.left_arm_swing, p.right_arm_swing,
                       p.left_leg_cross, p.right_leg_cross})
    if (!std::isfinite(angle)) throw invalid_argument("humanoid: pose angles must be finite");
  if (!(options.left_arm_scale >= 0.5 && options.left_arm_scale <= 2))
    throw invalid_argument("humanoid: left_arm_scale must be in [0.5, 2]");
  const Cage scaled = scaled_left_arm(options.left_arm_scale);
  const SubdivisionPlan& plan = subdivision_plan(options.subdivisions);
  Humanoid out;
  out.mesh.vertices = subdivided(plan, posed_cage(scaled, p));
  out.mesh.faces = plan.faces;
  // The face point of cage quad f is born at level 1 with id V0 + f and keeps it.
  const int cage_vertices = static_cast<int>(scaled.rest.size());
  for (int l = 0; l < kNumLandmarks; ++l) out.landmarks[l] = cage_vertices + scaled.tip_faces[l];
  out.thumb_tip = cage_vertices + scaled.thumb_face;
  return out;
}

Humanoid mirrored(const Humanoid& humanoid) {
  Humanoid out;
  out.mesh = mirrored(humanoid.mesh);
  out.landmarks = humanoid.landmarks;
  std::swap(out.landmarks[static_cast<int>(Landmark::kLeftHand)], out.landmarks[static_cast<int>(Landmark::kRightHand)]);
  std::swap(out.landmarks[static_cast<int>(Landmark::kLeftFoot)], out.landmarks[static_cast<int>(Landmark::kRightFoot)]);
  out.thumb_tip = humanoid.thumb_tip;
  return out;
}

HumanoidPose named_pose(const std::string& name) {
  constexpr double kDegree = 3.14159265358979323846 / 180;
  HumanoidPose p;
  if (name == "sitting") {
    p.left_hip = p.right_hip = 85 * kDegree;
    p.left_knee = p.right_knee = 90 * kDegree;
    p.left_shoulder = p.right_shoulder = -30 * kDegree;
    p.left_elbow = p.right_elbow = 70 * kDegree;
  } else if (name == "crouching") {
    p.left_hip = p.right_hip = 70 * kDegree;
    p.left_knee = p.right_knee = 120 * kDegree;
    p.left_arm_swing = p.right_arm_swing = 60 * kDegree;
    p.left_elbow = p.right_elbow = 20 * kDegree;
  } else if (name == "crossed") {
    p.left_leg_cross = p.right_leg_cross = 18 * kDegree;
    p.left_arm_swing = p.right_arm_swing = 80 * kDegree;
    p.left_elbow = p.right_elbow = 100 * kDegree;
  } else {
    throw invalid_argument("humanoid pose '" + name + "' is not sitting, crouching or crossed");
  }
  return p;
}

CutHumanoid cut_landmarks(const Humanoid& humanoid, const std::vector<Landmark>& cut, double radius) {
  if (!(std::isfinite(radius) && radius > 0))
    throw invalid_argument("cut_landmarks: radius must be positive and finite, got " + std::to_string(radius));
  const Mesh& mesh = humanoid.mesh;
  const int n = mesh.num_vertices();
  std::vector<std::vector<std::pair<int, double>>> edges(n);
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      const double length = (mesh.vertices.row(a) - mesh.vertices.row(b)).norm();
      edges[a].emplace_back(b, length);
      edges[b].emplace_back(a, length);
    }
  // Dijkstra from every cut landmark at once, no farther than the radius.
  std::vector<double> distance(n, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (Landmark l : cut) {
    const int i = static_cast<int>(l);
    if (i < 0 || i >= kNumLandmarks) throw invalid_argument("cut_landmarks: landmark " + std::to_string(i) + " out of range");
    distance[humanoid.landmarks[i]] = 0;
    queue.emplace(0.0, humanoid.landmarks[i]);
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > distance[v]) continue;
    for (const auto& [w, length] : edges[v])
      if (d + length < distance[w] && d + length <= radius) distance[w] = d + length, queue.emplace(d + length, w);
  }
  std::vector<int> new_id(n, -1);
  std::vector<std::array<int, 3>> faces;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    bool removed = false;
    for (int k = 0; k < 3; ++k) removed |= distance[mesh.faces(f, k)] <= radius;
    if (!removed) faces.push_back({mesh.faces(f, 0), mesh.faces(f, 1), mesh.faces(f, 2)});
  }
  CutHumanoid out;
  std::vector<char> used(n, 0);
  for (const auto& face : faces)
    for (int v : face) used[v] = 1;
  for (int v = 0; v < n; ++v)
    if (used[v]) new_id[v] = static_cast<int>(out.kept_vertex.size()), out.kept_vertex.push_back(v);
  out.mesh.vertices.resize(static_cast<Eigen::Index>(out.kept_vertex.size()), 3);
  for (size_t i = 0; i < out.kept_vertex.size(); ++i)
    out.mesh.vertices.row(static_cast<Eigen::Index>(i)) = mesh.vertices.row(out.kept_vertex[i]);
  out.mesh.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k) out.mesh.faces(static_cast<Eigen::Index>(f), k) = new_id[faces[f][k]];
  return out;
}

}  // namespace srd
