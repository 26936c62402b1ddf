#include "client/eval/retrieval.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.hpp"

namespace srd::eval {

RetrievalScores retrieval_scores(const std::vector<int>& ranking, const std::vector<int>& classes, int query) {
  const int n = static_cast<int>(classes.size());
  if (query < 0 || query >= n) throw invalid_argument("retrieval_scores: query " + std::to_string(query) + " out of range");
  if (static_cast<int>(ranking.size()) != n - 1)
    throw invalid_argument("retrieval_scores: the ranking holds " + std::to_string(ranking.size()) + " shapes, not " +
                           std::to_string(n - 1));
  std::vector<char> seen(n, 0);
  seen[query] = 1;
  for (int r : ranking) {
    if (r < 0 || r >= n || seen[r]) throw invalid_argument("retrieval_scores: the ranking repeats or leaves out a shape");
    seen[r] = 1;
  }
  const int relevant = static_cast<int>(std::count(classes.begin(), classes.end(), classes[query])) - 1;
  if (relevant < 1) throw invalid_argument("retrieval_scores: the query's class has no other shape");
  RetrievalScores s;
  auto hits_in = [&](int top) {
    int h = 0;
    for (int i = 0; i < std::min(top, n - 1); ++i) h += classes[ranking[i]] == classes[query];
    return h;
  };
  s.nn = classes[ranking[0]] == classes[query];
  s.first_tier = static_cast<double>(hits_in(relevant)) / relevant;
  s.second_tier = static_cast<double>(hits_in(2 * relevant)) / relevant;
  const int e_hits = hits_in(32);
  if (e_hits > 0) {
    const double p = e_hits / 32.0, r = static_cast<double>(e_hits) / relevant;
    s.e_measure = 2 / (1 / p + 1 / r);
  }
  double dcg = 0, ideal = 0;
  for (int i = 0; i < n - 1; ++i) {
    const double discount = i == 0 ? 1 : 1 / std::log2(i + 1.0);
    if (classes[ranking[i]] == classes[query]) dcg += discount;
    if (i < relevant) ideal += discount;
  }
  s.dcg = dcg / ideal;
  int found = 0;
  for (int i = 0; i < n - 1 && found < relevant; ++i)
    if (classes[ranking[i]] == classes[query]) s.precision.push_back(static_cast<double>(++found) / (i + 1));
  return s;
}

RetrievalSummary summarise(const std::vector<RetrievalScores>& scores) {
  RetrievalSummary m;
  m.queries = static_cast<int>(scores.size());
  m.recall.resize(kPrecisionRecallPoints);
  m.precision.assign(kPrecisionRecallPoints, 0.0);
  for (int j = 0; j < kPrecisionRecallPoints; ++j) m.recall[j] = (j + 1.0) / kPrecisionRecallPoints;
  if (scores.empty()) return m;
  for (const RetrievalScores& s : scores) {
    m.nn += s.nn, m.first_tier += s.first_tier, m.second_tier += s.second_tier, m.e_measure += s.e_measure,
        m.dcg += s.dcg;
    const int r = static_cast<int>(s.precision.size());
    for (int j = 0; j < kPrecisionRecallPoints; ++j) {
      // interpolated: the best precision at a recall ≥ recall[j]
      double best = 0;
      for (int i = r - 1; i >= 0 && (i + 1.0) / r >= m.recall[j] - 1e-12; --i) best = std::max(best, s.precision[i]);
      m.precision[j] += best;
    }
  }
  const double q = m.queries;
  m.nn /= q, m.first_tier /= q, m.second_tier /= q, m.e_measure /= q, m.dcg /= q;
  for (double& p : m.precision) p /= q;
  return m;
}

}  // namespace srd::eval
