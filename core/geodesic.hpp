#pragma once
// Geodesic distances (docs/design.md §4): the heat method of Crane, Weischedel and Wardetzky (2013) as a
// solver class that factors in its constructor and answers many sources after
// (geometry-central's HeatMethodDistanceSolver pattern), a one-shot free function beside it, and
// exact graph (Dijkstra) distances for validation.
//
// Heat method, with this project's PSD L (rows sum to 0):
//   1. (M + tL) u = δ_s, t = t_factor · h², h the mean edge length;
//   2. X = −∇u / |∇u| per face;
//   3. b_i = ½ Σ_faces cot θ₁ (e₁·X) + cot θ₂ (e₂·X), the integrated divergence at vertex i
//      (e₁, e₂ the face's edges leaving i, θ₁, θ₂ the angles opposite them);
//   4. L φ = −b (Crane's Laplacian is −L), solved with docs/design.md §2's grounded factor L_r; Σ b = 0
//      exactly, so the grounded solution solves the full system up to a constant;
//   5. φ shifted so φ(s) = 0, negatives (numerical only) clamped to 0.
// Not exact even on a plane: t smooths the distance (a rounded cone at the source) and the
// natural (Neumann) boundary condition of both solves bends it near the boundary; the errors
// measured in tests/geodesic_test.cpp are stated there (unit-area sphere: below 3 % beyond 6
// mean edge lengths from the source, mean 1 %; up to 22 % on the first ring, 4.4 % beyond 3).
// Step 5's clamp found nothing to clamp on the sphere, plane patch and humanoid: the source was
// each column's minimum.
// On SHREC'07 human 8 (11,015 vertices) and armadillo 292 (21,774), 100 sources, vertices
// farther than 0.1: heat / Dijkstra mean 0.97 and 0.96, range [0.84, 1.06] and [0.87, 1.07]
// (Dijkstra zig-zags, so it overestimates). Cost on one core: constructor 0.06 s and 0.14 s
// (two factorizations), 100 sources 0.28 s and 0.59 s.

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "core/cholesky.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/laplacian.hpp"
#include "core/mesh.hpp"

namespace srd {

class HeatMethodDistance {
 public:
  // Precomputes the per-face geometry, factors M + tL, and (when `poisson` is null) factors
  // its own grounded Laplacian. A shared `poisson` must come from the same L (for example the
  // harmonic fields' factor, docs/design.md §2: one factorization serves every Poisson solve). L and M
  // are cotangent_laplacian(mesh) and mass_matrix(mesh). Throws kInvalidArgument on mismatched
  // sizes or t_factor ≤ 0, kNotPositiveDefinite on a disconnected mesh.
  // `analysis`, when given, is a CholeskyAnalysis of L's pattern (which M + tL has): M + tL is
  // then only factorized numerically, with the same result (core/cholesky.hpp).
  HeatMethodDistance(const Mesh& mesh, const SparseMatrix& L, const SparseMatrix& M,
                     std::shared_ptr<const GroundedLaplacian> poisson = nullptr,
                     double t_factor = 1.0, const CholeskyAnalysis* analysis = nullptr);

  // V × |sources|: column c holds the distance from sources[c] to every vertex, in the mesh's
  // length units. ONE multi-column solve for the heat step and ONE for the Poisson step, however
  // many sources. Throws kInvalidArgument for a source out of range.
  Eigen::MatrixXd distances(const std::vector<int>& sources) const;

  double time() const { return t_; }
  int num_vertices() const { return num_vertices_; }
  const GroundedLaplacian& poisson() const { return *poisson_; }
  const SparseMatrix& gradient() const { return gradient_; }  // G of core/gradient.hpp

 private:
  // b = Gᵀ·diag(A)·(−∇u/|∇u|) for one column u (V doubles each).
  void integrated_divergence(const double* u, double* b) const;

  // One face's share of G and Gᵀ·diag(A): its vertices in ascending order, gradient[k][i] =
  // G(3f + k, vertex[i]), divergence[k][i] = (Gᵀ·diag(A))(vertex[i], 3f + k).
  struct FaceOperator {
    int vertex[3];
    double gradient[3][3];
    double divergence[3][3];
  };

  int num_vertices_;
  SparseMatrix gradient_;    // G, 3F × V (core/gradient.hpp)
  std::vector<FaceOperator> faces_;
  double t_;
  Cholesky heat_;
  std::shared_ptr<const GroundedLaplacian> poisson_;
};

// One-shot: builds L, M and both factorizations, then solves. For repeated queries on the same
// mesh keep a HeatMethodDistance instead.
Eigen::MatrixXd heat_geodesic_distances(const Mesh& mesh, const std::vector<int>& sources,
                                        double t_factor = 1.0);

// Exact shortest paths along mesh edges (edge lengths), V × |sources|; +infinity for vertices
// not connected to the source. The validation variant: never shorter than the polyhedral
// geodesic, usually longer (paths zig-zag along edges).
Eigen::MatrixXd dijkstra_distances(const Mesh& mesh, const std::vector<int>& sources);

}  // namespace srd
