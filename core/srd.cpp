#include "core/srd.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include <Eigen/Geometry>
#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd {

SrdMetric parse_srd_metric(std::string_view name) {
  if (name == "l1") return SrdMetric::kL1;
  if (name == "l2") return SrdMetric::kL2;
  if (name == "chi2") return SrdMetric::kChiSquared;
  throw invalid_argument("unknown SRD metric '" + std::string(name) + "' (use l1, l2 or chi2)");
}

const char* srd_metric_name(SrdMetric metric) {
  switch (metric) {
    case SrdMetric::kL1: return "l1";
    case SrdMetric::kL2: return "l2";
    case SrdMetric::kChiSquared: return "chi2";
  }
  return "?";
}

void validate(const SrdOptions& options) {
  if (options.bins < 2 || options.bins % 2 != 0 || options.bins > 64)
    throw invalid_argument("SRD bins must be even and in [2, 64], got " + std::to_string(options.bins));
  if (!(options.gradient_threshold >= 0 && options.gradient_threshold < 1))
    throw invalid_argument("gradient threshold must be in [0, 1), got " +
                           std::to_string(options.gradient_threshold));
}

SparseMatrix gradient_operator(const Mesh& mesh) {
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(mesh.num_faces()) * 9);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d x[3] = {mesh.vertices.row(mesh.faces(f, 0)),
                                  mesh.vertices.row(mesh.faces(f, 1)),
                                  mesh.vertices.row(mesh.faces(f, 2))};
    const Eigen::Vector3d cross = (x[1] - x[0]).cross(x[2] - x[0]);  // = 2A n
    const double twice_area_sq = cross.squaredNorm();
    if (twice_area_sq == 0) continue;  // degenerate faces are removed by prepare_mesh
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d e = x[(i + 2) % 3] - x[(i + 1) % 3];  // opposite edge, CCW
      // (n × e) / 2A = (cross × e) / |cross|², with cross = 2A n.
      const Eigen::Vector3d w = cross.cross(e) / twice_area_sq;
      for (int c = 0; c < 3; ++c) triplets.emplace_back(3 * f + c, mesh.faces(f, i), w[c]);
    }
  }
  SparseMatrix G(3 * mesh.num_faces(), mesh.num_vertices());
  G.setFromTriplets(triplets.begin(), triplets.end());
  return G;
}

FaceVectors face_gradients(const Mesh& mesh, const Eigen::VectorXd& f) {
  const Eigen::VectorXd g = gradient_operator(mesh) * f;
  FaceVectors out(mesh.num_faces(), 3);
  for (int i = 0; i < mesh.num_faces(); ++i) out.row(i) = g.segment<3>(3 * i);
  return out;
}

double signed_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& n) {
  return std::atan2(a.cross(b).dot(n), a.dot(b));
}

Eigen::VectorXd signed_angle_field(const FaceVectors& a, const FaceVectors& b,
                                   const FaceVectors& normals) {
  Eigen::VectorXd theta(a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    theta[i] = signed_angle(a.row(i), b.row(i), normals.row(i));
  return theta;
}

int angle_bin(double theta, int bins) {
  const double width = 2.0 * std::numbers::pi / bins;
  const int bin = static_cast<int>(std::floor((theta + std::numbers::pi) / width));
  return std::clamp(bin, 0, bins - 1);
}

Eigen::MatrixXd mirrored_descriptor(const Eigen::MatrixXd& histogram) {
  return histogram.reverse();  // H[k−1−i][k−1−j]
}

double descriptor_distance(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, SrdMetric metric) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    throw invalid_argument("descriptors of different sizes: " + std::to_string(a.rows()) + " and " +
                           std::to_string(b.rows()) + " bins");
  switch (metric) {
    case SrdMetric::kL1: return (a - b).cwiseAbs().sum();
    case SrdMetric::kL2: return (a - b).norm();
    case SrdMetric::kChiSquared: {
      double sum = 0;
      for (Eigen::Index i = 0; i < a.size(); ++i) {
        const double s = a.data()[i] + b.data()[i];
        if (s > 0) sum += (a.data()[i] - b.data()[i]) * (a.data()[i] - b.data()[i]) / s;
      }
      return 0.5 * sum;
    }
  }
  return 0;
}

PairGradients::PairGradients(const Mesh& mesh, const HarmonicFields& fields,
                             const SrdOptions& options)
    : num_sources_(fields.num_sources()),
      options_(options),
      areas_(face_areas(mesh)),
      normals_(face_normals(mesh)) {
  validate(options_);
  const int F = mesh.num_faces(), n = num_sources_;
  const Eigen::MatrixXd source_gradients = gradient_operator(mesh) * fields.green();  // 3F × n
  const int pairs = n * (n - 1) / 2;
  unit_.resize(pairs);
  keep_.resize(pairs);
  tbb::parallel_for(0, pairs, [&](int index) {
    int a = 0, rest = index;
    while (rest >= n - 1 - a) rest -= n - 1 - a++;
    const int b = a + 1 + rest;
    FaceVectors& unit = unit_[index];
    unit.resize(F, 3);
    std::vector<double> norms(F);
    for (int f = 0; f < F; ++f) {
      const Eigen::Vector3d g =
          source_gradients.block<3, 1>(3 * f, b) - source_gradients.block<3, 1>(3 * f, a);
      norms[f] = g.norm();
      unit.row(f) = norms[f] > 0 ? Eigen::Vector3d(g / norms[f]) : Eigen::Vector3d::Zero();
    }
    std::vector<double> sorted = norms;
    std::nth_element(sorted.begin(), sorted.begin() + F / 2, sorted.end());
    const double cut = options_.gradient_threshold * sorted[F / 2];
    std::vector<char>& keep = keep_[index];
    keep.resize(F);
    for (int f = 0; f < F; ++f) keep[f] = norms[f] > cut;
  });
}

int PairGradients::pair_index(int a, int b) const {
  // Row-major index of (a, b), a < b, in the strict upper triangle of an n × n matrix.
  return a * (2 * num_sources_ - a - 1) / 2 + (b - a - 1);
}

FaceVectors PairGradients::unit_gradient(int a, int b) const {
  if (a == b || a < 0 || b < 0 || a >= num_sources_ || b >= num_sources_)
    throw invalid_argument("pair (" + std::to_string(a) + ", " + std::to_string(b) +
                           ") is not a pair of distinct sources");
  return a < b ? unit_[pair_index(a, b)] : FaceVectors(-unit_[pair_index(b, a)]);
}

bool PairGradients::kept(int a, int b, int face) const {
  return keep_[a < b ? pair_index(a, b) : pair_index(b, a)][face] != 0;
}

Eigen::VectorXd PairGradients::angle_field(int a, int b, int c, int d) const {
  const FaceVectors ab = unit_gradient(a, b), cd = unit_gradient(c, d);
  Eigen::VectorXd theta = signed_angle_field(ab, cd, normals_);
  for (Eigen::Index f = 0; f < theta.size(); ++f)
    if (!kept(a, b, f) || !kept(c, d, f)) theta[f] = std::numeric_limits<double>::quiet_NaN();
  return theta;
}

Descriptor PairGradients::descriptor(int a, int b, int c, int d) const {
  const Eigen::VectorXd theta1 = angle_field(a, b, c, d);
  const Eigen::VectorXd theta2 = angle_field(a, c, b, d);
  const int k = options_.bins;
  Descriptor out;
  out.histogram = Eigen::MatrixXd::Zero(k, k);
  for (Eigen::Index f = 0; f < theta1.size(); ++f) {
    if (std::isnan(theta1[f]) || std::isnan(theta2[f])) {
      ++out.faces_left_out;
      continue;
    }
    out.histogram(angle_bin(theta1[f], k), angle_bin(theta2[f], k)) += areas_[f];
  }
  const double total = out.histogram.sum();
  if (total > 0) out.histogram /= total;
  return out;
}

}  // namespace srd

namespace srd {

Descriptor tuple_descriptor(const Mesh& mesh, const std::array<int, 4>& tuple,
                            const SrdOptions& options) {
  const GroundedLaplacian poisson(cotangent_laplacian(mesh), tuple[0]);
  const HarmonicFields fields(poisson, {tuple.begin(), tuple.end()});
  return PairGradients(mesh, fields, options).descriptor(0, 1, 2, 3);
}

}  // namespace srd
