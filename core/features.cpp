#include "core/features.hpp"

#include <algorithm>
#include <chrono>
#include <memory>

#include "core/error.hpp"
#include "core/geodesic.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/harmonic.hpp"
#include "core/laplacian.hpp"
#include "core/stopwatch.hpp"

namespace srd {

FeatureParameters feature_parameters(const FeatureOptions& o) {
  return {o.srd.bins,         o.srd.gradient_threshold,         o.hks_time_factor,
          o.spectrum.num_eigenpairs, o.sampling.target_sparse_points, o.sampling.max_extreme_points,
          o.embedding.dimensions, o.srd.soft_bins, o.dense_data ? o.dense_basis : 0,
          o.srd.gradient_weight};
}

ShapeFeatures compute_features(const PreparedMesh& prepared, const FeatureOptions& options) {
  validate(options.srd);
  if (!(options.hks_time_factor > 0))
    throw invalid_argument("HKS time factor must be positive");
  if (options.dense_basis != 0 && (options.dense_basis < 8 || options.dense_basis > 200))
    throw invalid_argument("dense_basis must be 0 or in [8, 200], got " + std::to_string(options.dense_basis));
  const Mesh& mesh = prepared.mesh;
  ShapeFeatures out;
  out.parameters = feature_parameters(options);
  out.num_input_vertices = static_cast<int>(prepared.mesh_vertex.size());
  out.num_vertices = mesh.num_vertices();
  out.num_faces = mesh.num_faces();
  out.centroid = prepared.centroid;
  out.scale = prepared.scale;
  out.input_vertex = prepared.input_vertex;
  out.warnings = prepared.report.warnings;
  for (const std::string& repair : prepared.report.repairs) out.warnings.push_back("repaired: " + repair);

  StageTimer timer(out.timings_ms);
  const SparseMatrix L = cotangent_laplacian(mesh);
  const SparseMatrix M = mass_matrix(mesh);
  timer.stage("operators");

  const int basis = out.parameters.dense_basis;  // 0 without dense data
  SpectrumOptions spectrum_options = options.spectrum;
  spectrum_options.num_eigenpairs = std::max(spectrum_options.num_eigenpairs, basis);
  Spectrum spectrum = laplacian_spectrum(L, M, spectrum_options);
  if (basis > 0) {
    out.dense_basis = spectrum.eigenvectors.leftCols(basis).cast<float>();
    out.vertex_mass = M.diagonal().cast<float>();
  }
  const int k = options.spectrum.num_eigenpairs;  // the HKS's pairs, whatever the basis
  spectrum.eigenvalues.conservativeResize(k);
  spectrum.eigenvectors.conservativeResize(Eigen::NoChange, k);
  out.eigenvalues = spectrum.eigenvalues;
  timer.stage("spectrum");
  out.hks_time = options.hks_time_factor / spectrum.eigenvalues[1];
  const Eigen::VectorXd hks = heat_kernel_signature(spectrum, out.hks_time);
  timer.stage("hks");

  // One grounded factorization serves the heat method's Poisson step and the harmonic fields.
  const auto poisson = std::make_shared<const GroundedLaplacian>(L, 0);
  const HeatMethodDistance geodesics(mesh, L, M, poisson);
  timer.stage("factorizations");

  const SparsePoints sparse = sparse_points(mesh, hks, geodesics, options.sampling);
  out.sparse = sparse.vertices;
  out.sparse_radius = sparse.radius;
  out.sparse_distances = sparse.distances;
  out.extreme = sparse.extreme;
  out.sparse_hks.resize(static_cast<Eigen::Index>(out.sparse.size()));
  for (size_t i = 0; i < out.sparse.size(); ++i) out.sparse_hks[static_cast<Eigen::Index>(i)] = hks[out.sparse[i]];
  timer.stage("sparse_points");

  const SpectralEmbedding embedding = jain_zhang_embedding(out.sparse_distances, options.embedding);
  out.embedding = embedding.coordinates;
  out.embedding_eigenvalues = embedding.eigenvalues;
  timer.stage("embedding");

  if (out.num_extreme() >= 4) {
    std::vector<int> sources(out.extreme.size());
    for (int i = 0; i < out.num_extreme(); ++i) sources[i] = out.extreme_vertex(i);
    const HarmonicFields fields(*poisson, sources);
    timer.stage("harmonic_fields");
    const PairGradients gradients(mesh, geodesics.gradient(), fields, options.srd);
    out.tuple_srds = TupleDescriptors(gradients);
    out.sparse_gradients = point_gradients(mesh, gradients, out.sparse);
    timer.stage("srds");
  } else {
    out.warnings.push_back("only " + std::to_string(out.num_extreme()) +
                           " extreme points: SRD needs 4 and cannot decide the embedding's signs");
  }

  if (options.dense_data) out.vertex_sparse_distances = sparse.vertex_distances.cast<float>();
  double total = 0;
  for (const auto& [name, ms] : out.timings_ms) total += ms;
  out.timings_ms["total"] = total;
  return out;
}

}  // namespace srd
