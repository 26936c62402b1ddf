#include "core/srd.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <utility>

#include <Eigen/Geometry>
#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd {

// parse_srd_metric, srd_metric_name: core/enum_names.cpp.

void validate(const SrdOptions& options) {
  if (options.bins < 2 || options.bins % 2 != 0 || options.bins > 64)
    throw invalid_argument("SRD bins must be even and in [2, 64], got " + std::to_string(options.bins));
  if (!(options.gradient_threshold >= 0 && options.gradient_threshold < 1))
    throw invalid_argument("gradient threshold must be in [0, 1), got " +
                           std::to_string(options.gradient_threshold));
  if (!(options.gradient_weight >= 0 && options.gradient_weight <= 4))
    throw invalid_argument("gradient weight must be in [0, 4], got " + std::to_string(options.gradient_weight));
}

double signed_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& n) {
  return std::atan2(a.cross(b).dot(n), a.dot(b));
}

int n_choose_4(int n) { return n < 4 ? 0 : n * (n - 1) * (n - 2) * (n - 3) / 24; }

void add_to_histogram(Eigen::MatrixXd& h, double theta1, double theta2, double weight, bool soft) {
  const int k = static_cast<int>(h.rows());
  if (!soft) {
    h(angle_bin(theta1, k), angle_bin(theta2, k)) += weight;
    return;
  }
  // Position in bin-centre units: centre i at u = i, so u = (θ + π)/w − ½; neighbours mod k.
  const double width = 2 * std::numbers::pi / k;
  auto split = [&](double theta, int& lo, int& hi, double& t) {
    const double u = (theta + std::numbers::pi) / width - 0.5;
    const double fl = std::floor(u);
    t = u - fl;
    lo = ((static_cast<int>(fl) % k) + k) % k;
    hi = (lo + 1) % k;
  };
  int i0, i1, j0, j1;
  double s, t;
  split(theta1, i0, i1, s);
  split(theta2, j0, j1, t);
  h(i0, j0) += weight * (1 - s) * (1 - t);
  h(i1, j0) += weight * s * (1 - t);
  h(i0, j1) += weight * (1 - s) * t;
  h(i1, j1) += weight * s * t;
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

namespace {

// Row-major index of the unordered pair {a, b}, a ≠ b, in the strict upper triangle of n × n.
int unordered_pair_index(int a, int b, int n) {
  if (a > b) std::swap(a, b);
  return a * (2 * n - a - 1) / 2 + (b - a - 1);
}

// The k × k joint histogram of (θ1, θ2) over the faces where both are defined (NaN: left out),
// each face with its weight, normalised to sum 1 (all zero when every face is left out); the
// faces left out are counted into `left_out` when given.
Eigen::MatrixXd joint_histogram(const Eigen::VectorXd& theta1, const Eigen::VectorXd& theta2,
                                const Eigen::VectorXd& weights, int k, bool soft, int* left_out = nullptr) {
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(k, k);
  int skipped = 0;
  for (Eigen::Index f = 0; f < weights.size(); ++f) {
    if (std::isnan(theta1[f]) || std::isnan(theta2[f])) {
      ++skipped;
      continue;
    }
    add_to_histogram(h, theta1[f], theta2[f], weights[f], soft);
  }
  const double total = h.sum();
  if (total > 0) h /= total;
  if (left_out) *left_out = skipped;
  return h;
}

}  // namespace

PairGradients::PairGradients(const Mesh& mesh, const HarmonicFields& fields,
                             const SrdOptions& options)
    : PairGradients(mesh, gradient_operator(mesh), fields, options) {}

PairGradients::PairGradients(const Mesh& mesh, const SparseMatrix& gradient,
                             const HarmonicFields& fields, const SrdOptions& options)
    : num_sources_(fields.num_sources()),
      options_(options),
      areas_(face_areas(mesh)),
      normals_(face_normals(mesh)) {
  validate(options_);
  const int F = mesh.num_faces(), n = num_sources_;
  if (gradient.rows() != 3 * mesh.num_faces() || gradient.cols() != mesh.num_vertices())
    throw invalid_argument("gradient operator is " + std::to_string(gradient.rows()) + " x " +
                           std::to_string(gradient.cols()) + ", the mesh needs 3F x V");
  const Eigen::MatrixXd source_gradients = gradient * fields.green();  // 3F × n
  const int pairs = n * (n - 1) / 2;
  unit_.resize(pairs);
  keep_.resize(pairs);
  if (options_.gradient_weight > 0) confidence_.resize(pairs);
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
    const double median = sorted[F / 2];
    const double cut = options_.gradient_threshold * median;
    std::vector<char>& keep = keep_[index];
    keep.resize(F);
    for (int f = 0; f < F; ++f) keep[f] = norms[f] > cut;
    if (confidence_.empty()) return;
    std::vector<float>& confidence = confidence_[index];
    confidence.assign(F, 1.0f);  // a zero median (half the faces without gradient): full weight
    if (!(median > 0)) return;
    const double power = options_.gradient_weight;
    const double scale = 1 / median;
    auto ratio = [&](int f) { return std::min(static_cast<float>(norms[f] * scale), 1.0f); };
    // Branch-free; the default 1/4 power as two square roots (measured 5% of the SRDs' time at 10
    // sources against std::pow).
    if (power == 0.25)
      for (int f = 0; f < F; ++f) confidence[f] = std::sqrt(std::sqrt(ratio(f)));
    else
      for (int f = 0; f < F; ++f) confidence[f] = static_cast<float>(std::pow(ratio(f), power));
  });
}

int PairGradients::pair_index(int a, int b) const { return unordered_pair_index(a, b, num_sources_); }

void PairGradients::check_pair(int a, int b) const {
  if (a == b || a < 0 || b < 0 || a >= num_sources_ || b >= num_sources_)
    throw invalid_argument("pair (" + std::to_string(a) + ", " + std::to_string(b) +
                           ") is not a pair of distinct sources of " + std::to_string(num_sources_));
}

FaceVectors PairGradients::unit_gradient(int a, int b) const {
  check_pair(a, b);
  const FaceVectors& unit = unit_[pair_index(a, b)];
  return a < b ? unit : FaceVectors(-unit);
}

Eigen::Vector3d PairGradients::unit_gradient(int a, int b, int face) const {
  const Eigen::Vector3d g = unit_[pair_index(a, b)].row(face).transpose();
  return a < b ? g : Eigen::Vector3d(-g);
}

bool PairGradients::kept(int a, int b, int face) const {
  return keep_[pair_index(a, b)][face] != 0;
}

Eigen::VectorXd PairGradients::angle_field(int a, int b, int c, int d) const {
  check_pair(a, b);
  check_pair(c, d);
  // Read the stored a < b fields in place; a reversed pair is a negated gradient.
  const FaceVectors& ab = unit_[pair_index(a, b)];
  const FaceVectors& cd = unit_[pair_index(c, d)];
  const std::vector<char>& keep_ab = keep_[pair_index(a, b)];
  const std::vector<char>& keep_cd = keep_[pair_index(c, d)];
  const double sign_ab = a < b ? 1.0 : -1.0, sign_cd = c < d ? 1.0 : -1.0;
  Eigen::VectorXd theta(ab.rows());
  for (Eigen::Index f = 0; f < theta.size(); ++f)
    theta[f] = keep_ab[f] && keep_cd[f]
                   ? signed_angle(sign_ab * ab.row(f).transpose(), sign_cd * cd.row(f).transpose(),
                                  normals_.row(f))
                   : std::numeric_limits<double>::quiet_NaN();
  return theta;
}

Eigen::VectorXd PairGradients::face_weights(int a, int b, int c, int d) const {
  for (const auto& [p, q] : {std::pair{a, b}, {c, d}, {a, c}, {b, d}}) check_pair(p, q);
  Eigen::VectorXd w = areas_;
  if (confidence_.empty()) return w;
  for (const auto& [p, q] : {std::pair{a, b}, {c, d}, {a, c}, {b, d}}) {
    const std::vector<float>& confidence = confidence_[pair_index(p, q)];
    for (Eigen::Index f = 0; f < w.size(); ++f) w[f] *= confidence[f];
  }
  return w;
}

float PairGradients::confidence(int a, int b, int face) const {
  return confidence_.empty() ? 1.0f : confidence_[pair_index(a, b)][face];
}

Descriptor PairGradients::descriptor(int a, int b, int c, int d) const {
  const Eigen::VectorXd theta1 = angle_field(a, b, c, d);
  const Eigen::VectorXd theta2 = angle_field(a, c, b, d);
  const Eigen::VectorXd weights = face_weights(a, b, c, d);
  Descriptor out;
  out.histogram = joint_histogram(theta1, theta2, weights, options_.bins, options_.soft_bins, &out.faces_left_out);
  return out;
}

int PointGradients::pair_index(int a, int b) const { return unordered_pair_index(a, b, num_sources); }

Eigen::Vector3f PointGradients::gradient(int i, int a, int b) const {
  const Eigen::Vector3f g = gradients.block<1, 3>(i, 3 * pair_index(a, b)).transpose();
  return a < b ? g : Eigen::Vector3f(-g);
}

PointGradients point_gradients(const Mesh& mesh, const PairGradients& gradients,
                               const std::vector<int>& vertices) {
  const int n = static_cast<int>(vertices.size()), sources = gradients.num_sources();
  const int pairs = sources * (sources - 1) / 2;
  std::vector<int> row(mesh.num_vertices(), -1);
  for (int i = 0; i < n; ++i) {
    if (vertices[i] < 0 || vertices[i] >= mesh.num_vertices())
      throw invalid_argument("vertex " + std::to_string(vertices[i]) + " is not a vertex of the mesh");
    row[vertices[i]] = i;
  }
  Eigen::MatrixXd normals = Eigen::MatrixXd::Zero(n, 3), sum = Eigen::MatrixXd::Zero(n, 3 * pairs);
  Eigen::VectorXd area = Eigen::VectorXd::Zero(n);  // of each vertex's faces
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int corner = 0; corner < 3; ++corner) {
      const int i = row[mesh.faces(f, corner)];
      if (i < 0) continue;
      const double w = gradients.areas()[f];
      area[i] += w;
      normals.row(i) += w * gradients.normals().row(f);
      for (int a = 0, p = 0; a < sources; ++a)
        for (int b = a + 1; b < sources; ++b, ++p)
          if (gradients.kept(a, b, f))
            sum.block<1, 3>(i, 3 * p) += w * gradients.confidence(a, b, f) * gradients.unit_gradient(a, b, f).transpose();
    }
  PointGradients out;
  out.num_sources = sources;
  out.normals.resize(n, 3);
  out.gradients.resize(n, 3 * pairs);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d normal = normals.row(i).normalized();
    out.normals.row(i) = normal.cast<float>().transpose();
    for (int p = 0; p < pairs; ++p) {
      Eigen::Vector3d g = sum.block<1, 3>(i, 3 * p).transpose() / (area[i] > 0 ? area[i] : 1.0);
      g -= g.dot(normal) * normal;
      out.gradients.block<1, 3>(i, 3 * p) = g.cast<float>().transpose();
    }
  }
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

namespace srd {

namespace {

// Partition of a 4-subset {p0<p1<p2<p3} by the partner of p0: p1 → A (0), p2 → B (1), p3 → C (2).
// Base histograms of a subset: (A,B) = 0, (A,C) = 1, (B,C) = 2.
int base_index(int x, int y) { return x + y - 1; }  // x < y ∈ {0, 1, 2}

// How the tuple's angle field angle(∇f_uv, ∇f_xy) relates to its partition's base field.
struct FieldMap {
  int partition = 0;
  bool negate = false;  // pairs in the other order
  bool shift = false;   // an odd number of reversed pairs: + π
};

FieldMap field_map(const std::array<int, 4>& sorted, int u, int v, int x, int y) {
  const int p0 = sorted[0];
  FieldMap m;
  const bool p0_first = (u == p0 || v == p0);
  const int partner = p0_first ? (u == p0 ? v : u) : (x == p0 ? y : x);
  m.partition = partner == sorted[1] ? 0 : partner == sorted[2] ? 1 : 2;
  m.negate = !p0_first;
  // The p0 pair is canonical as (p0, w); the other pair as (smaller, larger).
  const bool p0_pair_reversed = p0_first ? (v == p0) : (y == p0);
  const bool other_reversed = p0_first ? (x > y) : (u > v);
  m.shift = p0_pair_reversed != other_reversed;
  return m;
}

int map_bin(int bin, const FieldMap& m, int k) {
  if (m.negate) bin = k - 1 - bin;
  if (m.shift) bin = (bin + k / 2) % k;
  return bin;
}

}  // namespace

TupleDescriptors::TupleDescriptors(int num_points, int bins, std::vector<float> histograms)
    : num_points_(num_points), bins_(bins), histograms_(std::move(histograms)) {
  if (num_points < 0 || num_points > 16 || bins < 2 || bins % 2 != 0)
    throw invalid_argument("tuple descriptors: bad shape (" + std::to_string(num_points) +
                           " points, " + std::to_string(bins) + " bins)");
  binomial_.assign(static_cast<size_t>(num_points_ + 1) * 5, 0);
  for (int m = 0; m <= num_points_; ++m) {
    binomial_[m * 5] = 1;
    for (int r = 1; r <= 4; ++r)
      binomial_[m * 5 + r] = m == 0 ? 0 : binomial_[(m - 1) * 5 + r - 1] + binomial_[(m - 1) * 5 + r];
  }
  const size_t subsets = num_points_ >= 4 ? static_cast<size_t>(binomial_[num_points_ * 5 + 4]) : 0;
  if (histograms_.size() != subsets * 3 * bins_ * bins_)
    throw invalid_argument("tuple descriptors: " + std::to_string(histograms_.size()) +
                           " values for " + std::to_string(subsets) + " subsets of " +
                           std::to_string(bins_) + "x" + std::to_string(bins_) + " bins");
}

TupleDescriptors::TupleDescriptors(const PairGradients& gradients)
    : TupleDescriptors(gradients.num_sources(), gradients.options().bins,
                       std::vector<float>(gradients.num_sources() >= 4
                                              ? static_cast<size_t>(n_choose_4(gradients.num_sources())) * 3 *
                                                    gradients.options().bins * gradients.options().bins
                                              : 0)) {
  const int n = num_points_, k = bins_;
  std::vector<std::array<int, 4>> subsets;
  for (int p3 = 3; p3 < n; ++p3)
    for (int p2 = 2; p2 < p3; ++p2)
      for (int p1 = 1; p1 < p2; ++p1)
        for (int p0 = 0; p0 < p1; ++p0) subsets.push_back({p0, p1, p2, p3});
  const bool soft = gradients.options().soft_bins;
  tbb::parallel_for(0, static_cast<int>(subsets.size()), [&](int s) {
    const auto& p = subsets[s];
    const int index = subset_index(p);
    const Eigen::VectorXd theta[3] = {gradients.angle_field(p[0], p[1], p[2], p[3]),
                                      gradients.angle_field(p[0], p[2], p[1], p[3]),
                                      gradients.angle_field(p[0], p[3], p[1], p[2])};
    // The tuples whose field 1 is partition x and field 2 partition y: (A, B) = (p0, p1, p2, p3),
    // (A, C) = (p0, p1, p3, p2), (B, C) = (p0, p2, p3, p1); their weights use those four pairs.
    const std::array<std::array<int, 4>, 3> tuple_of_base = {
        {{p[0], p[1], p[2], p[3]}, {p[0], p[1], p[3], p[2]}, {p[0], p[2], p[3], p[1]}}};
    for (int x = 0; x < 3; ++x)
      for (int y = x + 1; y < 3; ++y) {
        const auto& t = tuple_of_base[base_index(x, y)];
        const Eigen::VectorXd weights = gradients.face_weights(t[0], t[1], t[2], t[3]);
        const Eigen::MatrixXd h = joint_histogram(theta[x], theta[y], weights, k, soft);
        float* out = histograms_.data() + (static_cast<size_t>(index) * 3 + base_index(x, y)) * k * k;
        for (int i = 0; i < k; ++i)
          for (int j = 0; j < k; ++j) out[i * k + j] = static_cast<float>(h(i, j));
      }
  });
}

int TupleDescriptors::subset_index(const std::array<int, 4>& sorted) const {
  return binomial_[sorted[0] * 5 + 1] + binomial_[sorted[1] * 5 + 2] + binomial_[sorted[2] * 5 + 3] +
         binomial_[sorted[3] * 5 + 4];
}

void TupleDescriptors::descriptor_into(const std::array<int, 4>& t, Eigen::MatrixXd& out) const {
  for (int i = 0; i < 4; ++i) {
    if (t[i] < 0 || t[i] >= num_points_)
      throw invalid_argument("tuple point " + std::to_string(t[i]) + " out of range (" +
                             std::to_string(num_points_) + " points)");
    for (int j = 0; j < i; ++j)
      if (t[i] == t[j]) throw invalid_argument("tuple points must be distinct");
  }
  std::array<int, 4> sorted = t;
  std::sort(sorted.begin(), sorted.end());
  const int k = bins_;
  // Field 1: angle(∇f_ab, ∇f_cd); field 2: angle(∇f_ac, ∇f_bd).
  const FieldMap m1 = field_map(sorted, t[0], t[1], t[2], t[3]);
  const FieldMap m2 = field_map(sorted, t[0], t[2], t[1], t[3]);
  const bool transposed = m1.partition > m2.partition;
  const int x = std::min(m1.partition, m2.partition), y = std::max(m1.partition, m2.partition);
  const float* h = histograms_.data() + (static_cast<size_t>(subset_index(sorted)) * 3 + base_index(x, y)) * k * k;
  out.resize(k, k);
  for (int i = 0; i < k; ++i)      // base row: partition x's bin
    for (int j = 0; j < k; ++j) {  // base column: partition y's bin
      const int b1 = transposed ? j : i, b2 = transposed ? i : j;
      out(map_bin(b1, m1, k), map_bin(b2, m2, k)) = h[i * k + j];
    }
}

Eigen::MatrixXd TupleDescriptors::descriptor(int a, int b, int c, int d) const {
  Eigen::MatrixXd out;
  descriptor_into({a, b, c, d}, out);
  return out;
}

}  // namespace srd
