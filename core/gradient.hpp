#pragma once
// The per-face gradient of a piecewise-linear function (libigl's grad), shared by the SRD's
// gradient fields (docs/design.md §2) and the heat method's normalised gradient and divergence (§4).

#include <Eigen/Core>

#include "core/laplacian.hpp"
#include "core/mesh.hpp"

namespace srd {

using FaceVectors = Eigen::Matrix<double, Eigen::Dynamic, 3>;  // one 3-vector per face

// G (3F × V): rows 3f..3f+2 hold ∇f on face f, ∇f = (1 / 2A) Σ_i f_i (n × e_i), e_i the edge
// opposite vertex i, counter-clockwise. Zero-area faces get zero rows (prepare_mesh removes
// them). Gᵀ·diag(A)·G is the cotangent Laplacian; −Gᵀ·diag(A)·X the integrated divergence of a
// face vector field X.
SparseMatrix gradient_operator(const Mesh& mesh);
FaceVectors face_gradients(const Mesh& mesh, const Eigen::VectorXd& f);

}  // namespace srd
