#include "server/convert.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include "core/enum_names.hpp"
#include "core/error.hpp"
#include "core/field_count.hpp"
#include "core/mesh_io.hpp"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/util/message_differencer.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

namespace srd::server {
namespace {

template <class Repeated, class Matrix>
void put_row_major(const Matrix& m, Repeated* out) {
  out->Reserve(static_cast<int>(m.size()));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) out->Add(m(i, j));
}

template <class Matrix, class Repeated>
Matrix get_row_major(const Repeated& values, Eigen::Index rows, Eigen::Index cols, const char* what) {
  if (rows < 0 || cols < 0 || static_cast<Eigen::Index>(values.size()) != rows * cols)
    throw Error(ErrorKind::kInternal, std::string("stored features: ") + what + " has " +
                                          std::to_string(values.size()) + " values, expected " +
                                          std::to_string(rows) + " x " + std::to_string(cols));
  Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index j = 0; j < cols; ++j) m(i, j) = values[static_cast<int>(i * cols + j)];
  return m;
}

template <class Repeated>
Eigen::VectorXd get_vector(const Repeated& values) {
  Eigen::VectorXd v(values.size());
  for (int i = 0; i < values.size(); ++i) v[i] = values[i];
  return v;
}

[[noreturn]] void inconsistent(const std::string& what) {
  throw Error(ErrorKind::kInternal, "stored features: " + what);
}

// The sizes compute_features gives, which the matcher relies on: an extreme point at most once,
// at most 16 of them (TupleDescriptors' limit), the embedding's columns and eigenvalues as its
// parameters say (the sign search enumerates 2^d candidates), and the tuple SRDs exactly of the
// extreme points, with the parameters' bins, when there are 4 or more.
void check_structure(const v1::ShapeFeatures& p) {
  constexpr int kMaxExtreme = 16, kMaxEmbeddingDimensions = 16;
  if (p.num_input_vertices() < 0 || p.num_vertices() < 0 || p.num_faces() < 0)
    inconsistent("negative vertex or face count");
  const int d = p.embedding_dimensions();
  if (d < 0 || d > kMaxEmbeddingDimensions || d != p.parameters().embedding_dimensions())
    inconsistent("embedding_dimensions " + std::to_string(d) + ", the parameters say " +
                 std::to_string(p.parameters().embedding_dimensions()) + " (at most " +
                 std::to_string(kMaxEmbeddingDimensions) + ")");
  if (p.embedding_eigenvalues_size() != d)
    inconsistent(std::to_string(p.embedding_eigenvalues_size()) + " embedding eigenvalues for " +
                 std::to_string(d) + " dimensions");
  const int m = p.extreme_size();
  if (m > kMaxExtreme) inconsistent(std::to_string(m) + " extreme points, at most " + std::to_string(kMaxExtreme));
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < i; ++j)
      if (p.extreme(i) == p.extreme(j)) inconsistent("extreme point " + std::to_string(p.extreme(i)) + " twice");
  const bool tuples = m >= 4;
  if (p.tuple_srd_points() != (tuples ? m : 0) || (tuples && p.tuple_srd_bins() != p.parameters().bins()) ||
      (!tuples && p.tuple_srd_bins() != 0))
    inconsistent("tuple SRDs of " + std::to_string(p.tuple_srd_points()) + " points with " +
                 std::to_string(p.tuple_srd_bins()) + " bins for " + std::to_string(m) + " extreme points");
  if (!tuples && (p.sparse_normals_size() > 0 || p.sparse_gradients_size() > 0))
    inconsistent("sparse gradients without tuple SRDs");
}

// The sparse distance matrix: its strict upper triangle in floats when the matrix is exactly
// symmetric with a zero diagonal (every matrix the pipeline makes), else whole (field 12).
// Lossless at the float precision core holds the distances at.
void put_sparse_distances(const Eigen::MatrixXd& d, v1::ShapeFeatures& out) {
  const Eigen::Index n = d.rows();
  bool symmetric = d.cols() == n;
  for (Eigen::Index i = 0; i < n && symmetric; ++i) {
    symmetric = d(i, i) == 0.0 && !std::signbit(d(i, i));
    for (Eigen::Index j = i + 1; j < n && symmetric; ++j) symmetric = d(i, j) == d(j, i);
  }
  if (!symmetric) {
    put_row_major(d, out.mutable_sparse_distances());
    return;
  }
  auto* upper = out.mutable_sparse_distances_upper_float();
  upper->Reserve(static_cast<int>(n * (n - 1) / 2));
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = i + 1; j < n; ++j) upper->AddAlreadyReserved(static_cast<float>(d(i, j)));
}

// The symmetric matrix of a strict upper triangle (field 25's doubles or 27's floats).
template <class Values>
Eigen::MatrixXd from_upper(const Values& upper, Eigen::Index n, const char* field) {
  if (upper.size() != n * (n - 1) / 2)
    inconsistent(std::string(field) + " of " + std::to_string(upper.size()) + " values for " + std::to_string(n) +
                 " sparse points");
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(n, n);
  int k = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = i + 1; j < n; ++j) d(i, j) = d(j, i) = static_cast<double>(upper[k++]);
  return d;
}

Eigen::MatrixXd get_sparse_distances(const v1::ShapeFeatures& p, Eigen::Index n) {
  const int fields = (p.sparse_distances_size() > 0) + (p.sparse_distances_upper_size() > 0) +
                     (p.sparse_distances_upper_float_size() > 0);
  if (fields > 1) inconsistent("more than one of sparse_distances, sparse_distances_upper, sparse_distances_upper_float");
  if (p.sparse_distances_upper_float_size() > 0)
    return from_upper(p.sparse_distances_upper_float(), n, "sparse_distances_upper_float");
  if (p.sparse_distances_upper_size() > 0)  // schema 3 and 4: doubles, read at float precision
    return at_float_precision(from_upper(p.sparse_distances_upper(), n, "sparse_distances_upper"));
  if (p.sparse_distances_size() == 0) return from_upper(p.sparse_distances_upper_float(), n, "sparse_distances_upper_float");
  return at_float_precision(get_row_major<Eigen::MatrixXd>(p.sparse_distances(), n, n, "sparse_distances"));
}

void check_ids(const std::vector<int>& ids, int bound, const char* what) {
  for (int id : ids)
    if (id < 0 || id >= bound)
      throw Error(ErrorKind::kInternal, std::string("stored features: ") + what + " id " +
                                            std::to_string(id) + " out of range " + std::to_string(bound));
}

// One table per enum pair: core value ↔ proto value, read both ways.
template <class E, class P>
struct ProtoValue {
  E value;
  P proto;
};

constexpr std::array<ProtoValue<MatchMethod, v1::MatchMethod>, 3> kMatchMethodProto = {{
    {MatchMethod::kPaper, v1::MATCH_METHOD_PAPER},
    {MatchMethod::kExhaustive, v1::MATCH_METHOD_EXHAUSTIVE},
    {MatchMethod::kPartial, v1::MATCH_METHOD_PARTIAL},
}};
constexpr std::array<ProtoValue<SrdMetric, v1::SrdMetric>, 3> kSrdMetricProto = {{
    {SrdMetric::kL1, v1::SRD_METRIC_L1},
    {SrdMetric::kL2, v1::SRD_METRIC_L2},
    {SrdMetric::kChiSquared, v1::SRD_METRIC_CHI_SQUARED},
}};
constexpr std::array<ProtoValue<Chirality, v1::Chirality>, 3> kChiralityProto = {{
    {Chirality::kSame, v1::CHIRALITY_SAME},
    {Chirality::kMirror, v1::CHIRALITY_MIRROR},
    {Chirality::kAny, v1::CHIRALITY_ANY},
}};
constexpr std::array<ProtoValue<MeshFormat, v1::MeshFormat>, 3> kMeshFormatProto = {{
    {MeshFormat::kOff, v1::MESH_FORMAT_OFF},
    {MeshFormat::kObj, v1::MESH_FORMAT_OBJ},
    {MeshFormat::kPly, v1::MESH_FORMAT_PLY},
}};
// Every core value has its proto value (the core name tables list every value).
static_assert(kMatchMethodProto.size() == kMatchMethodNames.size());
static_assert(kSrdMetricProto.size() == kSrdMetricNames.size());
static_assert(kChiralityProto.size() == kChiralityNames.size());

template <class E, class P, std::size_t N>
P proto_value(const std::array<ProtoValue<E, P>, N>& table, E value) {
  for (const auto& entry : table)
    if (entry.value == value) return entry.proto;
  throw Error(ErrorKind::kInternal, "a core enum value without a proto value");
}

template <class E, class P, std::size_t N>
std::optional<E> core_value(const std::array<ProtoValue<E, P>, N>& table, P proto) {
  for (const auto& entry : table)
    if (entry.proto == proto) return entry.value;
  return std::nullopt;
}

}  // namespace

// A field added to FeatureParameters must be written and read here (and be in the proto message).
static_assert(field_count<FeatureParameters>() == 16, "FeatureParameters changed: update its proto conversion");

v1::FeatureParameters to_proto(const FeatureParameters& p) {
  v1::FeatureParameters out;
  out.set_bins(p.bins);
  out.set_gradient_threshold(p.gradient_threshold);
  out.set_hks_time_factor(p.hks_time_factor);
  out.set_num_eigenpairs(p.num_eigenpairs);
  out.set_target_sparse_points(p.target_sparse_points);
  out.set_max_extreme_points(p.max_extreme_points);
  out.set_embedding_dimensions(p.embedding_dimensions);
  out.set_soft_bins(p.soft_bins);
  out.set_dense_basis(p.dense_basis);
  out.set_gradient_weight(p.gradient_weight);
  out.set_extreme_neighbours(p.extreme_neighbours);
  out.set_embedding_sigma(p.embedding_sigma);
  out.set_spectrum_shift(p.spectrum_shift);
  out.set_guard_eigenpairs(p.guard_eigenpairs);
  out.set_lanczos_ncv(p.lanczos_ncv);
  out.set_lanczos_tolerance(p.lanczos_tolerance);
  return out;
}

FeatureParameters from_proto(const v1::FeatureParameters& p) {
  // Fields 11-16 came later: a record without them was computed with the options' defaults.
  const FeatureParameters defaults = feature_parameters(FeatureOptions{});
  return {.bins = p.bins(),
          .gradient_threshold = p.gradient_threshold(),
          .hks_time_factor = p.hks_time_factor(),
          .num_eigenpairs = p.num_eigenpairs(),
          .target_sparse_points = p.target_sparse_points(),
          .max_extreme_points = p.max_extreme_points(),
          .embedding_dimensions = p.embedding_dimensions(),
          .soft_bins = p.soft_bins(),
          .dense_basis = p.dense_basis(),
          .gradient_weight = p.gradient_weight(),
          .extreme_neighbours = p.has_extreme_neighbours() ? p.extreme_neighbours() : defaults.extreme_neighbours,
          .embedding_sigma = p.has_embedding_sigma() ? p.embedding_sigma() : defaults.embedding_sigma,
          .spectrum_shift = p.has_spectrum_shift() ? p.spectrum_shift() : defaults.spectrum_shift,
          .guard_eigenpairs = p.has_guard_eigenpairs() ? p.guard_eigenpairs() : defaults.guard_eigenpairs,
          .lanczos_ncv = p.has_lanczos_ncv() ? p.lanczos_ncv() : defaults.lanczos_ncv,
          .lanczos_tolerance = p.has_lanczos_tolerance() ? p.lanczos_tolerance() : defaults.lanczos_tolerance};
}

v1::ShapeFeatures to_proto(const ShapeFeatures& f) {
  v1::ShapeFeatures out;
  *out.mutable_parameters() = to_proto(f.parameters);
  out.set_num_input_vertices(f.num_input_vertices);
  out.set_num_vertices(f.num_vertices);
  out.set_num_faces(f.num_faces);
  for (int i = 0; i < 3; ++i) out.add_centroid(f.centroid[i]);
  out.set_scale(f.scale);
  auto* delta = out.mutable_input_vertex_delta();
  delta->Reserve(static_cast<int>(f.input_vertex.size()));
  for (size_t i = 0; i < f.input_vertex.size(); ++i)
    delta->AddAlreadyReserved(i == 0 ? f.input_vertex[0] : f.input_vertex[i] - f.input_vertex[i - 1]);
  out.mutable_eigenvalues()->Add(f.eigenvalues.data(), f.eigenvalues.data() + f.eigenvalues.size());
  out.set_hks_time(f.hks_time);
  out.mutable_sparse()->Add(f.sparse.begin(), f.sparse.end());
  out.mutable_sparse_hks()->Add(f.sparse_hks.data(), f.sparse_hks.data() + f.sparse_hks.size());
  put_sparse_distances(f.sparse_distances, out);
  out.set_sparse_radius(f.sparse_radius);
  out.mutable_extreme()->Add(f.extreme.begin(), f.extreme.end());
  out.set_embedding_dimensions(static_cast<int>(f.embedding.cols()));
  put_row_major(f.embedding, out.mutable_embedding());
  out.mutable_embedding_eigenvalues()->Add(f.embedding_eigenvalues.data(),
                                           f.embedding_eigenvalues.data() + f.embedding_eigenvalues.size());
  out.set_tuple_srd_points(f.tuple_srds.num_points());
  out.set_tuple_srd_bins(f.tuple_srds.bins());
  const auto& h = f.tuple_srds.histograms();
  out.mutable_tuple_srd_histograms()->Add(h.begin(), h.end());
  put_row_major(f.sparse_gradients.normals, out.mutable_sparse_normals());
  put_row_major(f.sparse_positions, out.mutable_sparse_positions());
  put_row_major(f.sparse_gradients.gradients, out.mutable_sparse_gradients());
  for (const auto& w : f.warnings) out.add_warnings(w);
  for (const auto& [stage, ms] : f.timings_ms) (*out.mutable_timings_ms())[stage] = ms;
  return out;
}

ShapeFeatures from_proto(const v1::ShapeFeatures& p) {
  check_structure(p);
  ShapeFeatures f;
  f.parameters = from_proto(p.parameters());
  f.num_input_vertices = p.num_input_vertices();
  f.num_vertices = p.num_vertices();
  f.num_faces = p.num_faces();
  if (p.centroid_size() != 3) throw Error(ErrorKind::kInternal, "stored features: centroid needs 3 values");
  f.centroid = Eigen::Vector3d(p.centroid(0), p.centroid(1), p.centroid(2));
  f.scale = p.scale();
  f.input_vertex = input_vertices(p);
  if (static_cast<int>(f.input_vertex.size()) != f.num_vertices)
    throw Error(ErrorKind::kInternal, "stored features: input_vertex size differs from num_vertices");
  check_ids(f.input_vertex, f.num_input_vertices, "input vertex");
  f.eigenvalues = get_vector(p.eigenvalues());
  f.hks_time = p.hks_time();
  f.sparse.assign(p.sparse().begin(), p.sparse().end());
  check_ids(f.sparse, f.num_vertices, "sparse point");
  const auto n = static_cast<Eigen::Index>(f.sparse.size());
  f.sparse_hks = get_vector(p.sparse_hks());
  if (f.sparse_hks.size() != n) throw Error(ErrorKind::kInternal, "stored features: sparse_hks size differs");
  f.sparse_distances = get_sparse_distances(p, n);
  f.sparse_radius = p.sparse_radius();
  f.extreme.assign(p.extreme().begin(), p.extreme().end());
  check_ids(f.extreme, static_cast<int>(n), "extreme point");
  f.embedding = get_row_major<Eigen::MatrixXd>(p.embedding(), n, p.embedding_dimensions(), "embedding");
  f.embedding_eigenvalues = get_vector(p.embedding_eigenvalues());
  if (p.tuple_srd_bins() != 0)  // 0: fewer than 4 extreme points, no table
    f.tuple_srds = TupleDescriptors(p.tuple_srd_points(), p.tuple_srd_bins(),
                                    std::vector<float>(p.tuple_srd_histograms().begin(),
                                                       p.tuple_srd_histograms().end()));
  if (p.sparse_normals_size() > 0) {
    const int m = f.tuple_srds.num_points();
    f.sparse_gradients.num_sources = m;
    f.sparse_gradients.normals = get_row_major<Eigen::MatrixXf>(p.sparse_normals(), n, 3, "sparse_normals");
    f.sparse_gradients.gradients =
        get_row_major<Eigen::MatrixXf>(p.sparse_gradients(), n, 3 * (m * (m - 1) / 2), "sparse_gradients");
  }
  if (p.sparse_positions_size() > 0)
    f.sparse_positions = get_row_major<Eigen::MatrixXd>(p.sparse_positions(), n, 3, "sparse_positions");
  f.warnings.assign(p.warnings().begin(), p.warnings().end());
  for (const auto& [stage, ms] : p.timings_ms()) f.timings_ms[stage] = ms;
  return f;
}

std::vector<int> input_vertices(const v1::ShapeFeatures& p) {
  if (p.input_vertex_delta_size() == 0) return {p.input_vertex().begin(), p.input_vertex().end()};
  if (p.input_vertex_size() > 0)
    throw Error(ErrorKind::kInternal, "stored features: both input_vertex and input_vertex_delta");
  std::vector<int> ids(static_cast<size_t>(p.input_vertex_delta_size()));
  int64_t id = 0;
  for (int i = 0; i < p.input_vertex_delta_size(); ++i) {
    id += p.input_vertex_delta(i);
    if (id < 0 || id > std::numeric_limits<int>::max())
      throw Error(ErrorKind::kInternal, "stored features: input_vertex_delta leaves the ids' range");
    ids[static_cast<size_t>(i)] = static_cast<int>(id);
  }
  return ids;
}

bool recode_features(v1::ShapeFeatures& p) {
  v1::ShapeFeatures recoded;
  try {
    recoded = to_proto(from_proto(p));
  } catch (const Error&) {
    return false;
  }
  if (google::protobuf::util::MessageDifferencer::Equals(recoded, p)) return false;
  p = std::move(recoded);
  return true;
}

v1::IndexRecord index_record(const v1::ShapeSummary& summary, const ShapeFeatures& features) {
  v1::IndexRecord out;
  *out.mutable_summary() = summary;
  *out.mutable_parameters() = to_proto(features.parameters);
  const std::vector<float> v = retrieval_vector(features);
  out.mutable_retrieval_vector()->Add(v.begin(), v.end());
  return out;
}

std::vector<float> retrieval_vector_of(const v1::IndexRecord& record) {
  const FeatureParameters parameters = from_proto(record.parameters());
  const int size = retrieval_vector_size(parameters);
  if (record.retrieval_vector_size() != size)
    inconsistent("index record of " + record.summary().id() + ": a retrieval vector of " +
                 std::to_string(record.retrieval_vector_size()) + " floats for " + std::to_string(size));
  return {record.retrieval_vector().begin(), record.retrieval_vector().end()};
}

v1::TriangleMesh to_proto(const Mesh& mesh) {
  v1::TriangleMesh out;
  put_row_major(mesh.vertices, out.mutable_vertices());
  put_row_major(mesh.faces, out.mutable_faces());
  return out;
}

v1::DenseData dense_to_proto(const ShapeFeatures& f, const Mesh& prepared) {
  v1::DenseData out;
  *out.mutable_mesh() = to_proto(prepared);
  // Store schema 4: the sizes say that a dense map can be asked; the distances themselves are
  // recomputed from the mesh (docs/design.md §6.7).
  out.set_rows(static_cast<int>(f.vertex_sparse_distances.rows()));
  out.set_cols(static_cast<int>(f.vertex_sparse_distances.cols()));
  out.set_basis_cols(static_cast<int>(f.dense_basis.cols()));
  put_row_major(f.dense_basis, out.mutable_dense_basis());
  for (Eigen::Index i = 0; i < f.vertex_mass.size(); ++i) out.add_vertex_mass(f.vertex_mass[i]);
  return out;
}

void put_dense_distances(const ShapeFeatures& f, v1::DenseData& dense) {
  dense.clear_vertex_sparse_distances();
  put_row_major(f.vertex_sparse_distances, dense.mutable_vertex_sparse_distances());
}

void attach_dense(const v1::DenseData& dense, ShapeFeatures& f) {
  if (dense.rows() == 0) return;  // computed without dense data
  if (dense.rows() != f.num_vertices || dense.cols() != static_cast<int>(f.sparse.size()))
    throw Error(ErrorKind::kInternal, "stored dense data: " + std::to_string(dense.rows()) + " x " +
                                          std::to_string(dense.cols()) + " does not fit the features");
  if (dense.vertex_sparse_distances_size() > 0)  // written before store schema 4
    f.vertex_sparse_distances =
        get_row_major<Eigen::MatrixXf>(dense.vertex_sparse_distances(), dense.rows(), dense.cols(),
                                       "vertex_sparse_distances");
  if (dense.basis_cols() == 0) return;
  if (dense.vertex_mass_size() != dense.rows())
    throw Error(ErrorKind::kInternal, "stored dense data: " + std::to_string(dense.vertex_mass_size()) +
                                          " vertex masses for " + std::to_string(dense.rows()) + " vertices");
  f.dense_basis = get_row_major<Eigen::MatrixXf>(dense.dense_basis(), dense.rows(), dense.basis_cols(), "dense_basis");
  f.vertex_mass = Eigen::Map<const Eigen::VectorXf>(dense.vertex_mass().data(), dense.vertex_mass_size());
}

Chirality from_proto(v1::Chirality chirality) {
  if (const std::optional<Chirality> c = core_value(kChiralityProto, chirality)) return *c;
  throw invalid_argument("unknown chirality " + std::to_string(static_cast<int>(chirality)));
}

v1::Chirality to_proto(Chirality chirality) { return proto_value(kChiralityProto, chirality); }

MeshFormat from_proto(v1::MeshFormat format, const std::string& name) {
  if (const std::optional<MeshFormat> f = core_value(kMeshFormatProto, format)) return *f;
  throw invalid_argument(name + ": mesh file without a format");
}

v1::MeshFormat to_proto(MeshFormat format) { return proto_value(kMeshFormatProto, format); }

v1::CollectionRerank to_proto(const CollectionRerankOptions& options) {
  v1::CollectionRerank out;
  out.set_method(static_cast<int>(options.method));
  if (options.method != CollectionRerank::kNone) {
    out.set_pool(options.pool);
    out.set_k(options.k);
    out.set_k2(options.k2);
    out.set_lambda(options.lambda);
    out.set_alpha(options.alpha);
  }
  return out;
}

CollectionRerankOptions from_proto(const v1::CollectionRerank& collection) {
  if (collection.method() < static_cast<int>(CollectionRerank::kNone) ||
      collection.method() > static_cast<int>(CollectionRerank::kContextual))
    throw invalid_argument("unknown collection re-rank " + std::to_string(collection.method()));
  CollectionRerankOptions out;
  out.method = static_cast<CollectionRerank>(collection.method());
  out.pool = collection.pool();
  out.k = collection.k();
  out.k2 = collection.k2();
  out.lambda = collection.lambda();
  out.alpha = collection.alpha();
  return out;
}

MatchOptions match_options_from_proto(const v1::MatchRequest& request) {
  MatchOptions options;
  if (request.method() != v1::MATCH_METHOD_DEFAULT) {
    const std::optional<MatchMethod> method = core_value(kMatchMethodProto, request.method());
    if (!method) throw invalid_argument("unknown match method " + std::to_string(static_cast<int>(request.method())));
    options.method = *method;
  }
  options.chirality = from_proto(request.chirality());
  if (request.metric() != v1::SRD_METRIC_DEFAULT) {
    const std::optional<SrdMetric> metric = core_value(kSrdMetricProto, request.metric());
    if (!metric) throw invalid_argument("unknown SRD metric " + std::to_string(static_cast<int>(request.metric())));
    options.metric = *metric;
  }
  options.dense = request.dense();
  options.one_to_one_sparse = request.one_to_one_sparse();
  if (request.has_orient_embedding()) options.orient_embedding = request.orient_embedding();
  if (request.has_zoomout()) options.zoomout = request.zoomout();
  if (request.has_orient_zoomout()) options.orient_zoomout = request.orient_zoomout();
  if (request.has_limb_frame_side()) options.limb_frame_side = request.limb_frame_side();
  if (request.has_limb_frame_extremes()) options.limb_frame_extremes = request.limb_frame_extremes();
  options.jain_zhang = false;  // MatchResponse does not report it (core/matcher.hpp)
  return options;
}

void set_match_options(const MatchOptions& options, v1::MatchRequest& request) {
  request.set_method(proto_value(kMatchMethodProto, options.method));
  request.set_chirality(to_proto(options.chirality));
  request.set_metric(proto_value(kSrdMetricProto, options.metric));
  request.set_dense(options.dense);
  request.set_one_to_one_sparse(options.one_to_one_sparse);
  request.set_orient_embedding(options.orient_embedding);
  request.set_zoomout(options.zoomout);
  request.set_orient_zoomout(options.orient_zoomout);
  request.set_limb_frame_side(options.limb_frame_side);
  request.set_limb_frame_extremes(options.limb_frame_extremes);
}

Mesh decode_mesh(const v1::Mesh& mesh, int max_vertices, const std::string& name) {
  switch (mesh.source_case()) {
    case v1::Mesh::kTriangles: {
      const v1::TriangleMesh& t = mesh.triangles();
      const bool use_float = t.vertices_size() == 0;
      const int values = use_float ? t.vertices_float_size() : t.vertices_size();
      if (values % 3 != 0)
        throw invalid_argument(name + ": " + std::to_string(values) + " vertex coordinates, not a multiple of 3");
      if (t.faces_size() % 3 != 0)
        throw invalid_argument(name + ": " + std::to_string(t.faces_size()) + " face indices, not a multiple of 3");
      const int nv = values / 3, nf = t.faces_size() / 3;
      if (nv > max_vertices)
        throw Error(ErrorKind::kResourceExhausted, name + ": " + std::to_string(nv) +
                                                       " vertices, the server's limit is " + std::to_string(max_vertices));
      Mesh m;
      m.vertices.resize(nv, 3);
      for (int i = 0; i < nv; ++i)
        for (int j = 0; j < 3; ++j) {
          const double x = use_float ? t.vertices_float(3 * i + j) : t.vertices(3 * i + j);
          if (!std::isfinite(x))
            throw invalid_argument(name + ": vertex " + std::to_string(i) + " has a non-finite coordinate");
          m.vertices(i, j) = x;
        }
      m.faces.resize(nf, 3);
      for (int i = 0; i < nf; ++i)
        for (int j = 0; j < 3; ++j) {
          const int v = t.faces(3 * i + j);
          if (v < 0 || v >= nv)
            throw invalid_argument(name + ": face " + std::to_string(i) + " has vertex index " +
                                   std::to_string(v) + ", mesh has " + std::to_string(nv) + " vertices");
          m.faces(i, j) = v;
        }
      return m;
    }
    case v1::Mesh::kFile: {
      const v1::MeshFile& file = mesh.file();
      const MeshFormat format = from_proto(file.format(), name);
      Mesh m = read_mesh_bytes(file.data(), format, file.name().empty() ? name : file.name()).mesh;
      if (m.num_vertices() > max_vertices)
        throw Error(ErrorKind::kResourceExhausted, name + ": " + std::to_string(m.num_vertices()) +
                                                       " vertices, the server's limit is " + std::to_string(max_vertices));
      return m;
    }
    case v1::Mesh::SOURCE_NOT_SET:
      break;
  }
  throw invalid_argument(name + ": no mesh given");
}

std::string canonical_bytes(const google::protobuf::Message& message) {
  std::string out;
  {
    google::protobuf::io::StringOutputStream stream(&out);
    google::protobuf::io::CodedOutputStream coded(&stream);
    coded.SetSerializationDeterministic(true);
    message.SerializeToCodedStream(&coded);
  }
  return out;
}

}  // namespace srd::server
