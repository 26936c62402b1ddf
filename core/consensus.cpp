#include "core/consensus.hpp"

#include <algorithm>
#include <string>

#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd {

std::vector<int> compose_assignments(const std::vector<int>& first, const std::vector<int>& second) {
  std::vector<int> out(first.size(), -1);
  for (size_t i = 0; i < first.size(); ++i) {
    if (first[i] < 0) continue;
    if (first[i] >= static_cast<int>(second.size()))
      throw invalid_argument("compose_assignments: extreme " + std::to_string(first[i]) + " beyond the " +
                             std::to_string(second.size()) + " of the shape between");
    out[i] = second[first[i]];
  }
  return out;
}

int assignment_agreement(const std::vector<int>& a, const std::vector<int>& b) {
  int n = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) n += a[i] >= 0 && a[i] == b[i];
  return n;
}

ConsensusResult consensus_assignment(const std::vector<int>& direct, const std::vector<std::vector<int>>& compositions,
                                     const ConsensusOptions& options) {
  for (size_t x = 0; x < compositions.size(); ++x)
    if (compositions[x].size() != direct.size())
      throw invalid_argument("consensus_assignment: composition " + std::to_string(x) + " has " +
                             std::to_string(compositions[x].size()) + " source extremes, the direct assignment " +
                             std::to_string(direct.size()));
  auto support = [&](const std::vector<int>& candidate) {
    int s = assignment_agreement(candidate, direct);
    for (const auto& c : compositions) s += assignment_agreement(candidate, c);
    return s;
  };
  ConsensusResult out{direct, -1, support(direct), 0};
  out.direct_support = out.support;
  int best = -1, best_support = out.support;
  for (size_t x = 0; x < compositions.size(); ++x) {
    const auto assigned = std::count_if(compositions[x].begin(), compositions[x].end(), [](int t) { return t >= 0; });
    if (assigned < options.min_assigned) continue;
    const int s = support(compositions[x]);
    if (s > best_support) best = static_cast<int>(x), best_support = s;
  }
  out.support = best_support;
  if (best >= 0 && best_support >= options.margin * out.direct_support) {
    out.assignment = compositions[best];
    out.through = best;
  }
  return out;
}

MatchResult match_as_decided(const Matcher& matcher, const ShapeFeatures& source, const ShapeFeatures& target,
                             const ConsensusResult& consensus) {
  return consensus.through < 0 ? matcher.match(source, target) : matcher.match(source, target, consensus.assignment);
}

ConsensusMatch consensus_match(const ShapeFeatures& source, const ShapeFeatures& target,
                               const std::vector<const ShapeFeatures*>& through, const MatchOptions& options,
                               const ConsensusOptions& consensus) {
  MatchOptions pairwise = options;
  pairwise.dense = false;
  const Matcher matcher(pairwise);
  const int n = static_cast<int>(through.size());
  std::vector<std::vector<int>> first(n), second(n);
  std::vector<int> direct;
  tbb::parallel_for(-1, 2 * n, [&](int i) {
    if (i < 0) direct = matcher.match(source, target).extreme_assignment;
    else if (i < n) first[i] = matcher.match(source, *through[i]).extreme_assignment;
    else second[i - n] = matcher.match(*through[i - n], target).extreme_assignment;
  });
  std::vector<std::vector<int>> compositions(n);
  for (int x = 0; x < n; ++x) compositions[x] = compose_assignments(first[x], second[x]);
  ConsensusMatch out;
  out.consensus = consensus_assignment(direct, compositions, consensus);
  out.match = match_as_decided(Matcher(options), source, target, out.consensus);
  return out;
}

}  // namespace srd
