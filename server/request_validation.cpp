#include "server/request_validation.hpp"

#include <cmath>
#include <set>

#include "core/error.hpp"
#include "server/convert.hpp"

namespace srd::server {

void validate_id(const std::string& id) {
  if (id.empty() || id.size() > 200) throw invalid_argument("a shape id has 1 to 200 bytes");
  for (unsigned char c : id)
    if (c < 0x20 || c == 0x7f) throw invalid_argument("shape id '" + id + "' has a control character");
}

void validate_shape_ref(const v1::ShapeRef& ref, const std::string& role) {
  if (ref.has_mesh() || ref.has_features()) return;  // inline: checked when resolved
  if (ref.ref_case() != v1::ShapeRef::kId) throw invalid_argument("no " + role + " given");
  validate_id(ref.id());
}

void validate_ingest(const v1::IngestRequest& request) {
  validate_id(request.id());
  if (request.mesh().source_case() == v1::Mesh::SOURCE_NOT_SET) throw invalid_argument(request.id() + ": no mesh given");
}

void validate_list(const v1::ListRequest& request) {
  if (request.page_size() < 0) throw invalid_argument("page_size must not be negative");
}

MatchOptions validate_match(const v1::MatchRequest& request, const ServiceLimits& limits) {
  validate_shape_ref(request.source(), "source");
  validate_shape_ref(request.target(), "target");
  MatchOptions options = match_options_from_proto(request);
  options.validate();  // a bad limb_frame_side or limb_frame_extremes is refused before any read
  if (request.consensus_ids_size() > limits.max_consensus_ids)
    throw invalid_argument("at most " + std::to_string(limits.max_consensus_ids) + " consensus_ids, got " +
                           std::to_string(request.consensus_ids_size()));
  std::set<std::string> seen;
  for (const std::string& id : request.consensus_ids()) {
    if ((request.source().has_id() && id == request.source().id()) ||
        (request.target().has_id() && id == request.target().id()))
      throw invalid_argument("consensus_ids must not name the source or the target ('" + id + "')");
    if (!seen.insert(id).second) throw invalid_argument("consensus_ids names '" + id + "' twice");
    validate_id(id);
  }
  if (request.consensus_auto() && request.consensus_ids_size() > 0)
    throw invalid_argument("consensus_auto takes its collection from Retrieve: give no consensus_ids with it");
  if (request.consensus_auto_k() != 0 && !request.consensus_auto())
    throw invalid_argument("consensus_auto_k without consensus_auto");
  if (request.consensus_auto_k() < 0 || request.consensus_auto_k() > limits.max_consensus_ids)
    throw invalid_argument("consensus_auto_k must be in [0, " + std::to_string(limits.max_consensus_ids) + "], got " +
                           std::to_string(request.consensus_auto_k()));
  return options;
}

void validate_retrieve(const v1::RetrieveRequest& request, const ServiceLimits& limits) {
  const v1::RetrieveStage stage = request.stage();
  if (!v1::RetrieveStage_IsValid(stage)) throw invalid_argument("unknown Retrieve stage " + std::to_string(stage));
  const std::string stage_name = v1::RetrieveStage_Name(stage);
  if (stage == v1::RETRIEVE_STAGE_CANDIDATES) {
    if (request.k() < 1 || request.k() > limits.max_rerank)
      throw invalid_argument("k must be in [1, " + std::to_string(limits.max_rerank) + "] (max_rerank) with " +
                             stage_name + ", got " + std::to_string(request.k()));
  } else if (stage == v1::RETRIEVE_STAGE_FULL && (request.k() < 1 || request.k() > limits.max_k)) {
    throw invalid_argument("k must be in [1, " + std::to_string(limits.max_k) + "], got " + std::to_string(request.k()));
  }
  if (stage == v1::RETRIEVE_STAGE_NEIGHBOURS && request.expansion_vectors_size() > 0)
    throw invalid_argument("expansion_vectors are not read with RETRIEVE_STAGE_NEIGHBOURS (it finds them)");
  if (request.expansion_vectors_size() > kMaxExpansionVectors)
    throw invalid_argument("at most " + std::to_string(kMaxExpansionVectors) + " expansion_vectors, got " +
                           std::to_string(request.expansion_vectors_size()));
  for (int i = 0; i < request.expansion_vectors_size(); ++i) {
    const auto& values = request.expansion_vectors(i).values();
    if (values.size() != limits.retrieval_vector_size)
      throw invalid_argument("expansion_vectors[" + std::to_string(i) + "] has " + std::to_string(values.size()) +
                             " values, the server's retrieval vectors " + std::to_string(limits.retrieval_vector_size));
    for (float v : values)
      if (!std::isfinite(v)) throw invalid_argument("expansion_vectors[" + std::to_string(i) + "] has a value that is not finite");
  }
  if (stage != v1::RETRIEVE_STAGE_RERANK && request.rerank_ids_size() > 0)
    throw invalid_argument("rerank_ids are read only with RETRIEVE_STAGE_RERANK, not " + stage_name);
  if (stage != v1::RETRIEVE_STAGE_RERANK && request.rerank_distances_size() > 0)
    throw invalid_argument("rerank_distances are read only with RETRIEVE_STAGE_RERANK, not " + stage_name);
  if (request.rerank_distances_size() > 0 && request.rerank_distances_size() != request.rerank_ids_size())
    throw invalid_argument("rerank_distances must give one distance per rerank_ids, got " +
                           std::to_string(request.rerank_distances_size()) + " for " +
                           std::to_string(request.rerank_ids_size()));
  for (double d : request.rerank_distances())
    if (!std::isfinite(d)) throw invalid_argument("rerank_distances has a value that is not finite");
  if (stage == v1::RETRIEVE_STAGE_RERANK) {
    if (request.rerank_ids_size() < 1 || request.rerank_ids_size() > limits.max_rerank)
      throw invalid_argument("RETRIEVE_STAGE_RERANK needs 1 to " + std::to_string(limits.max_rerank) +
                             " rerank_ids (max_rerank), got " + std::to_string(request.rerank_ids_size()));
    std::set<std::string> seen;
    for (const std::string& id : request.rerank_ids()) {
      validate_id(id);
      if (!seen.insert(id).second) throw invalid_argument("rerank_ids names '" + id + "' twice");
    }
  }
  if (!request.exclude_id().empty()) {
    if (!request.query().has_features())
      throw invalid_argument("exclude_id is read only with a query given as features (a stored id is left out by itself)");
    validate_id(request.exclude_id());
  }
  if (request.rerank() < 0) throw invalid_argument("rerank must not be negative");
  if (request.has_rerank_distortion_weight()) {
    const double w = request.rerank_distortion_weight();
    if (!(w >= 0 && std::isfinite(w))) throw invalid_argument("rerank_distortion_weight must be finite and not negative");
  }
  from_proto(request.chirality());  // kInvalidArgument for an unknown value
  validate_shape_ref(request.query(), "query");
}

}  // namespace srd::server
