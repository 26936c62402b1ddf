#include "core/handedness.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.hpp"

namespace srd {

std::vector<int> handedness_order(const std::vector<bool>& mirrored, const std::vector<double>& score, Chirality wanted) {
  if (mirrored.size() != score.size()) throw invalid_argument("handedness_order: mirrored and score differ in size");
  if (wanted != Chirality::kSame && wanted != Chirality::kMirror && wanted != Chirality::kAny)
    throw invalid_argument("handedness_order: chirality out of range");
  // 0 for the group asked for first, 1 for the rest; kAny puts everything in one group.
  auto group = [&](int i) {
    if (wanted == Chirality::kAny) return 0;
    return mirrored[i] == (wanted == Chirality::kMirror) ? 0 : 1;
  };
  std::vector<int> order(score.size());
  std::iota(order.begin(), order.end(), 0);
  auto key = [&](int i) { return std::isnan(score[i]) ? std::numeric_limits<double>::infinity() : score[i]; };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    if (group(a) != group(b)) return group(a) < group(b);
    return key(a) < key(b);  // NaN ranks as +inf: a strict weak order for the sort
  });
  return order;
}

}  // namespace srd
