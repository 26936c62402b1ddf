#pragma once
// The one place where core values and srd.v1 messages are converted (docs/design.md §6: ShapeFeatures is
// stored as a proto message). Matrices travel row-major. Decoding checks every size and throws
// srd::Error (kInvalidArgument for what a client sent, kInternal for a stored record that is
// inconsistent).

#include <string>

#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/retrieval.hpp"
#include "core/mesh.hpp"
#include "core/mesh_io.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::server {

// Fields a record written before they existed lacks (extreme_neighbours ... lanczos_tolerance)
// read as the options' defaults, which is what such a record was computed with.
v1::FeatureParameters to_proto(const FeatureParameters& parameters);
FeatureParameters from_proto(const v1::FeatureParameters& parameters);

// Everything but the dense data (vertex_sparse_distances), which goes to DenseData, in store
// schema 5's encodings (docs/design.md §6.12): the sparse distances as their strict upper triangle
// in floats (sparse_distances_upper_float) when the matrix is exactly symmetric with a zero
// diagonal, else whole (field 12); the input vertex ids delta-coded (input_vertex_delta).
// from_proto reads these and every older encoding (fields 7, 12, 25), the distances always at float
// precision (core at_float_precision), so that a record of any schema reads as today's features.
v1::ShapeFeatures to_proto(const ShapeFeatures& features);
ShapeFeatures from_proto(const v1::ShapeFeatures& features);
// A record's prepared → input vertex ids, from whichever field holds them (kInternal when both do).
std::vector<int> input_vertices(const v1::ShapeFeatures& features);
// A record of an older schema re-encoded in place as to_proto(from_proto(record)) writes it (what
// it reads as does not change); false when it already is, or does not decode (it is left as it
// is, and reads as the error it is). The store's migration to schema 5.
bool recode_features(v1::ShapeFeatures& features);

// A stored shape's index record: its summary, its features' parameters and their retrieval
// vector (core/retrieval.hpp). retrieval_vector_of reads the vector back (kInternal when its size
// is not its parameters').
v1::IndexRecord index_record(const v1::ShapeSummary& summary, const ShapeFeatures& features);
std::vector<float> retrieval_vector_of(const v1::IndexRecord& record);

v1::TriangleMesh to_proto(const Mesh& mesh);
// The meshes family's value (store schema 4, docs/design.md §6.7): the prepared mesh, the dense
// distances' sizes (rows = V, cols = n; 0 without dense data) but not the distances, which are
// recomputed from the mesh (server/dense_distances.hpp), and the ZoomOut basis when kept.
v1::DenseData dense_to_proto(const ShapeFeatures& features, const Mesh& prepared);
// Adds the distances themselves to a DenseData (the layout before store schema 4): for files that
// cache features (srd eval chirality --features-cache) and tests that write older stores.
void put_dense_distances(const ShapeFeatures& features, v1::DenseData& dense);
// Sets features.vertex_sparse_distances from `dense` when it holds them (written before schema 4)
// and the ZoomOut basis, sizes checked against the features (kInternal). A schema-4 value leaves
// the distances empty: DenseDistances::attach recomputes them.
void attach_dense(const v1::DenseData& dense, ShapeFeatures& features);

// Enums from one table each (convert.cpp). kInvalidArgument for an unknown or unset proto value.
Chirality from_proto(v1::Chirality chirality);
v1::Chirality to_proto(Chirality chirality);
MeshFormat from_proto(v1::MeshFormat format, const std::string& name);  // name: for the error message
v1::MeshFormat to_proto(MeshFormat format);

// A server's collection re-rank (docs/design.md §6.10) as its NEIGHBOURS reply states it to
// srd-router: kNone leaves the other fields unset. from_proto: kInvalidArgument for an unknown
// method.
v1::CollectionRerank to_proto(const CollectionRerankOptions& options);
CollectionRerankOptions from_proto(const v1::CollectionRerank& collection);

// The matcher options a MatchRequest carries; fields left unset keep MatchOptions' defaults.
// kInvalidArgument for an unknown enum value. set_match_options writes every field it maps (the
// method, chirality, metric, sparse rule, dense flag and the three refinements), so that
// from_proto(set_match_options(o)) gives back o in those fields.
MatchOptions match_options_from_proto(const v1::MatchRequest& request);
void set_match_options(const MatchOptions& options, v1::MatchRequest& request);

// A client's mesh: arrays or file bytes. kInvalidArgument for malformed input,
// kResourceExhausted past `max_vertices`.
Mesh decode_mesh(const v1::Mesh& mesh, int max_vertices, const std::string& name);

// A message's bytes with deterministic serialization (map entries in key order, e.g. the
// features' timings_ms), so that equal messages give equal bytes: how Export/Import and
// `srd rebalance` compare records.
std::string canonical_bytes(const google::protobuf::Message& message);

}  // namespace srd::server
