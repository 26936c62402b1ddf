#include "client/eval/evaluation.hpp"

#include <algorithm>
#include <array>
#include <memory>
#include <numeric>
#include <string>

#include <Eigen/Geometry>

#include "core/error.hpp"
#include "core/geodesic.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/harmonic.hpp"
#include "core/laplacian.hpp"
#include "core/matcher.hpp"

namespace srd::eval {
namespace {

constexpr std::array<std::pair<PermutationMethod, const char*>, 3> kMethodNames = {
    {{PermutationMethod::kSrd, "srd"}, {PermutationMethod::kIcd, "icd"}, {PermutationMethod::kGdd, "gdd"}}};

}  // namespace

const std::vector<PermutationClass>& permutation_classes() {
  static const std::vector<PermutationClass> classes = [] {
    std::vector<int> humans;
    for (int m = 1; m <= 20; ++m)
      if (m != 16 && m != 18) humans.push_back(m);  // BIM's 18
    std::vector<int> hands, armadillos;
    for (int m = 181; m <= 200; ++m) hands.push_back(m);
    for (int m = 281; m <= 300; ++m) armadillos.push_back(m);
    return std::vector<PermutationClass>{{"human", {0, 1, 11, 12, 33}, humans},
                                         {"hand", {3, 5, 7, 9, 11}, hands},
                                         {"armadillo", {16, 22, 24, 26, 27}, armadillos}};
  }();
  return classes;
}

PermutationMethod parse_permutation_method(std::string_view name) {
  for (const auto& [method, method_name] : kMethodNames)
    if (name == method_name) return method;
  throw invalid_argument("unknown permutation method '" + std::string(name) + "' (srd, icd, gdd)");
}

const char* permutation_method_name(PermutationMethod method) {
  for (const auto& [m, name] : kMethodNames)
    if (m == method) return name;
  return "?";
}

PointSetData point_set_data(const Mesh& mesh, const std::vector<int>& points,
                            const PointSetOptions& options) {
  const int n = static_cast<int>(points.size());
  if (n < 4) throw invalid_argument("the permutation test needs at least 4 points, got " + std::to_string(n));
  for (int i = 0; i < n; ++i) {
    if (points[i] < 0 || points[i] >= mesh.num_vertices())
      throw invalid_argument("point " + std::to_string(points[i]) + " out of range: mesh has " +
                             std::to_string(mesh.num_vertices()) + " vertices");
    for (int j = 0; j < i; ++j)
      if (points[i] == points[j]) throw invalid_argument("point " + std::to_string(points[i]) + " given twice");
  }
  PointSetData out;
  out.points = points;
  const SparseMatrix L = cotangent_laplacian(mesh), M = mass_matrix(mesh);
  // docs/design.md §2: one factorization for the harmonic fields and the heat method's Poisson step.
  auto poisson = std::make_shared<const GroundedLaplacian>(L, points[0]);
  const HarmonicFields fields(*poisson, points);
  for (int k : options.bins) {
    SrdOptions srd_options;
    srd_options.bins = k;
    srd_options.gradient_threshold = options.gradient_threshold;
    srd_options.soft_bins = options.soft_bins;
    srd_options.gradient_weight = options.gradient_weight;
    const PairGradients gradients(mesh, fields, srd_options);
    out.srds.emplace(k, TupleDescriptors(gradients));
  }
  const HeatMethodDistance heat(mesh, L, M, poisson, options.heat_t_factor);
  const Eigen::MatrixXd d = heat.distances(points);  // V × n
  out.distances.resize(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) out.distances(i, j) = 0.5 * (d(points[j], i) + d(points[i], j));
  out.icd = IntersectionConfiguration(d, M.diagonal(), options.icd);
  return out;
}

Eigen::Vector3d ring_normal(const Mesh& mesh, int vertex) {
  if (vertex < 0 || vertex >= mesh.num_vertices()) throw invalid_argument("vertex " + std::to_string(vertex) + " out of range");
  const Faces& F = mesh.faces;
  const auto normals = face_normals(mesh);
  const Eigen::VectorXd areas = face_areas(mesh);
  // The vertex's 2-ring: faces touching it, then faces touching their vertices.
  std::vector<char> ring(mesh.num_vertices(), 0);
  ring[vertex] = 1;
  for (int step = 0; step < 2; ++step) {
    std::vector<char> next = ring;
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      if (ring[F(f, 0)] || ring[F(f, 1)] || ring[F(f, 2)])
        for (int c = 0; c < 3; ++c) next[F(f, c)] = 1;
    ring = std::move(next);
  }
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    if (ring[F(f, 0)] && ring[F(f, 1)] && ring[F(f, 2)]) n += areas[f] * normals.row(f).transpose();
  return n.normalized();
}

double hand_handedness(const Mesh& mesh, int palm, int little_junction, int fore_junction, int middle_junction) {
  for (int v : {palm, little_junction, fore_junction, middle_junction})
    if (v < 0 || v >= mesh.num_vertices()) throw invalid_argument("hand vertex " + std::to_string(v) + " out of range");
  const Eigen::Vector3d n = ring_normal(mesh, palm);
  auto x = [&](int v) -> Eigen::Vector3d { return mesh.vertices.row(v).transpose(); };
  const Eigen::Vector3d across = x(fore_junction) - x(little_junction), along = x(middle_junction) - x(palm);
  return across.cross(along).dot(n) / (across.norm() * along.norm());
}

double palm_frame_handedness(const Mesh& mesh, int palm, int thumb_tip, int little_tip) {
  for (int v : {palm, thumb_tip, little_tip})
    if (v < 0 || v >= mesh.num_vertices()) throw invalid_argument("hand vertex " + std::to_string(v) + " out of range");
  const Eigen::Vector3d n = ring_normal(mesh, palm);
  auto x = [&](int v) -> Eigen::Vector3d { return mesh.vertices.row(v).transpose(); };
  const Eigen::Vector3d thumb = x(thumb_tip) - x(palm), little = x(little_tip) - x(palm);
  return thumb.cross(little).dot(n) / (thumb.norm() * little.norm());
}

int rank_with_ties_against(const std::vector<double>& scores, int index) {
  int rank = 1;
  for (int i = 0; i < static_cast<int>(scores.size()); ++i)
    if (i != index && scores[i] <= scores[index]) ++rank;
  return rank;
}

void RankHistogram::add(int rank) {
  ++pairs;
  first += rank == 1;
  le2 += rank <= 2;
  le5 += rank <= 5;
  le10 += rank <= 10;
}

namespace {

double gdd_cost(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const std::vector<int>& perm) {
  double cost = 0;
  const int n = static_cast<int>(a.rows());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) cost += std::abs(a(i, j) - b(perm[i], perm[j]));
  return cost;
}

}  // namespace

PermutationRanking rank_permutations(const PointSetData& source, const PointSetData& target,
                                     const RankOptions& options) {
  const int n = static_cast<int>(source.points.size());
  if (static_cast<int>(target.points.size()) != n)
    throw invalid_argument("source has " + std::to_string(n) + " points, target " +
                           std::to_string(target.points.size()));
  if (n > 8) throw invalid_argument("at most 8 points (8! permutations)");
  const TupleDescriptors* s_srd = nullptr;
  const TupleDescriptors* t_srd = nullptr;
  if (options.method == PermutationMethod::kSrd) {
    const auto si = source.srds.find(options.bins), ti = target.srds.find(options.bins);
    if (si == source.srds.end() || ti == target.srds.end())
      throw invalid_argument("SRD tables for k = " + std::to_string(options.bins) + " were not computed");
    s_srd = &si->second;
    t_srd = &ti->second;
  }
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  std::vector<PermutationScore> all;
  do {  // lexicographic order: the identity comes first
    double score = 0;
    switch (options.method) {
      case PermutationMethod::kSrd:
        score = srd_assignment_cost(*s_srd, *t_srd, perm, options.metric, options.chirality, nullptr,
                                    options.tuples);
        break;
      case PermutationMethod::kGdd: score = gdd_cost(source.distances, target.distances, perm); break;
      case PermutationMethod::kIcd: score = icd_cost(source.icd, target.icd, perm); break;
    }
    all.push_back({perm, score});
  } while (std::next_permutation(perm.begin(), perm.end()));
  std::vector<double> scores;
  for (const auto& p : all) scores.push_back(p.score);
  PermutationRanking out;
  out.identity_rank = rank_with_ties_against(scores, 0);
  std::stable_sort(all.begin(), all.end(),
                   [](const PermutationScore& x, const PermutationScore& y) { return x.score < y.score; });
  out.permutations = std::move(all);
  return out;
}

}  // namespace srd::eval
