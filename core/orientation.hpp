#pragma once
// Whether a map keeps the orientation its extreme assignment implies, judged point by point by
// the tuples' signed angle fields (docs/design.md §3) at the sparse points. A histogram (the SRD) cannot
// see a map that sends a body's front to its back — it negates θ there, and the histograms of the
// whole surface stay close — but the fields at corresponding points can. The matcher uses this to
// choose among embeddings that give the same extreme assignment (MatchOptions::orient_embedding)
// and among ZoomOut runs (MatchOptions::orient_zoomout).

#include <array>
#include <vector>

#include <Eigen/Core>

#include "core/features.hpp"

namespace srd {

// The target sparse point (position in ShapeFeatures::sparse) geodesically nearest each of the
// given vertices, every vertex when `vertices` is empty (ShapeFeatures::vertex_sparse_distances:
// the features need their dense data).
std::vector<int> nearest_sparse(const ShapeFeatures& features, const std::vector<int>& vertices = {});

// Both angle fields of each tuple at every sparse point of both shapes — the source's tuples, and
// on the target their images under an assignment — as z = (u·v, n·(u × v)) of the field's two
// gradients u, v (its angle, weighted by the gradients' confidence). Built once per match, so
// each sparse map's agreement is one sum. Needs both features' sparse gradients.
class SparseAngleFields {
 public:
  SparseAngleFields(const ShapeFeatures& source, const ShapeFeatures& target,
                    const std::vector<std::array<int, 4>>& tuples, const std::vector<int>& assignment);
  // Σ Re(z_s z̄_t) / Σ |z_s| |z_t| over the source sparse points i and their images
  // sparse_target[i], both fields of every tuple: the weighted mean of cos(θ_s − θ_t), in [−1, 1].
  double agreement(const std::vector<int>& sparse_target) const;

 private:
  Eigen::MatrixXcd source_, target_;  // points × 2·tuples
};

// How well the angle fields of an extreme assignment's tuples agree point by point across a sparse
// map (`sparse_target[i]`: the target sparse position of source sparse point i), in [−1, 1]:
// SparseAngleFields::agreement. 0 without sparse gradients.
double orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                             const std::vector<std::array<int, 4>>& tuples,
                             const std::vector<int>& assignment, const std::vector<int>& sparse_target);

// orientation_agreement of a dense map (`dense[v]`: the target vertex of source vertex v), seen at
// the source's sparse points: each image stands for the target sparse point geodesically nearest
// it (nearest_sparse). 0 without dense data or sparse gradients.
double dense_orientation_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                                   const std::vector<std::array<int, 4>>& tuples,
                                   const std::vector<int>& assignment, const std::vector<int>& dense);

}  // namespace srd
