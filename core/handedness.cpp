#include "core/handedness.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.hpp"

namespace srd {

std::vector<int> handedness_order(const std::vector<bool>& mirrored, const std::vector<double>& score,
                                  const std::vector<double>& margin, Chirality wanted) {
  if (mirrored.size() != score.size() || margin.size() != score.size())
    throw invalid_argument("handedness_order: mirrored, score and margin differ in size");
  if (wanted != Chirality::kSame && wanted != Chirality::kMirror && wanted != Chirality::kAny)
    throw invalid_argument("handedness_order: chirality out of range");
  // 0 for the group asked for first, 1 for the rest; kAny puts everything in one group.
  auto group = [&](int i) {
    if (wanted == Chirality::kAny) return 0;
    return mirrored[i] == (wanted == Chirality::kMirror) ? 0 : 1;
  };
  std::vector<int> order(score.size());
  std::iota(order.begin(), order.end(), 0);
  // NaN ranks as +inf (score) and as 0 (margin): a strict weak order for the sort.
  auto key = [&](int i) { return std::isnan(score[i]) ? std::numeric_limits<double>::infinity() : score[i]; };
  auto sureness = [&](int i) { return std::isnan(margin[i]) ? 0.0 : margin[i]; };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    if (group(a) != group(b)) return group(a) < group(b);
    if (group(a) == 1 && sureness(a) != sureness(b)) return sureness(a) < sureness(b);
    return key(a) < key(b);
  });
  return order;
}

}  // namespace srd
