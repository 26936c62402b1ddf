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
  if (request.k() < 1 || request.k() > limits.max_k)
    throw invalid_argument("k must be in [1, " + std::to_string(limits.max_k) + "], got " + std::to_string(request.k()));
  if (request.rerank() < 0) throw invalid_argument("rerank must not be negative");
  if (request.has_rerank_distortion_weight()) {
    const double w = request.rerank_distortion_weight();
    if (!(w >= 0 && std::isfinite(w))) throw invalid_argument("rerank_distortion_weight must be finite and not negative");
  }
  from_proto(request.chirality());  // kInvalidArgument for an unknown value
  validate_shape_ref(request.query(), "query");
}

}  // namespace srd::server
