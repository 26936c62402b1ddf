#include "core/assignment_cost.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include "core/error.hpp"

namespace srd {

// parse_chirality, parse_tuple_set and tuple_set_name: core/enum_names.cpp, from its name tables.

std::vector<std::array<int, 4>> cyclic_tuples(int m) {
  std::vector<std::array<int, 4>> tuples;
  if (m < 4) return tuples;
  for (int i = 0; i < m; ++i) tuples.push_back({i, (i + 1) % m, (i + 2) % m, (i + 3) % m});
  return tuples;
}

std::vector<std::array<int, 4>> tuple_set(int m, TupleSet set) {
  if (set == TupleSet::kCyclic) return cyclic_tuples(m);
  std::vector<std::array<int, 4>> tuples;
  for (int a = 0; a < m; ++a)
    for (int b = a + 1; b < m; ++b)
      for (int c = b + 1; c < m; ++c)
        for (int d = c + 1; d < m; ++d) {
          tuples.push_back({a, b, c, d});
          tuples.push_back({a, b, d, c});
          tuples.push_back({a, c, d, b});
        }
  return tuples;
}

SourceTuples::SourceTuples(const TupleDescriptors& source, int m, TupleSet set) : tuples(tuple_set(m, set)) {
  for (const auto& t : tuples) {
    histograms.push_back(source.descriptor(t[0], t[1], t[2], t[3]));
    mirrored.push_back(mirrored_descriptor(histograms.back()));
  }
}

namespace {

ChiralCosts costs(const SourceTuples& source, const TupleDescriptors& target, const std::vector<int>& assignment,
                  SrdMetric metric, Chirality chirality, int* counted,
                  const std::function<bool(const ChiralCosts&)>* stop = nullptr) {
  double same = 0, mirror = 0;
  int n = 0;
  Eigen::MatrixXd h;
  for (size_t i = 0; i < source.tuples.size(); ++i) {
    if (stop != nullptr && (*stop)({same, mirror})) {
      if (counted != nullptr) *counted = -1;
      return {same, mirror};
    }
    const auto& t = source.tuples[i];
    const std::array<int, 4> image = {assignment[t[0]], assignment[t[1]], assignment[t[2]], assignment[t[3]]};
    if (std::min({image[0], image[1], image[2], image[3]}) < 0) continue;
    target.descriptor_into(image, h);
    // Comparing H_s with mirror(H_t) is comparing mirror(H_s) with H_t: reflection is an
    // isometry of every metric here.
    if (chirality != Chirality::kMirror) same += descriptor_distance(source.histograms[i], h, metric);
    if (chirality != Chirality::kSame) mirror += descriptor_distance(source.mirrored[i], h, metric);
    ++n;
  }
  if (counted != nullptr) *counted = n;
  return {same, mirror};
}

}  // namespace

ChiralCosts chiral_tuple_costs(const SourceTuples& source, const TupleDescriptors& target,
                               const std::vector<int>& assignment, SrdMetric metric, int* counted) {
  return costs(source, target, assignment, metric, Chirality::kAny, counted);
}

ChiralCosts chiral_tuple_costs_until(const SourceTuples& source, const TupleDescriptors& target,
                                     const std::vector<int>& assignment, SrdMetric metric,
                                     const std::function<bool(const ChiralCosts&)>& stop, int* counted) {
  return costs(source, target, assignment, metric, Chirality::kAny, counted, &stop);
}

double tuple_cost(const SourceTuples& source, const TupleDescriptors& target, const std::vector<int>& assignment,
                  SrdMetric metric, Chirality chirality, bool* mirrored) {
  const auto [same, mirror] = costs(source, target, assignment, metric, chirality, nullptr);
  const bool use_mirror = chirality == Chirality::kMirror || (chirality == Chirality::kAny && mirror < same);
  if (mirrored != nullptr) *mirrored = use_mirror;
  return use_mirror ? mirror : same;
}

double srd_assignment_cost(const TupleDescriptors& source, const TupleDescriptors& target,
                           const std::vector<int>& assignment, SrdMetric metric,
                           Chirality chirality, bool* mirrored, TupleSet set) {
  const SourceTuples tuples(source, static_cast<int>(assignment.size()), set);
  return tuple_cost(tuples, target, assignment, metric, chirality, mirrored);
}

double extreme_distortion(const ShapeFeatures& source, const ShapeFeatures& target,
                          const std::vector<int>& assignment) {
  double difference = 0, length = 0;
  for (size_t i = 0; i < assignment.size(); ++i)
    for (size_t j = i + 1; j < assignment.size(); ++j) {
      if (assignment[i] < 0 || assignment[j] < 0) continue;
      const double ds = source.sparse_distances(source.extreme[i], source.extreme[j]);
      difference += std::abs(ds - target.sparse_distances(target.extreme[assignment[i]], target.extreme[assignment[j]]));
      length += ds;
    }
  return length > 0 ? difference / length : 0;
}

}  // namespace srd
