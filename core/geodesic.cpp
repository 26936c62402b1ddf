#include "core/geodesic.hpp"

#include "core/gradient.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <string>
#include <utility>

#include <Eigen/Geometry>

#include "core/error.hpp"

namespace srd {

namespace {

void check_sources(const std::vector<int>& sources, int num_vertices, const char* who) {
  for (size_t c = 0; c < sources.size(); ++c)
    if (sources[c] < 0 || sources[c] >= num_vertices)
      throw invalid_argument(std::string(who) + ": source " + std::to_string(c) + " is vertex " +
                             std::to_string(sources[c]) + ", the mesh has " +
                             std::to_string(num_vertices) + " vertices");
}

Cholesky heat_factor(const SparseMatrix& L, const SparseMatrix& M, double t,
                     const CholeskyAnalysis* analysis) {
  SparseMatrix A = M + t * L;
  A.makeCompressed();
  return analysis != nullptr ? Cholesky(A, *analysis) : Cholesky(A);
}

double heat_time(const Mesh& mesh, double t_factor) {
  if (!(t_factor > 0.0) || !std::isfinite(t_factor))
    throw invalid_argument("HeatMethodDistance: t_factor must be positive and finite, got " +
                           std::to_string(t_factor));
  const double h = mean_edge_length(mesh);
  return t_factor * h * h;  // Crane et al. 2013, §3.2.4: t = h² (docs/design.md §4)
}

const SparseMatrix& checked_operators(const Mesh& mesh, const SparseMatrix& L,
                                      const SparseMatrix& M) {
  const Eigen::Index n = mesh.num_vertices();
  if (n == 0 || mesh.num_faces() == 0) throw invalid_argument("HeatMethodDistance: empty mesh");
  if (L.rows() != n || L.cols() != n || M.rows() != n || M.cols() != n)
    throw invalid_argument("HeatMethodDistance: the mesh has " + std::to_string(n) +
                           " vertices but L is " + std::to_string(L.rows()) + " x " +
                           std::to_string(L.cols()) + " and M is " + std::to_string(M.rows()) +
                           " x " + std::to_string(M.cols()));
  return L;
}

}  // namespace

HeatMethodDistance::HeatMethodDistance(const Mesh& mesh, const SparseMatrix& L,
                                       const SparseMatrix& M,
                                       std::shared_ptr<const GroundedLaplacian> poisson,
                                       double t_factor, const CholeskyAnalysis* analysis)
    : num_vertices_(mesh.num_vertices()),
      gradient_(gradient_operator(mesh)),
      t_(heat_time(mesh, t_factor)),
      heat_(heat_factor(checked_operators(mesh, L, M), M, t_, analysis)),
      poisson_(poisson ? std::move(poisson) : std::make_shared<const GroundedLaplacian>(L)) {
  if (poisson_->num_vertices() != num_vertices_)
    throw invalid_argument("HeatMethodDistance: the grounded Laplacian has " +
                           std::to_string(poisson_->num_vertices()) + " vertices, the mesh " +
                           std::to_string(num_vertices_));
  const Eigen::VectorXd areas = face_areas(mesh);
  for (int f = 0; f < mesh.num_faces(); ++f)
    if (!(areas[f] > 0.0))
      throw invalid_argument("HeatMethodDistance: face " + std::to_string(f) +
                             " has zero area; repair the mesh first (docs/design.md §1)");
  // −Gᵀ·diag(A)·X is the integrated divergence of a face field X (Crane et al.'s
  // ½ Σ cot θ₁ (e₁·X) + cot θ₂ (e₂·X)), since Gᵀ·diag(A)·G = L.
  Eigen::VectorXd weights(3 * mesh.num_faces());
  for (int f = 0; f < mesh.num_faces(); ++f) weights.segment<3>(3 * f).setConstant(areas[f]);
  const SparseMatrix divergence = SparseMatrix(gradient_.transpose()) * weights.asDiagonal();
  // Per face: its vertices in ascending order, G's three rows and Gᵀ·diag(A)'s three columns on
  // them (each has exactly these three entries: every face has positive area).
  const Eigen::SparseMatrix<double, Eigen::RowMajor> rows = gradient_;
  faces_.resize(static_cast<size_t>(mesh.num_faces()));
  for (int f = 0; f < mesh.num_faces(); ++f) {
    FaceOperator& face = faces_[static_cast<size_t>(f)];
    for (int k = 0; k < 3; ++k) {
      const int row = 3 * f + k;
      if (rows.outerIndexPtr()[row + 1] - rows.outerIndexPtr()[row] != 3 ||
          divergence.outerIndexPtr()[row + 1] - divergence.outerIndexPtr()[row] != 3)
        throw Error(ErrorKind::kInternal, "HeatMethodDistance: face " + std::to_string(f) +
                                              " does not have three gradient entries");
      for (int i = 0; i < 3; ++i) {
        const int p = rows.outerIndexPtr()[row] + i, q = divergence.outerIndexPtr()[row] + i;
        if (k == 0) face.vertex[i] = rows.innerIndexPtr()[p];
        if (rows.innerIndexPtr()[p] != face.vertex[i] || divergence.innerIndexPtr()[q] != face.vertex[i])
          throw Error(ErrorKind::kInternal, "HeatMethodDistance: face " + std::to_string(f) +
                                                "'s gradient and divergence entries are not on its vertices");
        face.gradient[k][i] = rows.valuePtr()[p];
        face.divergence[k][i] = divergence.valuePtr()[q];
      }
    }
  }
}

Eigen::MatrixXd HeatMethodDistance::distances(const std::vector<int>& sources) const {
  check_sources(sources, num_vertices_, "HeatMethodDistance::distances");
  const Eigen::Index S = static_cast<Eigen::Index>(sources.size());

  // Step 1, one multi-column solve: (M + tL) u = δ_s.
  Eigen::MatrixXd delta = Eigen::MatrixXd::Zero(num_vertices_, S);
  for (Eigen::Index c = 0; c < S; ++c) delta(sources[static_cast<size_t>(c)], c) = 1.0;
  const Eigen::MatrixXd u = heat_.solve(delta);

  // Steps 2-4: X = −∇u/|∇u| per face, then with this project's PSD L, L φ = −(integrated
  // divergence of X) = Gᵀ·diag(A)·X, solved with the grounded factor (sign checked in
  // tests/geodesic_test.cpp: distances grow away from the source). Steps 2 and 3 run fused, one
  // column at a time (integrated_divergence): the 3F × S field X never exists.
  Eigen::MatrixXd b(num_vertices_, S);
  tbb::parallel_for(Eigen::Index{0}, S, [&](Eigen::Index c) {
    integrated_divergence(u.col(c).data(), b.col(c).data());
  });
  Eigen::MatrixXd phi = poisson_->solve(b);

  // Step 5: φ(s) = 0; what remains negative is rounding and smoothing near s.
  for (Eigen::Index c = 0; c < S; ++c) {
    auto col = phi.col(c);
    col.array() -= col[sources[static_cast<size_t>(c)]];
    col = col.cwiseMax(0.0);
  }
  return phi;
}

// Per face f: X_f = G_f u (the face's three rows of G), X_f ← −X_f/|X_f| (0 where u has no
// gradient), then b += X_f scattered through the face's three columns of Gᵀ·diag(A). The
// arithmetic is that of the sparse products G·u and (Gᵀ·diag(A))·X of the unfused form, term for
// term and in the same order: Eigen's column-major sparse × dense product accumulates X(k) from 0
// over G's columns (vertices) in ascending order — the face's sorted vertices here — and b(i) over
// the columns k of Gᵀ·diag(A) in ascending order — the faces in order here. So the result is
// bitwise the unfused one (checked on the SHREC'07 meshes 1, 2, 5, 8, 15, 292 and the generated
// shapes, docs/speed.md), at a fraction of its memory traffic: those products walked rows of
// column-major matrices with strides of V and 3F doubles, and X (3F × S, 53 MB for SHREC'07
// model 8 and 100 sources) went through memory twice.
void HeatMethodDistance::integrated_divergence(const double* u, double* b) const {
  std::fill(b, b + num_vertices_, 0.0);
  for (const FaceOperator& face : faces_) {
    const double u0 = u[face.vertex[0]], u1 = u[face.vertex[1]], u2 = u[face.vertex[2]];
    Eigen::Vector3d g;
    for (int k = 0; k < 3; ++k)
      g[k] = ((0.0 + face.gradient[k][0] * u0) + face.gradient[k][1] * u1) + face.gradient[k][2] * u2;
    const double norm = g.norm();
    // u underflows to exactly 0 only far beyond the heat's reach: no direction, no flux.
    if (norm > 0.0) g /= -norm;
    else g.setZero();
    // The face's vertices are distinct: each b(i) takes its three terms in k order in a register.
    for (int i = 0; i < 3; ++i) {
      double sum = b[face.vertex[i]];
      for (int k = 0; k < 3; ++k) sum += face.divergence[k][i] * g[k];
      b[face.vertex[i]] = sum;
    }
  }
}

Eigen::MatrixXd heat_geodesic_distances(const Mesh& mesh, const std::vector<int>& sources,
                                        double t_factor) {
  const SparseMatrix L = cotangent_laplacian(mesh);
  const SparseMatrix M = mass_matrix(mesh);
  return HeatMethodDistance(mesh, L, M, nullptr, t_factor).distances(sources);
}

Eigen::MatrixXd dijkstra_distances(const Mesh& mesh, const std::vector<int>& sources) {
  const int n = mesh.num_vertices();
  check_sources(sources, n, "dijkstra_distances");
  // Undirected edge list in compressed (CSR) form; each edge appears once per direction.
  std::vector<std::pair<int, int>> directed;
  directed.reserve(static_cast<size_t>(mesh.num_faces()) * 6);
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      directed.emplace_back(a, b);
      directed.emplace_back(b, a);
    }
  std::sort(directed.begin(), directed.end());
  directed.erase(std::unique(directed.begin(), directed.end()), directed.end());
  std::vector<int> offsets(static_cast<size_t>(n) + 1, 0);
  for (const auto& [a, b] : directed) ++offsets[static_cast<size_t>(a) + 1];
  for (int i = 0; i < n; ++i)
    offsets[static_cast<size_t>(i) + 1] += offsets[static_cast<size_t>(i)];
  std::vector<int> neighbour(directed.size());
  std::vector<double> length(directed.size());
  for (size_t e = 0; e < directed.size(); ++e) {
    neighbour[e] = directed[e].second;
    length[e] =
        (mesh.vertices.row(directed[e].first) - mesh.vertices.row(directed[e].second)).norm();
  }

  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd D(n, static_cast<Eigen::Index>(sources.size()));
  using Entry = std::pair<double, int>;
  for (size_t c = 0; c < sources.size(); ++c) {
    auto d = D.col(static_cast<Eigen::Index>(c));
    d.setConstant(kInfinity);
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
    d[sources[c]] = 0.0;
    queue.emplace(0.0, sources[c]);
    while (!queue.empty()) {
      const auto [dist, v] = queue.top();
      queue.pop();
      if (dist > d[v]) continue;  // a stale entry: v was settled through a shorter path
      for (int e = offsets[static_cast<size_t>(v)]; e < offsets[static_cast<size_t>(v) + 1]; ++e) {
        const int w = neighbour[static_cast<size_t>(e)];
        const double candidate = dist + length[static_cast<size_t>(e)];
        if (candidate < d[w]) {
          d[w] = candidate;
          queue.emplace(candidate, w);
        }
      }
    }
  }
  return D;
}

}  // namespace srd
