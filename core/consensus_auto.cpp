#include "core/consensus_auto.hpp"

#include <algorithm>
#include <numeric>

#include "core/error.hpp"
#include "core/retrieval.hpp"

namespace srd {
namespace {

template <class Id>
std::vector<Id> first_k_without(const std::vector<Id>& ranked, const Id& target, int k) {
  if (k < 1) throw invalid_argument("consensus auto: k must be at least 1, got " + std::to_string(k));
  std::vector<Id> out;
  for (const Id& id : ranked) {
    if (static_cast<int>(out.size()) == k) break;
    if (id != target) out.push_back(id);
  }
  return out;
}

}  // namespace

std::vector<double> query_expanded_distances(const std::vector<double>& distances,
                                             const std::vector<const std::vector<float>*>& vectors, int expansion) {
  if (distances.size() != vectors.size())
    throw invalid_argument("query_expanded_distances: " + std::to_string(distances.size()) + " distances for " +
                           std::to_string(vectors.size()) + " vectors");
  const int n = static_cast<int>(distances.size());
  const int expand = std::min(expansion, n);
  if (expand <= 0) return distances;
  std::vector<int> nearest(n);
  std::iota(nearest.begin(), nearest.end(), 0);
  std::partial_sort(nearest.begin(), nearest.begin() + expand, nearest.end(), [&](int a, int b) {
    return distances[a] != distances[b] ? distances[a] < distances[b] : a < b;
  });
  std::vector<std::vector<double>> neighbours(expand, std::vector<double>(n));
  for (int m = 0; m < expand; ++m)
    for (int x = 0; x < n; ++x)
      neighbours[m][x] = nearest[m] == x ? 0 : retrieval_distance(*vectors[nearest[m]], *vectors[x]);
  return expanded_distances(distances, neighbours);
}

std::vector<int> retrieval_order(const std::vector<float>& query, const std::vector<const std::vector<float>*>& collection,
                                 int query_expansion) {
  RetrievalOptions options;
  options.collection = {};
  options.query_expansion = query_expansion;
  return retrieval_order(query, collection, options);
}

std::vector<int> retrieval_order(const std::vector<float>& query, const std::vector<const std::vector<float>*>& collection,
                                 const RetrievalOptions& options) {
  std::vector<double> distances;
  for (const std::vector<float>* x : collection) distances.push_back(retrieval_distance(query, *x));
  const std::vector<double> ranked = options.collection.method != CollectionRerank::kNone
                                         ? collection_reranked_distances(distances, collection, options.collection)
                                         : query_expanded_distances(distances, collection, options.query_expansion);
  std::vector<int> order(collection.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return ranked[a] < ranked[b]; });
  return order;
}

std::vector<std::string> consensus_auto_collection(const std::vector<std::string>& ranked, const std::string& target,
                                                   int k) {
  return first_k_without(ranked, target, k);
}

std::vector<int> consensus_auto_collection(const std::vector<int>& ranked, int target, int k) {
  return first_k_without(ranked, target, k);
}

}  // namespace srd
