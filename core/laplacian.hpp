#pragma once
// Cotangent Laplacian and lumped mass matrix (libigl's cotmatrix / massmatrix, but with the sign
// of docs/design.md: L is positive semi-definite, rows sum to 0).

#include <Eigen/SparseCore>

#include "core/mesh.hpp"

namespace srd {

using SparseMatrix = Eigen::SparseMatrix<double>;  // column-major

// L_ij = −½ (cot α_ij + cot β_ij) for an edge (i, j), L_ii = −Σ_j L_ij. Symmetric, PSD,
// nnz = V + 2E. Scale-invariant: cotangents depend on angles only.
SparseMatrix cotangent_laplacian(const Mesh& mesh);

// Barycentric lumped mass: M_ii = one third of the area of the faces around i. Diagonal.
SparseMatrix mass_matrix(const Mesh& mesh);

// The same as a vector of diagonal entries.
Eigen::VectorXd vertex_areas(const Mesh& mesh);

}  // namespace srd
