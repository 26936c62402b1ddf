#include "core/features.hpp"

#include <algorithm>
#include <chrono>
#include <memory>
#include <optional>

#include <tbb/parallel_invoke.h>

#include "core/error.hpp"
#include "core/field_count.hpp"
#include "core/cholesky.hpp"
#include "core/geodesic.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/harmonic.hpp"
#include "core/laplacian.hpp"
#include "core/stopwatch.hpp"

namespace srd {

// Every options struct a feature depends on, with the number of fields feature_parameters() reads
// from it (FeatureParameters says which it leaves out and why). A new option fails here until it
// is added to FeatureParameters (and its proto message) or to the list of fields left out.
static_assert(field_count<SpectrumOptions>() == 6, "SpectrumOptions changed: update FeatureParameters");
static_assert(field_count<SamplingOptions>() == 3, "SamplingOptions changed: update FeatureParameters");
static_assert(field_count<EmbeddingOptions>() == 2, "EmbeddingOptions changed: update FeatureParameters");
static_assert(field_count<SrdOptions>() == 4, "SrdOptions changed: update FeatureParameters");
static_assert(field_count<FeatureOptions>() == 7, "FeatureOptions changed: update FeatureParameters");
static_assert(field_count<FeatureParameters>() == 16, "FeatureParameters changed: update feature_parameters()");

FeatureParameters feature_parameters(const FeatureOptions& o) {
  return {.bins = o.srd.bins,
          .gradient_threshold = o.srd.gradient_threshold,
          .hks_time_factor = o.hks_time_factor,
          .num_eigenpairs = o.spectrum.num_eigenpairs,
          .target_sparse_points = o.sampling.target_sparse_points,
          .max_extreme_points = o.sampling.max_extreme_points,
          .embedding_dimensions = o.embedding.dimensions,
          .soft_bins = o.srd.soft_bins,
          .dense_basis = o.dense_data ? o.dense_basis : 0,
          .gradient_weight = o.srd.gradient_weight,
          .extreme_neighbours = o.sampling.extreme_neighbours,
          .embedding_sigma = o.embedding.sigma,
          .spectrum_shift = o.spectrum.shift,
          .guard_eigenpairs = o.spectrum.guard_eigenpairs,
          .lanczos_ncv = o.spectrum.ncv,
          .lanczos_tolerance = o.spectrum.tolerance};
}

namespace {

// The pipeline's geodesics, one construction for compute_features and vertex_sparse_distances:
// the heat step's M + tL numerically factorized over L's analysis, the Poisson step on the
// grounded factor of L (which the harmonic fields share, docs/design.md §2), t_factor 1.
struct PipelineGeodesics {
  std::shared_ptr<const GroundedLaplacian> poisson;
  std::optional<HeatMethodDistance> heat;
};
void build_geodesics(const Mesh& mesh, const SparseMatrix& L, const SparseMatrix& M,
                     const CholeskyAnalysis& analysis, PipelineGeodesics& out) {
  out.poisson = std::make_shared<const GroundedLaplacian>(L, 0);
  out.heat.emplace(mesh, L, M, out.poisson, 1.0, &analysis);
}

// The dense data kept from the vertex distances of the sparse points' solve (float: the dense
// map compares them, nothing sums them).
Eigen::MatrixXf dense_distances(const Eigen::MatrixXd& vertex_distances) { return vertex_distances.cast<float>(); }

}  // namespace

Eigen::MatrixXf vertex_sparse_distances(const Mesh& mesh, const std::vector<int>& sparse) {
  if (mesh.num_vertices() == 0) throw invalid_argument("vertex_sparse_distances: empty mesh");
  const SparseMatrix L = cotangent_laplacian(mesh);
  const SparseMatrix M = mass_matrix(mesh);
  const CholeskyAnalysis analysis(L);
  PipelineGeodesics geodesics;
  build_geodesics(mesh, L, M, analysis, geodesics);
  // HeatMethodDistance::distances checks the ids; sparse_points solved for the same ids in the
  // same order, and the blocks of the solve are fixed by the column count alone.
  return dense_distances(geodesics.heat->distances(sparse));
}

std::vector<std::pair<int, int>> input_vertex_pairs(const ShapeFeatures& source, const ShapeFeatures& target,
                                                    const std::vector<std::pair<int, int>>& pairs) {
  std::vector<std::pair<int, int>> out;
  out.reserve(pairs.size());
  for (const auto& [s, t] : pairs) out.emplace_back(source.input_vertex.at(s), target.input_vertex.at(t));
  return out;
}

std::vector<int> input_vertex_dense_map(const ShapeFeatures& source, const ShapeFeatures& target,
                                        const std::vector<int>& dense) {
  std::vector<int> out(source.num_input_vertices, -1);
  for (size_t v = 0; v < dense.size(); ++v) out[source.input_vertex.at(v)] = target.input_vertex.at(dense[v]);
  return out;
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

  const Clock::time_point start = Clock::now();
  StageTimer timer(out.timings_ms);
  const SparseMatrix L = cotangent_laplacian(mesh);
  const SparseMatrix M = mass_matrix(mesh);
  timer.stage("operators");
  // One symbolic analysis of L's pattern serves the spectrum's L − σM and the heat method's
  // M + tL (core/cholesky.hpp; docs/design.md §6, "One analysis").
  const CholeskyAnalysis analysis(L);
  timer.stage("analysis");

  // The spectrum and HKS on one side, the two factorizations of the geodesics on the other: they
  // are independent, and TBB runs them on two threads when it has them (docs/speed.md). Their
  // timings are each branch's own; with two threads they overlap, and "total" is the wall clock.
  const int basis = out.parameters.dense_basis;  // 0 without dense data
  Eigen::VectorXd hks;
  PipelineGeodesics geodesics;
  double spectrum_ms = 0, hks_ms = 0, factorizations_ms = 0;
  tbb::parallel_invoke(
      [&] {
        Clock::time_point t0 = Clock::now();
        SpectrumOptions spectrum_options = options.spectrum;
        spectrum_options.num_eigenpairs = std::max(spectrum_options.num_eigenpairs, basis);
        Spectrum spectrum = laplacian_spectrum(L, M, spectrum_options, &analysis);
        if (basis > 0) {
          out.dense_basis = spectrum.eigenvectors.leftCols(basis).cast<float>();
          out.vertex_mass = M.diagonal().cast<float>();
        }
        const int k = options.spectrum.num_eigenpairs;  // the HKS's pairs, whatever the basis
        spectrum.eigenvalues.conservativeResize(k);
        spectrum.eigenvectors.conservativeResize(Eigen::NoChange, k);
        out.eigenvalues = spectrum.eigenvalues;
        spectrum_ms = ms_since(t0);
        t0 = Clock::now();
        out.hks_time = options.hks_time_factor / spectrum.eigenvalues[1];
        hks = heat_kernel_signature(spectrum, out.hks_time);
        hks_ms = ms_since(t0);
      },
      [&] {
        const Clock::time_point t0 = Clock::now();
        // One grounded factorization serves the heat method's Poisson step and the harmonic fields.
        build_geodesics(mesh, L, M, analysis, geodesics);
        factorizations_ms = ms_since(t0);
      });
  out.timings_ms["spectrum"] = spectrum_ms;
  out.timings_ms["hks"] = hks_ms;
  out.timings_ms["factorizations"] = factorizations_ms;
  timer.stage("spectrum_and_factorizations");

  const SparsePoints sparse = sparse_points(mesh, hks, *geodesics.heat, options.sampling);
  out.sparse = sparse.vertices;
  out.sparse_radius = sparse.radius;
  out.sparse_distances = sparse.distances;
  out.extreme = sparse.extreme;
  out.sparse_hks = hks(out.sparse);
  out.sparse_positions = mesh.vertices(out.sparse, Eigen::all);
  timer.stage("sparse_points");

  const SpectralEmbedding embedding = jain_zhang_embedding(out.sparse_distances, options.embedding);
  out.embedding = embedding.coordinates;
  out.embedding_eigenvalues = embedding.eigenvalues;
  out.sparse_distances = at_float_precision(out.sparse_distances);  // what the store holds exactly
  timer.stage("embedding");

  if (out.num_extreme() >= 4) {
    std::vector<int> sources(out.extreme.size());
    for (int i = 0; i < out.num_extreme(); ++i) sources[i] = out.extreme_vertex(i);
    const HarmonicFields fields(*geodesics.poisson, sources);
    timer.stage("harmonic_fields");
    const PairGradients gradients(mesh, geodesics.heat->gradient(), fields, options.srd);
    out.tuple_srds = TupleDescriptors(gradients);
    out.sparse_gradients = point_gradients(mesh, gradients, out.sparse);
    timer.stage("srds");
  } else {
    out.warnings.push_back("only " + std::to_string(out.num_extreme()) +
                           " extreme points: SRD needs 4 and cannot decide the embedding's signs");
  }

  if (options.dense_data) out.vertex_sparse_distances = dense_distances(sparse.vertex_distances);
  out.timings_ms["total"] = ms_since(start);
  return out;
}

}  // namespace srd
