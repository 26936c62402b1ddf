#pragma once
// The retrieval benchmark's scores (docs/retrieval.md): for each query a ranking of the rest of the
// collection, scored by the Princeton Shape Benchmark's definitions (Shilane et al. 2004) against
// the query's class — nearest neighbour, first and second tier, E-measure (top 32), discounted
// cumulative gain — and the precision-recall curve; and which classes the first answers come from
// (the confusion table). srd eval retrieval (client/eval_retrieval.cpp) ranks with
// core/retrieval.hpp.

#include <vector>

namespace srd::eval {

// One query's scores. `ranking`: the collection's positions, best first, the query left out;
// `classes[i]`: the class of position i; `query`: the query's position.
struct RetrievalScores {
  double nn = 0, first_tier = 0, second_tier = 0, e_measure = 0, dcg = 0;
  std::vector<double> precision;  // at recall 1/R, 2/R, …, 1 (R: the query's class size − 1)
};
// Throws kInvalidArgument when the ranking does not hold every other position exactly once, or
// the query's class has no other member.
RetrievalScores retrieval_scores(const std::vector<int>& ranking, const std::vector<int>& classes, int query);

// The mean of several queries' scores (precision: the mean curve over kPrecisionRecallPoints
// recall levels, interpolated: the best precision at any recall at least as large).
inline constexpr int kPrecisionRecallPoints = 20;
struct RetrievalSummary {
  int queries = 0;
  double nn = 0, first_tier = 0, second_tier = 0, e_measure = 0, dcg = 0;
  std::vector<double> recall, precision;
};
RetrievalSummary summarise(const std::vector<RetrievalScores>& scores);

}  // namespace srd::eval
