#include "core/flip_repair.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include <tbb/parallel_for.h>

#include "core/error.hpp"
#include "core/partial_assignment.hpp"

namespace srd {

void FlipRepairOptions::validate() const {
  if (!std::isfinite(threshold)) throw invalid_argument("flip repair threshold is not finite");
  if (sign_alternatives < 0)
    throw invalid_argument("flip repair sign_alternatives is " + std::to_string(sign_alternatives) + "; it must be ≥ 0");
}

int choose_repair(double direct_consistency, const std::vector<double>& candidate_consistency, double threshold) {
  if (!(direct_consistency < threshold)) return -1;  // NaN: not measured, never flagged
  int best = -1;
  for (int i = 0; i < static_cast<int>(candidate_consistency.size()); ++i)
    if (std::isfinite(candidate_consistency[i]) &&
        (best < 0 || candidate_consistency[i] > candidate_consistency[best]))
      best = i;
  if (best < 0 || !(candidate_consistency[best] > direct_consistency) || candidate_consistency[best] < threshold)
    return -1;
  return best;
}

FlipRepair repair_flips(const ShapeFeatures& source, const ShapeFeatures& target, const MatchOptions& options,
                        MatchResult direct, const std::vector<std::vector<int>>& given,
                        const FlipRepairOptions& repair, bool always_try) {
  repair.validate();
  FlipRepair out;
  out.direct_consistency = direct.orientation_consistency;
  out.flagged = direct.orientation_consistency < repair.threshold;
  const int ns = source.num_extreme();
  if ((!out.flagged && !always_try) || !direct.srd_decided) {
    out.match = std::move(direct);
    return out;
  }
  // The alternatives: distinct assignments, none the direct one.
  std::vector<std::vector<int>> seen = {direct.extreme_assignment};
  auto fresh = [&](const std::vector<int>& a) {
    if (std::count_if(a.begin(), a.end(), [](int t) { return t >= 0; }) < 4) return false;
    if (std::find(seen.begin(), seen.end(), a) != seen.end()) return false;
    seen.push_back(a);
    return true;
  };
  std::vector<int> by_cost(direct.candidates.size());
  std::iota(by_cost.begin(), by_cost.end(), 0);
  std::stable_sort(by_cost.begin(), by_cost.end(), [&](int a, int b) {
    return direct.candidates[a].srd_cost < direct.candidates[b].srd_cost;
  });
  int rank = 0;
  for (int c : by_cost) {
    if (rank >= repair.sign_alternatives) break;
    std::vector<int> a = direct.candidates[c].extreme_target;
    a.resize(ns, -1);
    if (fresh(a)) out.candidates.push_back({"sign_search", rank++, std::move(a), {}});
  }
  if (repair.partial && std::max(ns, target.num_extreme()) <= options.partial.max_points) {
    std::vector<int> a = best_partial_assignment(source, target, options.metric, options.chirality, options.partial)
                             .assignment;
    if (fresh(a)) out.candidates.push_back({"partial", 0, std::move(a), {}});
  }
  for (const auto& a : given)
    if (static_cast<int>(a.size()) == ns && fresh(a)) out.candidates.push_back({"given", 0, a, {}});

  const Matcher matcher(options);
  tbb::parallel_for(0, static_cast<int>(out.candidates.size()), [&](int i) {
    out.candidates[i].match = matcher.match(source, target, out.candidates[i].assignment);
  });
  std::vector<double> consistency;
  for (const auto& c : out.candidates) consistency.push_back(c.consistency());
  out.kept = choose_repair(out.direct_consistency, consistency, repair.threshold);
  out.match = out.kept < 0 ? std::move(direct) : out.candidates[out.kept].match;
  return out;
}

}  // namespace srd
