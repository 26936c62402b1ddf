#pragma once
// The checks of a request that need neither the store nor a mesh's features: what ShapeService
// does first with every request, callable alone (tests, fuzz targets). Each throws srd::Error
// naming the field (kInvalidArgument; the limits below are configuration, ServerOptions), and
// returns normally for a request the service goes on with. What needs the store (an id that is
// not stored: kNotFound; stored with other feature parameters: kFailedPrecondition) and the
// decoding of meshes (server/convert.hpp decode_mesh) come after, in ShapeService.

#include <string>

#include "core/consensus_auto.hpp"
#include "core/matcher.hpp"
#include "core/retrieval.hpp"
#include "server/server.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::server {

// The limits of ServerOptions that requests are checked against.
struct ServiceLimits {
  ServiceLimits() : ServiceLimits(ServerOptions{}) {}  // the defaults
  explicit ServiceLimits(const ServerOptions& options)
      : max_vertices(options.max_vertices),
        max_k(options.max_k),
        max_consensus_ids(options.max_consensus_ids),
        max_rerank(options.max_rerank),
        retrieval_vector_size(srd::retrieval_vector_size(feature_parameters(options.features))) {}
  int max_vertices;       // per mesh (kResourceExhausted beyond, when it is decoded)
  int max_k;              // Retrieve k
  int max_consensus_ids;  // Match consensus_ids
  int max_rerank;         // Retrieve rerank_ids, and k of RETRIEVE_STAGE_CANDIDATES
  int retrieval_vector_size;  // of Retrieve expansion_vectors: the server's (core retrieval_vector_size)
};

// Retrieve expansion_vectors at most (the router sends the collection's query_expansion nearest).
inline constexpr int kMaxExpansionVectors = 64;

// consensus_auto without consensus_auto_k: the source's top kConsensusAutoK (8) Retrieve hits,
// core/consensus_auto.hpp (docs/design.md §3, consensus auto).

// A shape id: 1 to 200 bytes, no control character.
void validate_id(const std::string& id);

// A stored shape by a valid id, or an inline mesh (decoded when it is used); `role` names it in
// the message ("source", "query").
void validate_shape_ref(const v1::ShapeRef& ref, const std::string& role);

// Ingest: a valid id and a mesh given.
void validate_ingest(const v1::IngestRequest& request);

// List: page_size not negative.
void validate_list(const v1::ListRequest& request);

// Match: the source and target refs, the matcher options (known enum values), and the
// consensus_ids (at most limits.max_consensus_ids, valid ids, each once, neither the source nor
// the target); consensus_auto without consensus_ids, consensus_auto_k in [0,
// limits.max_consensus_ids] and only with consensus_auto. Returns the matcher options the request carries.
MatchOptions validate_match(const v1::MatchRequest& request, const ServiceLimits& limits);

// Retrieve: k in [1, limits.max_k] (RETRIEVE_STAGE_CANDIDATES: [1, limits.max_rerank]; not read
// by NEIGHBOURS and RERANK), rerank not negative, rerank_distortion_weight (when set) finite and
// not negative, a known chirality and stage, the query ref; expansion_vectors not with
// NEIGHBOURS, at most kMaxExpansionVectors, each of limits.retrieval_vector_size finite values;
// rerank_ids only with RERANK and there 1 to limits.max_rerank valid ids, each once.
void validate_retrieve(const v1::RetrieveRequest& request, const ServiceLimits& limits);

}  // namespace srd::server
