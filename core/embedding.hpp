#pragma once
// The spectral embedding of Jain and Zhang (2006) that docs/design.md §4 (the paper's §5) matches sparse
// points in: a Gaussian affinity of the sparse points' geodesic distances, its leading
// eigenvectors without the constant-like first one, scaled by the square roots of their
// eigenvalues.

#include <Eigen/Core>

namespace srd {

struct EmbeddingOptions {
  int dimensions = 6;  // the paper's six non-constant leading eigenvectors
  double sigma = 0;    // Gaussian width in distance units; 0: the median pairwise distance (docs/design.md §4)
};

struct SpectralEmbedding {
  // n × dimensions: column j is the eigenvector of the (j+2)-th largest eigenvalue of W (the
  // largest, whose eigenvector has one sign — Perron-Frobenius for W > 0 — is skipped), unit
  // length, times sqrt(|λ|). Each column's sign is arbitrary (the matcher searches them); the
  // output is deterministic for the same input.
  Eigen::MatrixXd coordinates;
  Eigen::VectorXd eigenvalues;  // the `dimensions` eigenvalues used, descending
  double sigma = 0;             // the width used
};

// W_ij = exp(−d_ij² / 2σ²) over an n × n symmetric distance matrix with zero diagonal; a dense
// symmetric eigensolve (n is about 100). Throws kInvalidArgument when the matrix is not square,
// not symmetric (to 1e-9 relative), has a negative or non-finite entry, when n < dimensions + 1,
// or when σ is negative or the median distance is 0.
SpectralEmbedding jain_zhang_embedding(const Eigen::MatrixXd& distances,
                                       const EmbeddingOptions& options = {});

}  // namespace srd
