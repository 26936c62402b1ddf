#include "core/srd.hpp"

#include <algorithm>
#include <numbers>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/gradient.hpp"
#include "core/harmonic.hpp"
#include "core/laplacian.hpp"
#include "core/shapes.hpp"
#include "tests/test_meshes.hpp"

namespace srd {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(Gradient, ExactForALinearFunctionOnAPlanarPatch) {
  Mesh patch = plane_patch(12, 2.0);
  // Irregular triangles: move interior vertices within the plane.
  for (int v = 0; v < patch.num_vertices(); ++v) {
    const double x = patch.vertices(v, 0), y = patch.vertices(v, 1);
    if (x > 0 && x < 2 && y > 0 && y < 2) {
      patch.vertices(v, 0) += 0.03 * std::sin(7.0 * v);
      patch.vertices(v, 1) += 0.03 * std::cos(5.0 * v);
    }
  }
  const Eigen::VectorXd f =
      (2.0 * patch.vertices.col(0) - 3.0 * patch.vertices.col(1)).array() + 5.0;
  const FaceVectors g = face_gradients(patch, f);
  for (int i = 0; i < g.rows(); ++i) {
    EXPECT_NEAR(g(i, 0), 2.0, 1e-12);
    EXPECT_NEAR(g(i, 1), -3.0, 1e-12);
    EXPECT_NEAR(g(i, 2), 0.0, 1e-12);
  }
}

TEST(SignedAngle, HandBuiltConfigurations) {
  const Eigen::Vector3d x(1, 0, 0), y(0, 1, 0), n(0, 0, 1);
  EXPECT_NEAR(signed_angle(x, y, n), kPi / 2, 1e-15);
  EXPECT_NEAR(signed_angle(y, x, n), -kPi / 2, 1e-15);
  EXPECT_NEAR(signed_angle(x, y, -n), -kPi / 2, 1e-15);  // the normal carries the orientation
  EXPECT_NEAR(signed_angle(x, Eigen::Vector3d(1, 1, 0), n), kPi / 4, 1e-15);
  EXPECT_NEAR(signed_angle(x, Eigen::Vector3d(-1, -1e-9, 0), n), -kPi + 1e-9, 1e-12);
  EXPECT_NEAR(std::abs(signed_angle(x, -x, n)), kPi, 1e-15);
  EXPECT_EQ(signed_angle(x, 3.0 * x, n), 0.0);
  // Lengths do not matter, and a component along n does not either.
  EXPECT_NEAR(signed_angle(5.0 * x, Eigen::Vector3d(0, 0.2, 0.7), n), kPi / 2, 1e-15);
  // The paper's eq. 2-3 (D · acos(dot)) on unit vectors gives the same.
  const Eigen::Vector3d a = Eigen::Vector3d(0.3, -0.8, 0).normalized(), b = Eigen::Vector3d(-0.5, -0.1, 0).normalized();
  const double paper = (a.cross(b).dot(n) > 0 ? 1 : -1) * std::acos(a.dot(b));
  EXPECT_NEAR(signed_angle(a, b, n), paper, 1e-12);
}

TEST(SignedAngle, BinsFollowTheDesignRule) {
  EXPECT_EQ(angle_bin(-kPi, 6), 0);
  EXPECT_EQ(angle_bin(kPi, 6), 5);
  EXPECT_EQ(angle_bin(0.0, 6), 3);
  EXPECT_EQ(angle_bin(-1e-12, 6), 2);
  EXPECT_EQ(angle_bin(kPi / 3 + 1e-12, 6), 4);
  // Mirror rule: bin(−θ) = k − 1 − bin(θ) away from edges.
  for (double t = -3.1; t < 3.1; t += 0.0137) EXPECT_EQ(angle_bin(-t, 8), 7 - angle_bin(t, 8));
}

// Soft bins: weights at the bin centres bracketing θ, circular across ±π, so π − ε and −π + ε
// land alike (hard bins: opposite corners); a θ at a centre fills one bin.
TEST(SignedAngle, SoftBinsAreBilinearAndCircular) {
  const int k = 6;
  const double w = 2 * kPi / k;
  auto soft = [&](double t1, double t2) {
    Eigen::MatrixXd h = Eigen::MatrixXd::Zero(k, k);
    add_to_histogram(h, t1, t2, 1.0, true);
    return h;
  };
  Eigen::MatrixXd just_below = soft(kPi - 1e-9, 0.3), just_above = soft(-kPi + 1e-9, 0.3);
  EXPECT_LT((just_below - just_above).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_NEAR(just_below.row(0).sum(), 0.5, 1e-8);  // half to bin 0, half to bin 5
  EXPECT_NEAR(just_below.row(5).sum(), 0.5, 1e-8);
  EXPECT_NEAR(just_below.sum(), 1.0, 1e-15);
  Eigen::MatrixXd hard_below = Eigen::MatrixXd::Zero(k, k), hard_above = hard_below;
  add_to_histogram(hard_below, kPi - 1e-9, 0.3, 1.0, false);
  add_to_histogram(hard_above, -kPi + 1e-9, 0.3, 1.0, false);
  EXPECT_EQ(hard_below(5, 3), 1.0);
  EXPECT_EQ(hard_above(0, 3), 1.0);
  const Eigen::MatrixXd centre = soft(-kPi + 2.5 * w, -kPi + 0.5 * w);  // centres of bins 2 and 0
  EXPECT_NEAR(centre(2, 0), 1.0, 1e-12);
  const Eigen::MatrixXd quarter = soft(-kPi + 2.75 * w, -kPi + 0.5 * w);
  EXPECT_NEAR(quarter(2, 0), 0.75, 1e-12);
  EXPECT_NEAR(quarter(3, 0), 0.25, 1e-12);
  // Mirror rule: (−θ1, −θ2) lands at the reflected bins H[k−1−i][k−1−j].
  for (double t = -3.1; t < 3.1; t += 0.0731) {
    const Eigen::MatrixXd a = soft(t, 0.7 * t + 0.2), b = soft(-t, -(0.7 * t + 0.2));
    EXPECT_LT((mirrored_descriptor(a) - b).cwiseAbs().maxCoeff(), 1e-12) << t;
  }
}

TEST(SrdDistance, MetricsOnHandMadeHistograms) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2, 2), b = Eigen::MatrixXd::Zero(2, 2);
  a << 0.5, 0.5, 0, 0;
  b << 0.5, 0, 0.5, 0;
  EXPECT_DOUBLE_EQ(descriptor_distance(a, b, SrdMetric::kL1), 1.0);
  EXPECT_DOUBLE_EQ(descriptor_distance(a, b, SrdMetric::kL2), std::sqrt(0.5));
  EXPECT_DOUBLE_EQ(descriptor_distance(a, b, SrdMetric::kChiSquared), 0.5);  // ½(0.25/0.5·2)
  EXPECT_EQ(descriptor_distance(a, a, SrdMetric::kChiSquared), 0.0);
  EXPECT_EQ(parse_srd_metric("chi2"), SrdMetric::kChiSquared);
  EXPECT_THROW(parse_srd_metric("l3"), Error);
  Eigen::MatrixXd m(2, 2);
  m << 1, 2, 3, 4;
  Eigen::MatrixXd expected(2, 2);
  expected << 4, 3, 2, 1;
  EXPECT_EQ(mirrored_descriptor(m), expected);
}

// The humanoid's five tips and the paper's tuple order [rf, lh, lf, rh].
struct Tips {
  int head, lh, rh, lf, rf;
  explicit Tips(const Humanoid& h)
      : head(h.landmark(Landmark::kHeadTop)), lh(h.landmark(Landmark::kLeftHand)),
        rh(h.landmark(Landmark::kRightHand)), lf(h.landmark(Landmark::kLeftFoot)),
        rf(h.landmark(Landmark::kRightFoot)) {}
  std::array<int, 4> paper() const { return {rf, lh, lf, rh}; }
  std::array<int, 4> swapped() const { return {lf, rh, rf, lh}; }  // left ↔ right
};

class SrdOnHumanoid : public ::testing::Test {
 protected:
  static Humanoid posed(const HumanoidPose& pose) {
    return testing::normalised(humanoid(HumanoidOptions{3, pose}));
  }
  static HumanoidPose bent() {
    HumanoidPose p;
    p.left_shoulder = 0.6, p.right_shoulder = -0.4, p.left_elbow = 0.8, p.right_elbow = 0.5;
    p.left_hip = 0.5, p.right_hip = -0.3, p.left_knee = 0.7, p.right_knee = 0.2, p.neck = 0.2;
    return p;
  }
};

TEST_F(SrdOnHumanoid, SumsToOne) {
  const Humanoid h = posed({});
  const Descriptor d = tuple_descriptor(h.mesh, Tips(h).paper());
  EXPECT_NEAR(d.histogram.sum(), 1.0, 1e-12);
  EXPECT_EQ(d.histogram.rows(), 6);
  EXPECT_GE(d.histogram.minCoeff(), 0.0);
  // Left out: the far parts of limbs that carry no source of a pair, where that pair's gradient
  // has decayed below 1e-3 of its median (measured 40-45% of the humanoid's faces; 33% on
  // SHREC'07 model 8). The torso and the limb roots, where all four gradients live, stay.
  EXPECT_GT(d.faces_left_out, h.mesh.num_faces() / 5);
  EXPECT_LT(d.faces_left_out, h.mesh.num_faces() * 6 / 10);
}

TEST_F(SrdOnHumanoid, MirroredMeshGivesTheReflectedHistogram) {
  const Humanoid h = posed(bent());
  const Mesh mirror = mirrored(h.mesh);  // same vertex ids, labels kept on their vertices
  for (const SrdOptions options : {SrdOptions{6}, SrdOptions{8}, SrdOptions{.bins = 6, .soft_bins = true},
                                    SrdOptions{.bins = 6, .gradient_weight = 0}}) {
    const Descriptor d = tuple_descriptor(h.mesh, Tips(h).paper(), options);
    const Descriptor m = tuple_descriptor(mirror, Tips(h).paper(), options);
    EXPECT_LT((m.histogram - mirrored_descriptor(d.histogram)).cwiseAbs().maxCoeff(), 1e-9);
    // ... and the humanoid's tuple is chiral: its SRD is far from its own reflection.
    EXPECT_GT(descriptor_distance(d.histogram, m.histogram, SrdMetric::kL1), 0.5);
  }
}

TEST_F(SrdOnHumanoid, UnchangedByRigidMotionAndScale) {
  const Humanoid h = posed(bent());
  const Descriptor d = tuple_descriptor(h.mesh, Tips(h).paper());
  Mesh moved = h.mesh;
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  moved.vertices = ((moved.vertices * R.transpose()) * 37.5).rowwise() + Eigen::RowVector3d(4, -2, 9);
  const Descriptor e = tuple_descriptor(moved, Tips(h).paper());
  // Only rounding differs; no face sits within rounding of a bin edge here (measured 1e-15).
  EXPECT_LT((d.histogram - e.histogram).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(d.faces_left_out, e.faces_left_out);
}

TEST_F(SrdOnHumanoid, CloseUnderReposingAndFarForTheSwappedTuple) {
  const Humanoid rest = posed({}), pose = posed(bent());
  const Tips t(rest);  // the same ids in every pose
  const SrdOptions options;
  const Eigen::MatrixXd a = tuple_descriptor(rest.mesh, t.paper(), options).histogram;
  const Eigen::MatrixXd same = tuple_descriptor(pose.mesh, t.paper(), options).histogram;
  const Eigen::MatrixXd swapped = tuple_descriptor(pose.mesh, t.swapped(), options).histogram;
  const double d_same = descriptor_distance(a, same, SrdMetric::kL1);
  const double d_swapped = descriptor_distance(a, swapped, SrdMetric::kL1);
  RecordProperty("l1_reposed", std::to_string(d_same));
  RecordProperty("l1_swapped", std::to_string(d_swapped));
  std::printf("L1 re-posed %.4f, left/right swapped %.4f\n", d_same, d_swapped);
  EXPECT_LT(d_same, 0.25);
  EXPECT_GT(d_swapped, 3.0 * d_same);
  EXPECT_GT(d_swapped, 0.6);
}

// SrdOptions::gradient_threshold: a face is left out when one of the four gradients its angles
// use, |∇f_ab|, |∇f_cd|, |∇f_ac|, |∇f_bd|, is at most threshold × that field's median over the
// faces. The expected count is computed here from each pair's own Dirichlet solution
// (harmonic_field_dirichlet, not the shared Green's functions the descriptor uses) and its face
// gradients, so a descriptor that ignored or misapplied the threshold would miss it.
TEST_F(SrdOnHumanoid, ThresholdLeavesOutTheFacesBelowItsFractionOfTheMedian) {
  const Humanoid h = posed({});
  const std::array<int, 4> t = Tips(h).paper();
  const SparseMatrix L = cotangent_laplacian(h.mesh);
  std::vector<std::vector<double>> norms;  // pairs ab, cd, ac, bd
  std::vector<double> medians;
  for (const auto& [p, q] : {std::pair{t[0], t[1]}, {t[2], t[3]}, {t[0], t[2]}, {t[1], t[3]}}) {
    const FaceVectors g = face_gradients(h.mesh, harmonic_field_dirichlet(L, p, q));
    std::vector<double> n(g.rows());
    for (Eigen::Index f = 0; f < g.rows(); ++f) n[f] = g.row(f).norm();
    std::vector<double> sorted = n;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    medians.push_back(sorted[sorted.size() / 2]);
    norms.push_back(std::move(n));
  }
  auto expected_left_out = [&](double threshold) {
    int count = 0;
    for (int f = 0; f < h.mesh.num_faces(); ++f) {
      bool out = false;
      for (int pair = 0; pair < 4; ++pair) out = out || !(norms[pair][f] > threshold * medians[pair]);
      count += out;
    }
    return count;
  };
  int previous = -1;
  for (const double threshold : {1e-3, 1e-1}) {
    const Descriptor d = tuple_descriptor(h.mesh, t, {6, threshold});
    const int expected = expected_left_out(threshold);
    std::printf("threshold %g: %d of %d faces left out (expected %d)\n", threshold, d.faces_left_out,
                h.mesh.num_faces(), expected);
    // The two solutions agree to 1e-8 (harmonic_test), so a face within rounding of the cut may
    // fall either way; measured: none does.
    EXPECT_NEAR(d.faces_left_out, expected, 2) << threshold;
    EXPECT_GT(d.faces_left_out, previous);
    previous = d.faces_left_out;
  }
  // Without the threshold only faces with a vanishing gradient would go: far fewer.
  EXPECT_LT(tuple_descriptor(h.mesh, t, {6, 0.0}).faces_left_out, expected_left_out(1e-3) / 10);
}

TEST_F(SrdOnHumanoid, GradientWeightTrustsOnlyStrongGradientsAndIgnoresOrder) {
  const Humanoid h = posed(bent());
  const std::array<int, 4> tips = Tips(h).paper();
  const GroundedLaplacian poisson(cotangent_laplacian(h.mesh), tips[0]);
  const HarmonicFields fields(poisson, {tips.begin(), tips.end()});
  const PairGradients area_only(h.mesh, fields, {.bins = 6, .gradient_weight = 0});
  const PairGradients weighted(h.mesh, fields, {.bins = 6, .gradient_weight = 0.25});
  const PairGradients heavy(h.mesh, fields, {.bins = 6, .gradient_weight = 1});
  EXPECT_EQ(area_only.face_weights(0, 1, 2, 3), area_only.areas());  // weight 0: the area exactly
  const Eigen::VectorXd w = weighted.face_weights(0, 1, 2, 3), w1 = heavy.face_weights(0, 1, 2, 3);
  const Eigen::VectorXd& area = weighted.areas();
  int full = 0;
  for (Eigen::Index f = 0; f < w.size(); ++f) {
    ASSERT_GE(w[f], 0.0);
    ASSERT_LE(w[f], area[f] * (1 + 1e-6));
    ASSERT_LE(w1[f], w[f] * (1 + 1e-6));  // confidences ≤ 1: a larger exponent only lowers them
    full += w[f] >= area[f] * (1 - 1e-6);
  }
  // The four pairs, not their order, decide: the pair swap and both reversals give the same weights.
  EXPECT_TRUE(weighted.face_weights(2, 3, 0, 1).isApprox(w, 1e-12));
  EXPECT_TRUE(weighted.face_weights(1, 0, 3, 2).isApprox(w, 1e-12));
  // Faces where all four gradients reach their medians keep their whole area; measured on the
  // bent humanoid: 0.425 of the area kept at 0.25, 0.287 at 1, 6.9% of the faces at full weight.
  const double kept = w.sum() / area.sum(), kept1 = w1.sum() / area.sum();
  std::printf("weight kept: %.3f at 0.25, %.3f at 1; faces at full weight %.3f\n", kept, kept1,
              static_cast<double>(full) / w.size());
  EXPECT_GT(full, 0);
  EXPECT_GT(kept, kept1);
  EXPECT_LT(kept, 0.95);
  EXPECT_THROW(validate(SrdOptions{.bins = 6, .gradient_weight = -1}), Error);
}

// point_gradients: per vertex a unit normal and, per pair, a tangent vector of length ≤ 1 (a mean
// of unit gradients times confidences ≤ 1) pointing along the field; a reversed pair negates it,
// and the signed angle between two of them is the faces' angle near the vertex.
TEST_F(SrdOnHumanoid, PointGradientsAreTangentTrustedMeansOfTheFacesGradients) {
  const Humanoid h = posed(bent());
  const std::array<int, 4> tips = Tips(h).paper();
  const GroundedLaplacian poisson(cotangent_laplacian(h.mesh), tips[0]);
  const HarmonicFields fields(poisson, {tips.begin(), tips.end()});
  const PairGradients gradients(h.mesh, fields, {.bins = 6});
  std::vector<int> vertices;
  for (int v = 0; v < h.mesh.num_vertices(); v += 7) vertices.push_back(v);
  const PointGradients g = point_gradients(h.mesh, gradients, vertices);
  ASSERT_EQ(g.gradients.rows(), static_cast<Eigen::Index>(vertices.size()));
  ASSERT_EQ(g.gradients.cols(), 3 * 6);
  // The face angle nearest each vertex, against the vertex's angle: first face holding it.
  std::vector<int> face_of(h.mesh.num_vertices(), -1);
  for (int f = 0; f < h.mesh.num_faces(); ++f)
    for (int c = 0; c < 3; ++c)
      if (face_of[h.mesh.faces(f, c)] < 0) face_of[h.mesh.faces(f, c)] = f;
  const Eigen::VectorXd theta = gradients.angle_field(0, 1, 2, 3);
  int close = 0, compared = 0;
  for (size_t i = 0; i < vertices.size(); ++i) {
    EXPECT_NEAR(g.normals.row(i).norm(), 1.0, 1e-5);
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) {
        const Eigen::Vector3f u = g.gradient(static_cast<int>(i), a, b);
        ASSERT_LE(u.norm(), 1 + 1e-5);
        ASSERT_NEAR(u.dot(g.normals.row(i)), 0.0, 1e-5);
        ASSERT_EQ(g.gradient(static_cast<int>(i), b, a), -u);
      }
    const Eigen::Vector3f u = g.gradient(static_cast<int>(i), 0, 1), v = g.gradient(static_cast<int>(i), 2, 3);
    const double face_theta = theta[face_of[vertices[i]]];
    if (u.norm() < 0.5 || v.norm() < 0.5 || std::isnan(face_theta)) continue;
    const double vertex_theta = signed_angle(u.cast<double>(), v.cast<double>(), g.normals.row(i).cast<double>().transpose());
    ++compared;
    close += std::abs(std::remainder(vertex_theta - face_theta, 2 * M_PI)) < 0.2;
  }
  // Measured on the bent humanoid: 630 of 643 trusted vertices (every 7th) within 0.2 rad.
  std::printf("vertex angle within 0.2 rad of a face's at %d of %d trusted vertices\n", close, compared);
  EXPECT_GT(compared, static_cast<int>(vertices.size()) / 4);
  EXPECT_GT(close, 0.9 * compared);
}

TEST_F(SrdOnHumanoid, TupleTableEqualsDirectComputationForEveryOrdering) {
  const Humanoid h = posed(bent());
  std::vector<int> points(h.landmarks.begin(), h.landmarks.end());
  points.push_back(h.thumb_tip);  // six points: 15 subsets, 360 ordered tuples
  const GroundedLaplacian poisson(cotangent_laplacian(h.mesh), points[0]);
  const HarmonicFields fields(poisson, points);
  for (const SrdOptions options : {SrdOptions{6}, SrdOptions{8}, SrdOptions{.bins = 6, .soft_bins = true},
                                    SrdOptions{.bins = 6, .gradient_weight = 0}}) {
    const int bins = options.bins;
    const PairGradients gradients(h.mesh, fields, options);
    const TupleDescriptors table(gradients);
    ASSERT_EQ(table.histograms().size(), 15u * 3 * bins * bins);
    double worst = 0;
    int tuples = 0;
    for (int a = 0; a < 6; ++a)
      for (int b = 0; b < 6; ++b)
        for (int c = 0; c < 6; ++c)
          for (int d = 0; d < 6; ++d) {
            if (a == b || a == c || a == d || b == c || b == d || c == d) continue;
            const Eigen::MatrixXd direct = gradients.descriptor(a, b, c, d).histogram;
            worst = std::max(worst, (table.descriptor(a, b, c, d) - direct).cwiseAbs().sum());
            ++tuples;
          }
    EXPECT_EQ(tuples, 360);
    // Stored as float (1e-7 relative); faces within rounding of a bin edge would add more.
    EXPECT_LT(worst, 1e-5) << bins << " bins";
  }
}

TEST(SrdOptions, RejectOddOrTinyBinCounts) {
  EXPECT_THROW(validate(SrdOptions{5}), Error);
  EXPECT_THROW(validate(SrdOptions{0}), Error);
  EXPECT_NO_THROW(validate(SrdOptions{8}));
}

}  // namespace
}  // namespace srd
