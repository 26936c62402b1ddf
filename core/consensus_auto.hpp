#pragma once
// Consensus without class labels (docs/design.md §3, consensus auto): the consensus collection of
// a match s → t is s's own top k retrieval hits, the target left out. srd-server's Match
// (consensus_auto, server/shape_service.cpp) and `srd eval correspondence` (+auto) both take the
// order and the selection from here, so the evaluation ranks as Retrieve does.
//
// The order is Retrieve's with chirality any at the default rerank weight 0 (core/retrieval.hpp,
// RetrievalOptions): the collection re-ranked retrieval distance (or, without a re-rank, the
// expanded one) alone, the matches deciding only handedness, which chirality any does not use.
#include <string>
#include <vector>

namespace srd {

struct RetrievalOptions;

// The consensus collection's default size (the Match RPC's consensus_auto without
// consensus_auto_k, `srd match --through auto`, the evaluation's --auto-k).
inline constexpr int kConsensusAutoK = 8;

// Retrieve's query expansion over a collection: `distances[x]` is the query's retrieval distance
// to candidate x and `vectors[x]` its retrieval vector; the query's `expansion` nearest candidates
// (by distance, ties to the lower position) vote, expanded_distances. expansion ≤ 0 or an empty
// collection: the distances unchanged; more than the collection: all of it. kInvalidArgument when
// the sizes differ.
std::vector<double> query_expanded_distances(const std::vector<double>& distances,
                                             const std::vector<const std::vector<float>*>& vectors, int expansion);

// Retrieve's order of a collection for `query` (retrieval vectors, retrieval_distance): the
// positions of `collection` by expanded distance, ties to the lower position.
std::vector<int> retrieval_order(const std::vector<float>& query, const std::vector<const std::vector<float>*>& collection,
                                 int query_expansion);
// Retrieve's order with `options`: by collection_reranked_distances with options.collection's
// method, else by the expanded distance (options.query_expansion); ties to the lower position.
std::vector<int> retrieval_order(const std::vector<float>& query, const std::vector<const std::vector<float>*>& collection,
                                 const RetrievalOptions& options);

// The first k of `ranked` (best first) other than `target`: consensus auto's collection.
// kInvalidArgument for k < 1.
std::vector<std::string> consensus_auto_collection(const std::vector<std::string>& ranked, const std::string& target, int k);
std::vector<int> consensus_auto_collection(const std::vector<int>& ranked, int target, int k);

}  // namespace srd
