#pragma once
// ShapeFeatures: everything a match needs, computed once per shape (docs/design.md §4, §6). A plain value
// type: the service stores it, and matching two ShapeFeatures recomputes nothing from the meshes.
//
// Data flow: prepared mesh → L, M → spectrum (shift-invert over CHOLMOD) → HKS at t = c/λ₁ →
// heat-method geodesics (both factorizations built once) → sparse points (HKS-ordered geodesic
// cover) and extreme points (local HKS maxima) → sparse geodesic matrix → Jain-Zhang embedding →
// harmonic fields of the extreme points (the grounded factor reused) → the SRD of every ordered
// 4-tuple of extreme points (TupleDescriptors) → [dense map data].

#include <map>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "core/embedding.hpp"
#include "core/mesh_check.hpp"
#include "core/sampling.hpp"
#include "core/spectrum.hpp"
#include "core/srd.hpp"

namespace srd {

struct FeatureOptions {
  // 20 eigenpairs: the HKS truncation at 0.3/λ₁ is below 1e-3 relative (docs/results_notes.md,
  // "The spectrum"), the extreme points of SHREC'07 models 1, 5, 8, 15 and 292 are the same with
  // 15 to 50 pairs, and the eigensolve's time grows with the count (docs/matcher.md, docs/speed.md).
  SpectrumOptions spectrum = {.num_eigenpairs = 20};
  // HKS time t = hks_time_factor / λ₁. 0.35/λ₁ keeps the fingers and the armadillos' ears that
  // 1/λ₁ smooths away (docs/design.md §4; the study is docs/results_notes.md, change 8).
  double hks_time_factor = 0.35;
  SamplingOptions sampling;
  EmbeddingOptions embedding;
  SrdOptions srd;
  // Keep each vertex's geodesic distances to the sparse points (float), for the dense map.
  bool dense_data = true;
  // With dense data: also keep this many Laplace-Beltrami eigenvectors (float) and the lumped
  // mass, so the matcher can refine its dense map by ZoomOut (core/zoomout.hpp); 0: none. The
  // spectrum is then computed with max(spectrum.num_eigenpairs, dense_basis) pairs (the HKS and
  // `eigenvalues` still use the first num_eigenpairs, so the other features do not change).
  // Off by default: 40 pairs roughly double the eigensolve (docs/results_notes.md, ZoomOut).
  int dense_basis = 0;
};

// The parameters that make two shapes' features comparable (the service refuses to mix others):
// every field of FeatureOptions that changes a feature's numbers, derived by feature_parameters()
// alone. Left out: SpectrumOptions::max_iterations (a converged solve does not depend on it; it
// only decides when to give up) and FeatureOptions::dense_data (whether the dense data is kept; it
// enters as dense_basis = 0 without it). features.cpp checks at compile time (field_count) that
// every options struct still has the fields counted here, and server/convert.cpp that the proto
// message carries every field.
struct FeatureParameters {
  int bins = 0;
  double gradient_threshold = 0;
  double hks_time_factor = 0;
  int num_eigenpairs = 0;
  int target_sparse_points = 0;
  int max_extreme_points = 0;
  int embedding_dimensions = 0;
  bool soft_bins = false;
  int dense_basis = 0;  // 0 without dense data
  double gradient_weight = 0;
  int extreme_neighbours = 0;       // SamplingOptions
  double embedding_sigma = 0;       // EmbeddingOptions::sigma
  double spectrum_shift = 0;        // SpectrumOptions::shift
  int guard_eigenpairs = 0;         // SpectrumOptions
  int lanczos_ncv = 0;              // SpectrumOptions::ncv
  double lanczos_tolerance = 0;     // SpectrumOptions::tolerance
  bool operator==(const FeatureParameters&) const = default;
};
FeatureParameters feature_parameters(const FeatureOptions& options);

// `m` rounded to the nearest float, value by value, kept in double: the precision at which
// ShapeFeatures::sparse_distances are held (and stored: server/convert).
inline Eigen::MatrixXd at_float_precision(const Eigen::MatrixXd& m) { return m.cast<float>().cast<double>(); }

struct ShapeFeatures {
  FeatureParameters parameters;
  // The prepared mesh and how it relates to the input file (docs/design.md §1).
  int num_input_vertices = 0;
  int num_vertices = 0;
  int num_faces = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // normalised = (input − centroid)·scale
  double scale = 1.0;
  std::vector<int> input_vertex;  // prepared vertex → 0-based input vertex id

  Eigen::VectorXd eigenvalues;  // of L φ = λ M φ, area-1 units
  double hks_time = 0;

  // Sparse points: prepared vertex ids in descending HKS order, their HKS, their pairwise
  // geodesic distances (area-1 units) and the covering radius used. The distances are computed
  // in double and rounded to float precision once the embedding has used them
  // (at_float_precision; docs/design.md §6.12): every later use — the assignment's distortion, the
  // protrusion frame, the retrieval vector — reads what the store's 4-byte values hold exactly.
  std::vector<int> sparse;
  Eigen::VectorXd sparse_hks;
  Eigen::MatrixXd sparse_distances;
  double sparse_radius = 0;
  // The sparse points' prepared (normalised) positions, n × 3: the protrusion frame's
  // (core/protrusion_frame.hpp). Empty in features stored before them.
  Eigen::MatrixXd sparse_positions;

  // Extreme points: positions into `sparse`, descending HKS (the canonical order of docs/design.md §3).
  std::vector<int> extreme;

  // Jain-Zhang embedding of the sparse points (n × d) and its eigenvalues (descending).
  Eigen::MatrixXd embedding;
  Eigen::VectorXd embedding_eigenvalues;

  // The SRD of every ordered 4-tuple of distinct extreme points (empty when fewer than 4).
  TupleDescriptors tuple_srds;
  // The extreme points' pair gradients at every sparse point (empty when fewer than 4 extremes):
  // the matcher compares angle fields point by point across a candidate's sparse map
  // (MatchOptions::orient_embedding).
  PointGradients sparse_gradients;

  // For the dense map: V × n geodesic distances from every prepared vertex to each sparse
  // point; empty when FeatureOptions::dense_data is false.
  Eigen::MatrixXf vertex_sparse_distances;
  // For ZoomOut (FeatureOptions::dense_basis): V × b M-orthonormal eigenvectors, ascending, and
  // the lumped mass per vertex; empty when not asked.
  Eigen::MatrixXf dense_basis;
  Eigen::VectorXf vertex_mass;

  std::vector<std::string> warnings;           // from the mesh checks and the pipeline
  std::map<std::string, double> timings_ms;    // per stage

  int num_extreme() const { return static_cast<int>(extreme.size()); }
  // The dense data: vertex_sparse_distances, and the ZoomOut basis with its masses.
  bool has_dense_data() const { return vertex_sparse_distances.size() > 0; }
  void drop_dense_data() {
    vertex_sparse_distances.resize(0, 0);
    dense_basis.resize(0, 0);
    vertex_mass.resize(0);
  }
  int extreme_vertex(int i) const { return sparse[extreme[i]]; }
};

// Correspondences between two shapes' prepared vertices (the matcher's) in the ids of their input
// files (ShapeFeatures::input_vertex; docs/design.md §1): the CLI and the server answer in these.
std::vector<std::pair<int, int>> input_vertex_pairs(const ShapeFeatures& source, const ShapeFeatures& target,
                                                    const std::vector<std::pair<int, int>>& pairs);
// A dense map (per source prepared vertex its target prepared vertex) per source INPUT vertex:
// its target's input id, −1 for the input vertices the preparation dropped.
std::vector<int> input_vertex_dense_map(const ShapeFeatures& source, const ShapeFeatures& target,
                                        const std::vector<int>& dense);

// The whole per-shape pipeline, one shape in one task (docs/design.md §6). Throws srd::Error.
ShapeFeatures compute_features(const PreparedMesh& mesh, const FeatureOptions& options = {});

// The dense data's distances (ShapeFeatures::vertex_sparse_distances) recomputed from the
// prepared mesh and the sparse points' prepared vertex ids (ShapeFeatures::sparse): bit for bit
// what compute_features kept, because compute_features computes them through the same two
// functions (the pipeline's heat-method solver, then its one multi-column solve; docs/design.md
// §6.7). What the store keeps instead of the V × n floats. Costs the geodesic stage of the
// pipeline: L, M, one analysis, two factorizations and one solve of n columns (docs/scale.md).
// Deterministic whatever the thread count (core/cholesky.hpp, core/geodesic.hpp). Throws
// kInvalidArgument for an empty mesh or a sparse id out of range, kNotPositiveDefinite on a
// disconnected mesh.
Eigen::MatrixXf vertex_sparse_distances(const Mesh& prepared, const std::vector<int>& sparse);

}  // namespace srd
